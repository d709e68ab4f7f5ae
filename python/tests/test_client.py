"""The client of a running set: `tellegen up --sim` in its own process (`running_set`), reached
on the private Unix socket it prints. Joint states arrive, a move completes, a bad task and a task
during the protective stop are refused with the planner's reason, a recording holds the motion,
and a raw TorqueCommand from a plain Zenoh session beside the client is ignored by the bridge and
counted (one commander per robot).
"""
import itertools
import re
import time
from pathlib import Path

import numpy as np
import pytest

import tellegen
from running_set import BIN, Set

ROBOT = "arm1"  # the embedded set's robot: the forged command below is a golden vector for it

# runtime/msgs/tests/golden.rs: a TorqueCommand of robot arm1 carrying lease 300, which the
# bridge never granted
GOLDEN = bytes.fromhex(
    "07 00 03 04 61 72 6d 31 02 02 01 87 94 eb dc 03 00 09 ac 02 01 00 00 00 00 00 00 f8 3f "
    "01 00 00 00 00 00 00 f0 bf 00"
)
# byte 10 is the header's sequence number (a one-byte varint): a forger counts it up, as a
# sender does (a subscriber drops a second copy of the same bytes)
SEQ_AT = 10


def forged(seq):
    return GOLDEN[:SEQ_AT] + bytes([seq]) + GOLDEN[SEQ_AT + 1:]


@pytest.fixture(scope="module")
def running():
    if not Path(BIN).exists():
        pytest.fail(f"{BIN} is missing: cargo build --release -p tellegen")
    s = Set([BIN, "up", "--sim"])
    try:
        endpoint = s.wait_for(r"--connect (\S+)").group(1)
        s.wait_for(r"all 3 processes live")
        # the set's own task first (A to B), so that ours do not preempt it
        s.wait_for(r"task 1: Completed")
        yield s, endpoint
    finally:
        log = s.stop()
        print(log[-3000:])


def test_joint_states_arrive_and_a_move_completes(running):
    _, endpoint = running
    arm = tellegen.connect(endpoint, robot=ROBOT)
    states = list(itertools.islice(arm.joint_states(), 5))
    assert len(states) == 5
    for t, q, v in states:
        assert q.shape == (3,) and v.shape == (3,) and np.all(np.isfinite(q)), (t, q, v)
    assert all(b[0] > a[0] for a, b in zip(states, states[1:])), [s[0] for s in states]
    # back to A, where the set's file starts (the gripper in m in the plane of motion)
    assert arm.move_to(0.233, -0.172, 3.0) == "completed"
    goal = [0.2, 0.1, -0.1]
    assert arm.move_joints(goal, 20.0) == "completed"
    _, q, _ = next(iter(arm.joint_states()))
    assert np.max(np.abs(q - goal)) < 0.02, q


def test_a_bad_task_is_refused_with_its_reason(running):
    _, endpoint = running
    arm = tellegen.connect(endpoint, robot=ROBOT)
    with pytest.raises(tellegen.TaskRejected, match="out of reach"):
        arm.move_to(5.0, 5.0, 2.0)
    with pytest.raises(tellegen.TaskRejected, match="minimum feasible time"):
        arm.move_joints([1.0, 1.0, 1.0], 0.5)
    with pytest.raises(ValueError, match="argument `seconds`"):
        arm.move_joints([0.0, 0.0, 0.0], -1.0)


def test_the_protective_stop_refuses_tasks_until_released(running):
    _, endpoint = running
    arm = tellegen.connect(endpoint, robot=ROBOT)
    try:
        assert "e-stop engaged: pytest" in arm.estop("pytest")
        with pytest.raises(tellegen.TaskRejected, match="stopped: pytest"):
            arm.move_joints([0.0, 0.0, 0.0], 20.0)
    finally:
        # confirmed by the bridge (its actuator state without the stop), or an exception;
        # what it does then may be a hold until the torque process commands again
        doing = arm.release()
    assert isinstance(doing, str) and "e-stop" not in doing, doing
    assert arm.move_joints([0.0, 0.0, 0.0], 20.0) == "completed"


def test_a_recording_holds_the_motion(running, tmp_path):
    mcap_reader = pytest.importorskip("mcap.reader")
    _, endpoint = running
    arm = tellegen.connect(endpoint, robot=ROBOT)
    path = tmp_path / "move.mcap"
    with arm.record(str(path)) as rec:
        assert arm.move_joints([0.1, 0.0, 0.0], 10.0) == "completed"
        report = rec.stop()
    assert report["written"] > 1000 and report["raw"] == 0, report
    with pytest.raises(tellegen.SetError, match="stopped already"):
        rec.stop()
    with open(path, "rb") as f:
        topics = [c.topic for _, c, _ in mcap_reader.make_reader(f).iter_messages()]
    joints = topics.count(f"tellegen/{ROBOT}/state/joints")
    # the move takes 10 s at the bridge's 500 Hz
    assert joints > 4000, {t: topics.count(t) for t in set(topics)}
    assert f"tellegen/{ROBOT}/cmd/torque" in topics


def test_a_raw_torque_command_beside_the_client_is_ignored_and_counted(running):
    zenoh = pytest.importorskip("zenoh")
    s, endpoint = running
    arm = tellegen.connect(endpoint, robot=ROBOT)
    _, before, _ = next(iter(arm.joint_states()))
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", f'["{endpoint}"]')
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    try:
        time.sleep(1.0)  # the routes up
        for seq in range(1, 6):
            session.put(f"tellegen/{ROBOT}/cmd/torque", forged(seq))
            time.sleep(0.01)
        s.wait_for(r"ignored without the lease: .*torque command", 10)
    finally:
        session.close()
    _, after, _ = next(iter(arm.joint_states()))
    # the arm holds its pose: one encoder count is 5.7 mrad
    assert np.max(np.abs(after - before)) < 0.02, (before, after)
    log = s.stop()
    report = next(l for l in log.splitlines() if "] bridge: " in l and "without the lease" in l)
    ignored = int(re.search(r"(\d+) without the lease", report).group(1))
    # every forged command counted, none other (the torque process carries its lease)
    assert ignored == 5, report
