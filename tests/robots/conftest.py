import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import conventions as cv


def robot_on_plane(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """Compile a robot spec with a ground plane added."""
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[5, 5, 0.1],
        contype=cv.WORLD_CONTYPE,
        conaffinity=cv.WORLD_CONAFFINITY,
    )
    return spec.compile()


def random_configuration(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """A random configuration within joint limits (base anywhere within 1 m)."""
    lo = np.maximum(model.lowerPositionLimit, -np.pi)
    hi = np.minimum(model.upperPositionLimit, np.pi)
    q = pin.randomConfiguration(model, lo, hi)
    if model.joints[1].shortname() == "JointModelFreeFlyer":
        q[:3] = rng.uniform(-1, 1, 3)
    return q


def compare_engines(pin_model, mj_model, bridge, frames, n, seed):
    """Max frame-position error [m], relative M and nle errors over n random states."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    pdata = pin_model.createData()
    data = mujoco.MjData(mj_model)
    pos_err = m_err = nle_err = 0.0
    for _ in range(n):
        q = random_configuration(pin_model, rng)
        v = rng.normal(size=pin_model.nv)
        bridge.to_mujoco(q, v, data.qpos, data.qvel)
        mujoco.mj_forward(mj_model, data)
        pin.framesForwardKinematics(pin_model, pdata, q)
        for f in frames:
            fid = pin_model.getFrameId(f, pin.FrameType.BODY)
            pos_err = max(pos_err, np.linalg.norm(pdata.oMf[fid].translation - data.site(f).xpos))
        M = np.zeros((mj_model.nv, mj_model.nv))
        mujoco.mj_fullM(mj_model, data, M)
        T = bridge.velocity_map(data.qpos)
        Mp = pin.crba(pin_model, pdata, q)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        m_err = max(m_err, np.abs(Mp - T.T @ M @ T).max() / np.abs(Mp).max())
        # v_mj = T(q) v  =>  nle_pin = T^T (bias_mj + M_mj dT/dt v); dT/dt v = R (w x v_lin).
        tdot_v = np.zeros(mj_model.nv)
        if bridge.free_v is not None:
            a = bridge.free_v
            tdot_v[a : a + 3] = bridge.base_rotation(data.qpos) @ np.cross(v[3:6], v[0:3])
        nle = pin.nonLinearEffects(pin_model, pdata, q, v)
        nle_mj = T.T @ (data.qfrc_bias + M @ tdot_v)
        nle_err = max(nle_err, np.abs(nle - nle_mj).max() / np.abs(nle).max())
    return pos_err, m_err, nle_err


@pytest.fixture(scope="session")
def b1z1_robot_model():
    from robots import b1z1

    return robot_on_plane(b1z1.robot_spec())
