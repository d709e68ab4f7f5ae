"""A client of the Foxglove WebSocket protocol (foxglove.sdk.v1) that is not tellegen's: the
`websockets` package speaks the protocol, `protobuf` decodes the protobuf channels from the
descriptors the server advertises, and Foxglove's `mcap-ros2-support` the CDR channels from
their ros2msg schemas. Subscribes to every advertised channel, reads until it has seen each of
them (or 30 s) and prints a JSON summary for the tests to check."""
import asyncio
import base64
import json
import struct
import sys
import time

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory


def decoder(channel):
    if channel["encoding"] == "protobuf":
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for f in fds.file:
            pool.Add(f)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
        return cls.FromString
    schema = Schema(id=channel["id"], name=channel["schemaName"],
                    encoding=channel["schemaEncoding"], data=channel["schema"].encode())
    return DecoderFactory().decoder_for(channel["encoding"], schema)


async def main(url):
    out = {"channels": {}, "counts": {}, "first": {}}
    # joint states and transforms by log time, to pair them
    positions, transforms = {}, {}
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as ws:
        out["subprotocol"] = ws.subprotocol
        decoders, topics = {}, {}
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=1)
            except asyncio.TimeoutError:
                continue
            if isinstance(raw, str):
                m = json.loads(raw)
                if m["op"] == "serverInfo":
                    out["server"] = {"name": m["name"], "capabilities": m["capabilities"]}
                elif m["op"] == "advertise":
                    subs = []
                    for c in m["channels"]:
                        sub = len(decoders) + 1
                        decoders[sub] = decoder(c)
                        topics[sub] = c["topic"]
                        out["channels"][c["topic"]] = [c["encoding"], c["schemaName"],
                                                       c["schemaEncoding"]]
                        subs.append({"id": sub, "channelId": c["id"]})
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            assert raw[0] == 0x01, raw[0]  # message data
            sub, log_time = struct.unpack_from("<IQ", raw, 1)
            m = decoders[sub](raw[13:])
            topic = topics[sub]
            out["counts"][topic] = out["counts"].get(topic, 0) + 1
            if topic not in out["first"] or topic == "/joint_states":
                out["first"][topic] = summary(topic, m, log_time)
            if topic == "/joint_states":
                positions[log_time] = list(m.position)
            elif topic == "/tf":
                transforms[log_time] = summary(topic, m, log_time)
            if len(out["counts"]) == len(out["channels"]) and out["counts"]["/joint_states"] > 20:
                break
    out["pairs"] = [[positions[t], transforms[t]] for t in sorted(positions) if t in transforms][-5:]
    print(json.dumps(out))


def summary(topic, m, log_time):
    if topic in ("/tf", "/tf_static"):
        return [[t.parent_frame_id, t.child_frame_id,
                 [t.translation.x, t.translation.y, t.translation.z],
                 [t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w]]
                for t in m.transforms]
    if topic == "/joint_states":
        return {"name": list(m.name), "position": list(m.position), "effort": list(m.effort),
                "log_time": log_time}
    if topic == "/robot_description":
        return m.data
    if topic == "/diagnostics":
        return [s.name for s in m.status]
    return {"frame": m.header.frame_id, "force_z": m.wrench.force.z}


asyncio.run(main(sys.argv[1]))
