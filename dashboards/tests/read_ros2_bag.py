"""An independent reader of tellegen's ROS 2 recordings: the `mcap` Python package with
Foxglove's `mcap-ros2-support`, which decodes the CDR from the ros2msg schemas in the file (no
tellegen code). Prints a JSON summary of the file for the tests to check."""
import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    header = reader.get_header()
    counts = Counter()
    types = {}
    qos = {}
    positions = []
    efforts = 0
    tf_children = set()
    tf_static = []
    description = None
    diagnostics = []
    reactions = {}
    for schema, channel, message, m in reader.iter_decoded_messages():
        topic = channel.topic
        counts[topic] += 1
        types[topic] = [schema.name, schema.encoding, channel.message_encoding]
        qos[topic] = channel.metadata.get("offered_qos_profiles", "")
        if schema.name == "sensor_msgs/msg/JointState":
            positions.append(list(m.position))
            assert len(m.name) == len(m.position) == len(m.velocity)
            efforts += len(m.effort) == len(m.name)
        elif topic == "/tf":
            tf_children.update((t.header.frame_id, t.child_frame_id) for t in m.transforms)
        elif topic == "/tf_static":
            tf_static = [(t.header.frame_id, t.child_frame_id) for t in m.transforms]
        elif schema.name == "std_msgs/msg/String":
            description = m.data
        elif schema.name == "diagnostic_msgs/msg/DiagnosticArray":
            diagnostics.append([s.name for s in m.status])
        elif schema.name == "geometry_msgs/msg/WrenchStamped":
            reactions[topic] = m.header.frame_id
    metadata = {r.name: dict(r.metadata) for r in reader.iter_metadata()}
print(json.dumps({
    "profile": header.profile,
    "counts": counts,
    "types": types,
    "qos": qos,
    "positions": positions,
    "joint_states_with_effort": efforts,
    "tf": sorted(tf_children),
    "tf_static": tf_static,
    "description": description,
    "diagnostics": diagnostics,
    "reactions": reactions,
    "metadata": metadata,
}))
