"""The Python package against Pinocchio (`pin` 4.1.0 from PyPI) on the vendors' URDFs as
example-robot-data 6.0.0 ships them, at random states: every function of the dynamics API, its
batches against its single calls, and its errors.

Run by .ci/run after the wheel is installed into a venv:  python -m pytest python/tests
"""
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import tellegen
from vendor import ROBOTS, pin_q

REPO = Path(__file__).resolve().parents[2]

# the vendors' files (runtime/dynamics/tests/vendor_models.rs has the same list, each with what
# it exercises): continuous joints (kinova), an unaligned axis (finger_edu), 7 joints (xarm7)
VENDOR = [
    "ur_description/urdf/ur5_robot.urdf",
    "so_arm_description/urdf/so101.urdf",
    "xarm_description/urdf/xarm7.urdf",
    "z1_description/urdf/z1.urdf",
    "kinova_description/robots/kinova.urdf",
    "finger_edu_description/robots/finger_edu.urdf",
    "talos_data/robots/talos_left_arm.urdf",
]
# branching trees: the same algorithms, a parent per joint
TREES = [
    "panda_description/urdf/panda.urdf",
    "baxter_description/urdf/baxter.urdf",
]

TOLERANCE = 1e-9
STATES = 5

REFERENCES = {
    "world": pin.ReferenceFrame.WORLD,
    "local": pin.ReferenceFrame.LOCAL,
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
}


def close(got, want, what):
    """Within TOLERANCE of the largest magnitude expected (at least 1), as the Rust cross-check."""
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, f"{what}: shape {got.shape}, Pinocchio's {want.shape}"
    scale = max(1.0, float(np.max(np.abs(want))) if want.size else 1.0)
    err = float(np.max(np.abs(got - want))) if want.size else 0.0
    assert err <= TOLERANCE * scale, f"{what}: max deviation {err:e} (scale {scale})"


def symmetric(m):
    """Pinocchio's crba and computeMinverse fill the upper triangle."""
    return np.triu(m) + np.triu(m, 1).T


def models(path):
    return tellegen.load_model(str(path)), pin.buildModelFromUrdf(str(path))


def states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(STATES):
        yield tuple(rng.uniform(-1, 1, n) * s for s in (math.pi, 1, 1, 1))


@pytest.mark.parametrize("file", VENDOR + TREES)
def test_every_function_agrees_with_pinocchio(file):
    path = ROBOTS / file
    model, pm = models(path)
    data, pd = model.create_data(), pm.createData()
    assert model.joint_names == [pm.names[i] for i in range(1, pm.njoints)]
    assert model.nv == pm.nv
    for k, (q, v, a, tau) in enumerate(states(model.nv, 7)):
        at = f"{file} state {k}"
        qp = pin_q(pm, q)
        close(tellegen.rnea(model, data, q, v, a), pin.rnea(pm, pd, qp, v, a), f"{at}: rnea")
        close(
            tellegen.joint_reactions(model, data, q, v, a),
            [np.concatenate([pd.f[i].linear, pd.f[i].angular]) for i in range(1, pm.njoints)],
            f"{at}: joint reactions",
        )
        close(tellegen.crba(model, data, q), symmetric(pin.crba(pm, pd, qp)), f"{at}: crba")
        close(tellegen.nle(model, data, q, v), pin.nonLinearEffects(pm, pd, qp, v), f"{at}: nle")
        close(tellegen.aba(model, data, q, v, tau), pin.aba(pm, pd, qp, v, tau), f"{at}: aba")
        close(
            tellegen.compute_generalized_gravity(model, data, q),
            pin.computeGeneralizedGravity(pm, pd, qp),
            f"{at}: gravity",
        )
        close(
            tellegen.compute_minverse(model, data, q),
            symmetric(pin.computeMinverse(pm, pd, qp)),
            f"{at}: Minverse",
        )
        close(
            tellegen.kinetic_energy(model, data, q, v),
            pin.computeKineticEnergy(pm, pd, qp, v),
            f"{at}: kinetic energy",
        )
        close(
            tellegen.potential_energy(model, data, q),
            pin.computePotentialEnergy(pm, pd, qp),
            f"{at}: potential energy",
        )
        close(tellegen.center_of_mass(model, data, q), pin.centerOfMass(pm, pd, qp), f"{at}: com")
        pin.forwardKinematics(pm, pd, qp)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, qp)
        tellegen.forward_kinematics(model, data, q)
        seen = set()
        for fid, f in enumerate(pm.frames):
            # the first frame of a name is Pinocchio's answer to getFrameId (its universe is our world)
            if f.name == "universe" or f.name in seen:
                continue
            seen.add(f.name)
            close(
                tellegen.frame_placement(model, data, f.name),
                pd.oMf[fid].homogeneous,
                f"{at}: frame {f.name} placement",
            )
            for key, rf in REFERENCES.items():
                close(
                    tellegen.frame_jacobian(model, data, q, f.name, key),
                    pin.getFrameJacobian(pm, pd, fid, rf),
                    f"{at}: frame {f.name} Jacobian ({key})",
                )
            tellegen.forward_kinematics(model, data, q)
        assert len(seen) > model.nv, f"{file}: frames compared {sorted(seen)}"


@pytest.mark.parametrize("file", VENDOR[:2])
def test_the_power_balance_closes_on_the_inverse_dynamics_torques(file):
    model = tellegen.load_model(str(ROBOTS / file))
    data = model.create_data()
    for q, v, a, _ in states(model.nv, 3):
        tau = tellegen.rnea(model, data, q, v, a)
        p = tellegen.power_balance(model, data, q, v, a, tau)
        assert abs(p["relative"]) < 1e-12, p
        assert abs(p["joints"]) > 0, p
        # any other torque leaves power unaccounted for
        p = tellegen.power_balance(model, data, q, v, a, tau + 0.1)
        assert abs(p["relative"]) > 1e-6, p


@pytest.mark.parametrize("file", VENDOR[:2])
def test_batches_are_their_single_calls(file):
    model = tellegen.load_model(str(ROBOTS / file))
    data = model.create_data()
    rng = np.random.default_rng(11)
    n, count = model.nv, 1000
    Q, V, A = (rng.uniform(-1, 1, (count, n)) for _ in range(3))
    tau = tellegen.rnea_batch(model, Q, V, A)
    acc = tellegen.aba_batch(model, Q, V, tau)
    m = tellegen.crba_batch(model, Q)
    assert tau.shape == (count, n) and acc.shape == (count, n) and m.shape == (count, n, n)
    for k in range(0, count, 97):
        # rnea_batch runs its own kernel (axis frames, several states per instruction): the same
        # sums, rounded differently; the other two batches are their single calls bit for bit
        single = tellegen.rnea(model, data, Q[k], V[k], A[k])
        np.testing.assert_allclose(tau[k], single, rtol=0, atol=1e-12 * max(1.0, np.abs(single).max()))
        np.testing.assert_array_equal(m[k], tellegen.crba(model, data, Q[k]))
        np.testing.assert_array_equal(acc[k], tellegen.aba(model, data, Q[k], V[k], tau[k]))
    # forward of inverse: the accelerations back
    close(acc, A, "aba_batch(rnea_batch)")
    # a strided view (every other state) is read as it stands
    close(tellegen.rnea_batch(model, Q[::2], V[::2], A[::2]), tau[::2], "strided batch")
    assert tellegen.rnea_batch(model, Q[:0], V[:0], A[:0]).shape == (0, n)


def test_the_graph_and_the_closed_form_of_the_paper_arm():
    model = tellegen.load_model("builtin:paper-arm")
    incidence, vertices, edges = model.graph()
    # Figure 3: O0, the contacts C0,1 C1,2 C2,3, the mass centres C1 C2 C3; 2n branches, 2n - 1
    # reaction chords (a chain's base reaction rides on branch 1), n external chords
    assert vertices == ["O0", "C0,1", "C1", "C1,2", "C2", "C2,3", "C3"], vertices
    assert incidence.shape == (7, 14), incidence.shape
    assert edges == [str(k) for k in range(1, 12)] + ["[2]", "[4]", "[6]"], edges
    # each edge leaves one vertex and enters another; branches leave O0
    np.testing.assert_array_equal(incidence.sum(axis=0), np.zeros(14))
    np.testing.assert_array_equal(np.abs(incidence).sum(axis=0), 2 * np.ones(14))
    np.testing.assert_array_equal(incidence[0, :6], np.ones(6))
    latex = tellegen.closed_form(model)
    assert "a_{11}" in latex, latex[:300]
    c = tellegen.closed_form(model, format="c")
    assert "paper_arm_" in c and "double" in c, c[:300]
    assert "fn " in tellegen.closed_form(model, format="rust")
    with pytest.raises(ValueError, match="argument `format`"):
        tellegen.closed_form(model, format="pdf")


def test_bad_arguments_are_value_errors_naming_them():
    model = tellegen.load_model(str(ROBOTS / VENDOR[0]))
    data = model.create_data()
    q = np.zeros(6)
    cases = [
        ((np.zeros(5), q, q), r"argument `q`: expected a float64 NumPy array of shape \(6,\), got a float64 array of shape \(5,\)"),
        ((q, np.zeros(6, np.float32), q), r"argument `v`: .* got a float32 array of shape \(6,\)"),
        ((q, q, [0.0] * 6), r"argument `a`: .* got a list"),
        ((q, q, np.zeros((6, 1))), r"argument `a`: .* shape \(6, 1\)"),
    ]
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            tellegen.rnea(model, data, *args)
    with pytest.raises(ValueError, match=r"argument `V`: expected .* shape \(3, 6\)"):
        tellegen.rnea_batch(model, np.zeros((3, 6)), np.zeros((4, 6)), np.zeros((3, 6)))
    # a value that is not finite, named by its place in the whole (N, nv) array, row-major
    Q = np.zeros((1000, 6))
    Q[700, 2] = np.nan
    with pytest.raises(ValueError, match=r"argument `q`\[4202\] = NaN is not finite"):
        tellegen.rnea_batch(model, Q, np.zeros((1000, 6)), np.zeros((1000, 6)))
    with pytest.raises(ValueError, match="has no frame `nowhere`"):
        tellegen.frame_placement(model, data, "nowhere")
    with pytest.raises(ValueError, match="argument `reference_frame`"):
        tellegen.frame_jacobian(model, data, q, "tool0", "base")
    other = tellegen.load_model("builtin:paper-arm")
    with pytest.raises(ValueError, match="argument `data` was made for the model"):
        tellegen.crba(other, data, np.zeros(3))


def test_model_files_that_do_not_load_name_the_file_the_field_and_the_value(tmp_path):
    with pytest.raises(OSError, match="cannot read model file"):
        tellegen.load_model(str(tmp_path / "missing.urdf"))
    bad = tmp_path / "bad.toml"
    text = (REPO / "models/paper-arm.toml").read_text()
    bad.write_text(text.replace("mass = ", "mass = -", 1))
    with pytest.raises(ValueError, match=r"bad\.toml: field `.*mass` = -"):
        tellegen.load_model(str(bad))
    with pytest.raises(ValueError, match="unknown built-in model `nothing`"):
        tellegen.load_model("builtin:nothing")


def test_the_model_says_what_it_holds():
    model = tellegen.load_model(str(ROBOTS / VENDOR[0]))
    pm = pin.buildModelFromUrdf(str(ROBOTS / VENDOR[0]))
    assert model.nq == model.nv == 6
    close(model.lower_position_limit, pm.lowerPositionLimit, "lower limits")
    close(model.upper_position_limit, pm.upperPositionLimit, "upper limits")
    close(model.velocity_limit, pm.velocityLimit, "velocity limits")
    close(model.effort_limit, pm.effortLimit, "effort limits")
    close(model.gravity, pm.gravity.linear, "gravity")
    assert "tool0" in model.frame_names
    assert repr(model).startswith('tellegen.Model("ur5", 6 joints: shoulder_pan_joint')
