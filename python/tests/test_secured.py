"""The client of a secured set: the shipped `configs/secure.toml` (QUIC with mutual TLS, Zenoh's
access control), certificates made by `tellegen certs`. Connected with the command line's
certificate (`cli`) a move completes; with a monitor's the set refuses its stop, and `estop`
raises instead of reporting success.
"""
import shutil
import socket
import subprocess

import pytest

import tellegen
from running_set import BIN, REPO, Set


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("secured")
    subprocess.run([BIN, "certs", "--out", str(tmp / "pki")], check=True, capture_output=True)
    for f in ["secure.toml", "access-control.json5"]:
        shutil.copy(REPO / "configs" / f, tmp / f)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"quic/127.0.0.1:{s.getsockname()[1]}"
    s = Set([BIN, "up", "--config", str(tmp / "secure.toml"), "--listen", endpoint])
    try:
        s.wait_for(r"all 3 processes live .*transport zenoh")
        s.wait_for(r"task 1: Completed")
        yield s, endpoint, tmp / "pki"
    finally:
        print(s.stop()[-3000:])


def test_the_command_lines_certificate_moves_the_arm(secured):
    _, endpoint, pki = secured
    arm = tellegen.connect(endpoint, robot="arm1", identity="cli", tls_dir=str(pki))
    # back from B, where the set's task ended, to A
    assert arm.move_to(0.233, -0.172, 3.0) == "completed"


def test_a_monitors_certificate_cannot_stop_the_arm(secured):
    s, endpoint, pki = secured
    arm = tellegen.connect(endpoint, robot="arm1", identity="monitor", tls_dir=str(pki))
    with pytest.raises(tellegen.SetError, match="the e-stop was sent but not engaged"):
        arm.estop("not mine to give")
    s.wait_for(r"access control refused.*arm1/ctl/estop.*CertCommonName\(monitor\)", 10)
    # it may watch
    _, q, _ = next(iter(arm.joint_states()))
    assert q.shape == (3,)
