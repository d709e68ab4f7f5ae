"""Time per call from Python: tellegen against Pinocchio (pin 4.1.0) on the same vendor URDFs and
states, in one run; and a batch of 10 000 states against a Python loop over pin.rnea.

usage: python python/benches/versus_pinocchio.py   (the wheel installed; prints a Markdown table)

Each figure is the median of 15 repeats of a timed loop over 2 000 random states (the states
drawn once, converted to Pinocchio's configuration beforehand, so that neither side pays for
conversions); the batch figure is the median of 5 repeats.
"""
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

import tellegen

# the tests' vendor files and Pinocchio's configurations
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from vendor import ROBOTS, pin_q  # noqa: E402

FILES = {
    "UR5": "ur_description/urdf/ur5_robot.urdf",
    "SO-101": "so_arm_description/urdf/so101.urdf",
}
CALLS, REPEATS = 2000, 15


def per_call(f, args):
    """Median seconds per call of f(*a) over the list of argument tuples."""
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        for a in args:
            f(*a)
        times.append((time.perf_counter() - t0) / len(args))
    return statistics.median(times)


def main():
    rng = np.random.default_rng(5)
    print("| model | function | tellegen [us] | pin [us] | ratio |")
    print("|---|---|---|---|---|")
    for label, file in FILES.items():
        path = str(ROBOTS / file)
        m, pm = tellegen.load_model(path), pin.buildModelFromUrdf(path)
        d, pd = m.create_data(), pm.createData()
        n = m.nv
        S = [tuple(rng.uniform(-1, 1, n) for _ in range(3)) for _ in range(CALLS)]
        P = [(pin_q(pm, q), v, a) for q, v, a in S]
        cases = [
            ("rnea", lambda q, v, a: tellegen.rnea(m, d, q, v, a), lambda q, v, a: pin.rnea(pm, pd, q, v, a), 3),
            ("crba", lambda q: tellegen.crba(m, d, q), lambda q: pin.crba(pm, pd, q), 1),
            ("aba", lambda q, v, t: tellegen.aba(m, d, q, v, t), lambda q, v, t: pin.aba(pm, pd, q, v, t), 3),
        ]
        for name, ours, theirs, k in cases:
            a = per_call(ours, [s[:k] for s in S])
            b = per_call(theirs, [s[:k] for s in P])
            print(f"| {label} | {name} | {a * 1e6:.2f} | {b * 1e6:.2f} | {a / b:.2f} |")
    # the batch against a Python loop over pin.rnea
    path = str(ROBOTS / FILES["UR5"])
    m, pm = tellegen.load_model(path), pin.buildModelFromUrdf(path)
    pd = pm.createData()
    N = 10_000
    Q, V, A = (rng.uniform(-1, 1, (N, m.nv)) for _ in range(3))
    QP = np.array([pin_q(pm, q) for q in Q])
    batch = []
    loop = []
    for _ in range(5):
        t0 = time.perf_counter()
        tau = tellegen.rnea_batch(m, Q, V, A)
        batch.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        want = np.array([pin.rnea(pm, pd, QP[k], V[k], A[k]) for k in range(N)])
        loop.append(time.perf_counter() - t0)
    assert np.allclose(tau, want, rtol=1e-9, atol=1e-9)
    b, l = statistics.median(batch), statistics.median(loop)
    print()
    print(f"UR5, {N} states: rnea_batch {b * 1e3:.2f} ms, a Python loop over pin.rnea {l * 1e3:.2f} ms: {l / b:.1f}x")


main()
