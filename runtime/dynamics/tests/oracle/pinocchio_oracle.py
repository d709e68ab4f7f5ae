#!/usr/bin/env python3
"""Pinocchio's answers on a model file, for runtime/dynamics/tests/vendor_models.rs.

usage: pinocchio_oracle.py robots-dir
       pinocchio_oracle.py MODEL SEED COUNT [ARMATURE,...]
       pinocchio_oracle.py --mimic URDF SEED COUNT

The first form prints the folder of example-robot-data's robots (the vendors' files as they ship).
The second loads MODEL with Pinocchio (a URDF through its own parser; a JSON model in the
dynamics-oracle-vectors/1 schema built joint by joint), optionally sets model.armature, draws
COUNT random states and prints, as JSON, for each state what the Rust side must reproduce:
rnea, crba (full symmetric), nonLinearEffects, aba, the joint wrenches data.f (local frames,
[force; moment]), computeGeneralizedGravity, computeMinverse (symmetrised), kinetic energy
(computeKineticEnergy, and v^T M v / 2 of crba's M), potential energy, centerOfMass and jacobianCenterOfMass, and for every frame its placement,
spatial velocity and Jacobian in the three reference frames.

The third loads the URDF with its mimic joints coupled (buildModelFromUrdf(..., mimic=True)) and
prints, in the independent coordinates, rnea, crba (full symmetric), nonLinearEffects and
computeGeneralizedGravity: the algorithms Pinocchio 4.1 runs on mimic joints.

q is given per joint as an angle (or a displacement): a continuous joint, which Pinocchio
represents by (cos, sin), is converted here.
"""
import json
import sys
import sysconfig

import numpy as np
import pinocchio as pin


def robots_dir():
    return sysconfig.get_paths()["purelib"] + "/cmeel.prefix/share/example-robot-data/robots"


def from_json(path):
    d = json.load(open(path))
    m = pin.Model()
    m.gravity.linear = np.array(d.get("gravity", [0, 0, -9.81]), float)
    for j in d["joints"]:
        axis = np.array(j["axis"], float)
        jm = pin.JointModelRevoluteUnaligned(axis) if j["type"] == "revolute" else pin.JointModelPrismaticUnaligned(axis)
        pl = pin.SE3(np.array(j["placement"]["rotation"], float), np.array(j["placement"]["translation"], float))
        b = j["body"]
        ji = m.addJoint(j["parent"] + 1, jm, pl, j["name"])
        m.appendBodyToJoint(ji, pin.Inertia(b["mass"], np.array(b["com"], float), np.array(b["inertia_com"], float)), pin.SE3.Identity())
        m.addJointFrame(ji)
    return m


def configuration(m, joints, angles):
    """Pinocchio's q of one angle (or displacement) per coordinate; a continuous joint is (cos, sin)."""
    qpin = np.zeros(m.nq)
    for k, j in enumerate(joints):
        if j.nq == 2:
            qpin[j.idx_q:j.idx_q + 2] = [np.cos(angles[k]), np.sin(angles[k])]
        else:
            qpin[j.idx_q] = angles[k]
    return qpin


def mimic_main(path, seed, count):
    m = pin.buildModelFromUrdf(path, mimic=True)
    d = m.createData()
    rng = np.random.default_rng(seed)
    # the independent joints: those with coordinates of their own
    ids = [i for i in range(1, m.njoints) if m.joints[i].nq > 0]
    joints = [m.joints[i] for i in ids]
    out = {"joint_names": [m.names[i] for i in ids], "states": []}
    for _ in range(count):
        angles = rng.uniform(-np.pi, np.pi, m.nv)
        qpin = configuration(m, joints, angles)
        v = rng.uniform(-1, 1, m.nv)
        a = rng.uniform(-1, 1, m.nv)
        M = pin.crba(m, d, qpin)
        out["states"].append({
            "q": angles.tolist(),
            "qd": v.tolist(),
            "qdd": a.tolist(),
            "rnea": pin.rnea(m, d, qpin, v, a).tolist(),
            "mass_matrix": (np.triu(M) + np.triu(M, 1).T).tolist(),
            "bias": pin.nonLinearEffects(m, d, qpin, v).tolist(),
            "gravity": pin.computeGeneralizedGravity(m, d, qpin).tolist(),
        })
    json.dump(out, sys.stdout)


def main():
    if sys.argv[1] == "robots-dir":
        print(robots_dir())
        return
    if sys.argv[1] == "--mimic":
        mimic_main(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]))
        return
    path, seed, count = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    m = pin.buildModelFromUrdf(path) if path.endswith(".urdf") else from_json(path)
    if len(sys.argv) > 4:
        m.armature = np.array([float(x) for x in sys.argv[4].split(",")])
    d = m.createData()
    rng = np.random.default_rng(seed)
    joints = [m.joints[i] for i in range(1, m.njoints)]
    out = {
        "joint_names": [m.names[i] for i in range(1, m.njoints)],
        "frames": [f.name for f in m.frames],
        "states": [],
    }
    frames = {
        "world": pin.ReferenceFrame.WORLD,
        "local": pin.ReferenceFrame.LOCAL,
        "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    }
    for _ in range(count):
        angles = rng.uniform(-np.pi, np.pi, m.nv)
        qpin = configuration(m, joints, angles)
        v = rng.uniform(-1, 1, m.nv)
        a = rng.uniform(-1, 1, m.nv)
        tau = rng.uniform(-1, 1, m.nv)
        s = {"q": angles.tolist(), "qd": v.tolist(), "qdd": a.tolist(), "tau": tau.tolist()}
        s["rnea"] = pin.rnea(m, d, qpin, v, a).tolist()
        s["reactions"] = [np.concatenate([d.f[i].linear, d.f[i].angular]).tolist() for i in range(1, m.njoints)]
        M = pin.crba(m, d, qpin)
        s["mass_matrix"] = (np.triu(M) + np.triu(M, 1).T).tolist()
        s["bias"] = pin.nonLinearEffects(m, d, qpin, v).tolist()
        s["aba"] = pin.aba(m, d, qpin, v, tau).tolist()
        s["gravity"] = pin.computeGeneralizedGravity(m, d, qpin).tolist()
        Mi = pin.computeMinverse(m, d, qpin)
        s["minv"] = (np.triu(Mi) + np.triu(Mi, 1).T).tolist()
        s["kinetic_energy"] = float(pin.computeKineticEnergy(m, d, qpin, v))
        # Pinocchio 4.1's computeKineticEnergy leaves out the armature of RevoluteUnaligned
        # joints (crba has it): the energy of its own mass matrix is the comparison then
        Ms = np.array(s["mass_matrix"])
        s["kinetic_energy_crba"] = float(0.5 * v @ Ms @ v)
        s["potential_energy"] = float(pin.computePotentialEnergy(m, d, qpin))
        s["com"] = pin.centerOfMass(m, d, qpin).tolist()
        s["com_jacobian"] = pin.jacobianCenterOfMass(m, d, qpin).tolist()
        pin.forwardKinematics(m, d, qpin, v)
        pin.updateFramePlacements(m, d)
        pin.computeJointJacobians(m, d, qpin)
        fr = {}
        for fid, f in enumerate(m.frames):
            if f.name == "universe":
                continue
            p = d.oMf[fid]
            e = {"rotation": p.rotation.tolist(), "translation": p.translation.tolist()}
            for key, rf in frames.items():
                e["jacobian_" + key] = pin.getFrameJacobian(m, d, fid, rf).tolist()
                vel = pin.getFrameVelocity(m, d, fid, rf)
                e["velocity_" + key] = np.concatenate([vel.linear, vel.angular]).tolist()
            fr.setdefault(f.name, e)
        s["frames"] = fr
        out["states"].append(s)
    json.dump(out, sys.stdout)


main()
