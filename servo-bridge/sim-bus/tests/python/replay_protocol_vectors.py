#!/usr/bin/env python3
"""A third-party HerkuleX client against `tellegen sim-bus --pty`: pyserial, 8N1, no flow control
(as pyherkulex opens its port), replaying the byte vectors of PROTOCOL.md ("Vectors") to a servo
at the factory-default ID 0xFD, with ACK policy 1 (only reads and STAT are answered).

Usage: replay_protocol_vectors.py PTY BAUD. Exits non-zero, saying which vector failed."""

import sys
import time

import serial


def checksums(size, sid, cmd, data):
    cs1 = size ^ sid ^ cmd
    for b in data:
        cs1 ^= b
    cs1 &= 0xFE
    return cs1, ~cs1 & 0xFE


def parse(frame):
    """(id, cmd, data) of one well-formed packet; raises on a defect."""
    if len(frame) < 7 or frame[0] != 0xFF or frame[1] != 0xFF:
        raise ValueError(f"no header: {frame.hex(' ')}")
    size, sid, cmd, cs1, cs2 = frame[2], frame[3], frame[4], frame[5], frame[6]
    if size != len(frame):
        raise ValueError(f"size byte {size} for {len(frame)} bytes: {frame.hex(' ')}")
    data = frame[7:]
    if (cs1, cs2) != checksums(size, sid, cmd, data):
        raise ValueError(f"checksums {cs1:#04x} {cs2:#04x} wrong: {frame.hex(' ')}")
    return sid, cmd, data


def main():
    path, baud = sys.argv[1], int(sys.argv[2])
    port = serial.Serial(path, baud, bytesize=8, parity="N", stopbits=1, timeout=0.5)
    port.reset_input_buffer()

    def send(vector):
        port.write(bytes.fromhex(vector))
        port.flush()

    def expect(n, what):
        got = port.read(n)
        if len(got) != n:
            sys.exit(f"{what}: {len(got)} of {n} bytes: {got.hex(' ')}")
        return got

    def silent(what):
        time.sleep(0.05)
        if port.in_waiting:
            sys.exit(f"{what}: answered under ACK policy 1: {port.read(port.in_waiting).hex(' ')}")

    # the vectors' checksums hold (they are the manual's)
    for v in ["FF FF 07 FD 09 F2 0C", "FF FF 07 FE 07 FE 00", "FF FF 0A FD 03 A0 5E 34 01 60",
              "FF FF 0A FD 03 C0 3E 35 01 01", "FF FF 09 FD 04 C8 36 3A 02",
              "FF FF 0D FD 44 B2 4C 3A 02 1F 62 00 42", "FF FF 09 FD 04 C4 3A 35 01",
              "FF FF 0C FD 44 C2 3C 35 01 01 00 42", "FF FF 0C FD 05 32 CC 00 02 04 FD 3C",
              "FF FF 0C FD 06 30 CE 3C 00 02 04 FD"]:
        parse(bytes.fromhex(v))

    # torque on, LED green: no ACK
    send("FF FF 0A FD 03 A0 5E 34 01 60")
    silent("torque on")
    send("FF FF 0A FD 03 C0 3E 35 01 01")
    silent("LED green")
    # RAM_READ 1 byte at 53: the manual's ACK, byte for byte (LED green; no error, motor on and
    # in position)
    send("FF FF 09 FD 04 C4 3A 35 01")
    want = bytes.fromhex("FF FF 0C FD 44 C2 3C 35 01 01 00 42")
    got = expect(len(want), "RAM_READ 53")
    if got != want:
        sys.exit(f"RAM_READ 53: {got.hex(' ')}, the manual's {want.hex(' ')}")
    # RAM_READ 2 bytes at 58 (Calibrated Position): an ACK of the manual's form, the position the
    # servo is at
    send("FF FF 09 FD 04 C8 36 3A 02")
    sid, cmd, data = parse(expect(13, "RAM_READ 58"))
    if (sid, cmd, data[0], data[1], data[4], data[5]) != (0xFD, 0x44, 0x3A, 0x02, 0x00, 0x42):
        sys.exit(f"RAM_READ 58: id {sid:#x} cmd {cmd:#x} data {data.hex(' ')}")
    start = (data[2] | data[3] << 8) & 0x3FF
    # STAT: error and detail
    stat = bytes([0xFF, 0xFF, 7, 0xFD, 0x07, *checksums(7, 0xFD, 0x07, b"")])
    port.write(stat)
    sid, cmd, data = parse(expect(9, "STAT"))
    if (sid, cmd, bytes(data)) != (0xFD, 0x47, bytes([0x00, 0x42])):
        sys.exit(f"STAT: id {sid:#x} cmd {cmd:#x} data {data.hex(' ')}")
    # the manual's I_JOG: to 512 counts, LED green, in 60 ticks (0.672 s); no ACK
    send("FF FF 0C FD 05 32 CC 00 02 04 FD 3C")
    silent("I_JOG")
    time.sleep(1.5)
    send("FF FF 09 FD 04 C8 36 3A 02")
    sid, cmd, data = parse(expect(13, "RAM_READ 58 after I_JOG"))
    pos = (data[2] | data[3] << 8) & 0x3FF
    if abs(pos - 512) > 3:
        sys.exit(f"I_JOG to 512 from {start}: at {pos}")
    # REBOOT: no ACK; after it the torque is free again (RAM from EEP)
    send("FF FF 07 FD 09 F2 0C")
    silent("REBOOT")
    time.sleep(0.5)
    port.write(bytes([0xFF, 0xFF, 9, 0xFD, 0x04, *checksums(9, 0xFD, 0x04, b"\x34\x01"), 0x34, 0x01]))
    sid, cmd, data = parse(expect(12, "RAM_READ 52 after REBOOT"))
    if data[2] != 0x00:
        sys.exit(f"after REBOOT torque control {data[2]:#04x}, not free")
    print(f"replayed PROTOCOL.md's vectors: start {start} counts, after the I_JOG {pos}, rebooted free")


main()
