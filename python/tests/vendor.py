"""The vendors' URDFs as example-robot-data ships them, and Pinocchio's configuration of a state,
for the tests and the bench that compare with `pin`."""
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

# example-robot-data and pin are cmeel packages: both under one cmeel.prefix
CMEEL = next(p for p in Path(pin.__file__).parents if p.name == "cmeel.prefix")
ROBOTS = CMEEL / "share/example-robot-data/robots"


def pin_q(model, angles):
    """Pinocchio's configuration of one angle per joint: a continuous joint is (cos, sin)."""
    q = np.zeros(model.nq)
    for k, j in enumerate(model.joints[1:]):
        if j.nq == 2:
            q[j.idx_q:j.idx_q + 2] = [math.cos(angles[k]), math.sin(angles[k])]
        else:
            q[j.idx_q] = angles[k]
    return q
