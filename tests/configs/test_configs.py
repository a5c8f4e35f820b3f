"""The Torobo MJCF: compiles, equals the body facts, and MuJoCo and Pinocchio agree on it."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

from torobo.configs import ROBOTS_DIR

MODEL = ROBOTS_DIR / "torobo.xml"
FACTS = yaml.safe_load((ROBOTS_DIR / "torobo_body_facts.yaml").read_text())
HAND_MASS = 0.527


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(MODEL))


def test_structure(model):
    """20 hinge joints, one torque motor each, 1 ms implicitfast, a site at each hand."""
    assert model.njnt == model.nv == model.nu == 20
    assert all(t == mujoco.mjtJoint.mjJNT_HINGE for t in model.jnt_type)
    assert model.opt.timestep == pytest.approx(FACTS["simulation"]["timestep"])
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for side in ("left_arm", "right_arm"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{side}/hand") >= 0


@pytest.mark.parametrize(
    "body", [b for b in FACTS["bodies"] if b["parent"] != "world"], ids=lambda b: b["name"]
)
def test_body_equals_facts(model, body):
    """Pose, inertia, joint range, armature and torque limit of each body equal the facts."""
    b = model.body(body["name"])
    assert model.body(int(b.parentid[0])).name == body["parent"]
    np.testing.assert_allclose(b.pos, body["pos"], atol=1e-9)
    quat = np.array(body.get("quat", [1, 0, 0, 0]), dtype=float)
    np.testing.assert_allclose(b.quat, quat / np.linalg.norm(quat), atol=1e-6)
    inertial = body["inertial"]
    assert b.mass[0] == pytest.approx(inertial["mass"])
    np.testing.assert_allclose(b.ipos, inertial["pos"], atol=1e-9)
    np.testing.assert_allclose(np.sort(b.inertia), np.sort(inertial["diaginertia"]), rtol=1e-6)
    j = model.joint(body["joint"]["name"])
    assert int(j.bodyid[0]) == int(b.id)
    np.testing.assert_allclose(j.range, body["joint"]["range"], atol=1e-9)
    assert model.dof_armature[int(j.dofadr[0])] == pytest.approx(
        FACTS["simulation"]["joint_armature"]
    )
    motor = model.actuator(body["joint"]["name"])
    limit = body["joint"]["torque_limit"]
    np.testing.assert_allclose(motor.forcerange, [-limit, limit])
    np.testing.assert_allclose(motor.ctrlrange, [-limit, limit])


def test_base_and_hands(model):
    """The base is welded to the world; each hand lumps the facts' finger mass onto link_7."""
    assert model.body("base_link").mass[0] == pytest.approx(56.049)
    assert model.body("base_link").jntnum[0] == 0
    for side in ("left_arm", "right_arm"):
        hand = model.body(f"{side}/hand")
        assert hand.jntnum[0] == 0
        assert model.body(int(hand.parentid[0])).name == f"{side}/link_7"
        assert hand.mass[0] == pytest.approx(HAND_MASS)


def test_mujoco_and_pinocchio_inverse_dynamics_agree(model):
    """mj_inverse and Pinocchio's rnea from the same file agree to 1e-9 at random states."""
    pmodel = pin.buildModelFromMJCF(str(MODEL))
    pdata = pmodel.createData()
    names = [model.joint(i).name for i in range(model.njnt)]
    assert list(pmodel.names)[1:] == names
    model = model.__copy__()
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # contacts are not in RNEA
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        dq, ddq = rng.normal(size=(2, model.nv)) * 2.0
        data.qpos[:], data.qvel[:], data.qacc[:] = q, dq, ddq
        mujoco.mj_inverse(model, data)
        tau = pin.rnea(pmodel, pdata, q, dq, ddq)
        np.testing.assert_allclose(tau, data.qfrc_inverse, atol=1e-9, rtol=0)
