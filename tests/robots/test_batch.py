"""SceneBatch: bit-identical to a loop over MjData, per-simulation parameters, standing."""

from __future__ import annotations

import copy

import mujoco
import numpy as np
import pytest

from robots import conventions as cv
from robots.b1z1 import Scene, build_scene, load_pinocchio, robot_spec, stand_configuration
from robots.b1z1 import constants as c
from robots.batch import RandomizationRanges, SceneBatch, SimConfig
from robots.bridge import StateBridge

G = 9.81
#: Joint PD gains, per actuator (12 leg joints, 6 arm joints, the gripper).
KP = np.array([500.0] * 12 + [100.0] * 6 + [20.0])
KD = np.array([10.0] * 12 + [2.0] * 6 + [0.5])
#: Parameters that differ between every simulation of the equality tests.
RANGES = RandomizationRanges(table_height=(0.2, 0.5), object_mass=(0.1, 1.0))


@pytest.fixture(scope="module")
def scene():
    return build_scene()


def _bare_scene() -> Scene:
    """The robot on a plane, no table and no object (``add_scene`` needs an object)."""
    spec = robot_spec()
    spec.worldbody.add_geom(
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        contype=cv.WORLD_CONTYPE,
        conaffinity=cv.WORLD_CONAFFINITY,
    )
    model = spec.compile()
    bridge = StateBridge(load_pinocchio(), model)
    qpos, _ = bridge.to_mujoco(stand_configuration(), qpos=model.qpos0.copy())
    spec.add_key(name=c.STAND_KEY, qpos=qpos.tolist())
    return Scene(spec, spec.compile(), bridge, "plane", 0.0, None, 0)


def _object_pos(batch: SceneBatch, scene) -> np.ndarray:
    """(N, 3) object positions in [m] from the batch's qpos."""
    m = scene.model
    adr = m.jnt_qposadr[m.body_jntadr[m.body(scene.info.object_body).id]]
    return batch.qpos[:, adr : adr + 3]


def _stand_target(model: mujoco.MjModel, qadr: np.ndarray) -> np.ndarray:
    return model.key_qpos[model.key(c.STAND_KEY).id][qadr]


def _pd(batch: SceneBatch, target: np.ndarray) -> np.ndarray:
    """PD torques (N, nu) toward ``target`` from the batch's joint state."""
    q, v = batch.qpos, batch.qvel
    return KP * (target - q[:, batch.actuator_qposadr]) - KD * v[:, batch.actuator_dofadr]


def _run(batch: SceneBatch, target: np.ndarray, steps: int, nstep: int = 1) -> None:
    for _ in range(steps):
        batch.step(_pd(batch, target), nstep)


def _touch(batch: SceneBatch, scene) -> np.ndarray:
    """(N, 4) foot touch forces in [N] (FL, FR, RL, RR)."""
    m = scene.model
    adr = [m.sensor_adr[m.sensor(name).id] for name in c.FOOT_TOUCH]
    return batch.sensordata[:, adr]


def _loop(models, steps: int, nstep: int, qadr, vadr, target):
    """The reference: one MjData per model, stepped in a Python loop."""
    datas = []
    for m in models:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key(c.STAND_KEY).id)
        mujoco.mj_forward(m, d)
        datas.append(d)
    for _ in range(steps):
        for m, d in zip(models, datas, strict=True):
            d.ctrl[:] = KP * (target - d.qpos[qadr]) - KD * d.qvel[vadr]
            for _ in range(nstep):
                mujoco.mj_step(m, d)
    return datas


@pytest.mark.parametrize("nstep", [1, 3])
def test_batch_is_bit_identical_to_mjdata_loop(scene, nstep):
    batch = SceneBatch(scene, 3, nthread=2)
    batch.randomize(0, RANGES)
    batch.reset()
    qadr, vadr = batch.actuator_qposadr, batch.actuator_dofadr
    target = _stand_target(scene.model, qadr)
    _run(batch, target, 60, nstep)
    models = [batch.get_model(i) for i in range(3)]
    datas = _loop(models, 60, nstep, qadr, vadr, target)
    for i, d in enumerate(datas):
        np.testing.assert_array_equal(batch.qpos[i], d.qpos)
        np.testing.assert_array_equal(batch.qvel[i], d.qvel)
        np.testing.assert_array_equal(batch.sensordata[i], d.sensordata)
        np.testing.assert_array_equal(batch.get_data(i, models[i]).qpos, d.qpos)
    # The per-simulation values matter: the nominal model gives another trajectory.
    nominal = _loop([scene.model], 60, nstep, qadr, vadr, target)[0]
    assert not np.array_equal(batch.qpos[1], nominal.qpos)


def test_batch_matches_hand_edited_models(scene):
    """The same parameters written into plain MjModels (then mj_setConst) step the same."""
    batch = SceneBatch(scene, 2, nthread=2)
    scale, payload = np.array([0.9, 1.1]), np.array([4.0, 1.0])
    offset, friction = np.array([[0.02, -0.01, 0.0], [-0.03, 0.0, 0.01]]), np.array([0.7, 1.3])
    batch.set_base_mass(scale, payload, offset)
    batch.set_friction(friction)
    batch.set_object_mass([0.2, 0.8])
    batch.reset()
    qadr, vadr = batch.actuator_qposadr, batch.actuator_dofadr
    target = _stand_target(scene.model, qadr)
    _run(batch, target, 50)
    info, base = scene.info, scene.model.body(c.BASE_BODY).id
    obj = scene.model.body(info.object_body).id
    names = info.terrain.geom_names + info.table.geom_names + info.object_geoms
    names += tuple(f"{leg}_foot_0" for leg in c.LEGS)
    geoms = [scene.model.geom(n).id for n in names]
    models = []
    for i in range(2):
        m = copy.copy(scene.model)
        mass = scale[i] * m.body_mass[base] + payload[i]
        m.body_inertia[base] *= mass / m.body_mass[base]
        m.body_mass[base] = mass
        m.body_ipos[base] += offset[i]
        m.geom_friction[geoms, 0] *= friction[i]
        m.body_inertia[obj] *= [0.2, 0.8][i] / m.body_mass[obj]
        m.body_mass[obj] = [0.2, 0.8][i]
        mujoco.mj_setConst(m, mujoco.MjData(m))
        models.append(m)
    for i, d in enumerate(_loop(models, 50, 1, qadr, vadr, target)):
        np.testing.assert_array_equal(batch.qpos[i], d.qpos)


def test_groups_are_indexed_globally():
    configs = [SimConfig(seed=0), SimConfig(seed=1, table_height=0.4), SimConfig(seed=0)]
    batch = SceneBatch(configs, nthread=2)
    assert [g.ids.tolist() for g in batch.groups] == [[0, 2], [1]]
    batch.set_table_height(0.5, ids=[2])
    batch.set_base_mass(payload=[3.0, 6.0], ids=[1, 2])
    batch.reset()
    qadr, vadr = batch.actuator_qposadr, batch.actuator_dofadr
    target = _stand_target(batch.groups[0].scene.model, qadr)
    _run(batch, target, 40)
    models = [batch.get_model(i) for i in range(3)]
    datas = _loop(models, 40, 1, qadr, vadr, target)
    for i, d in enumerate(datas):
        np.testing.assert_array_equal(batch.qpos[i], d.qpos)
    np.testing.assert_array_equal(batch.qpos[1], batch.groups[1].batch.bind("qpos")[0])
    np.testing.assert_allclose(batch.params.table_height, [0.3, 0.4, 0.5])
    np.testing.assert_allclose(batch.params.payload, [0.0, 3.0, 6.0])
    # set() writes the right simulations, in the order of ids.
    batch.set("qvel", np.array([[1.0], [2.0]]) * np.ones(batch.qvel.shape[1]), ids=[2, 1])
    np.testing.assert_array_equal(batch.qvel[:, 0], [datas[0].qvel[0], 2.0, 1.0])
    batch.reset(ids=[2])  # in a group with simulation 0
    np.testing.assert_allclose(batch.time, [0.08, 0.08, 0.0])


def test_heavier_robot_presses_harder(scene):
    batch = SceneBatch(scene, 3, nthread=2)
    batch.set_base_mass(scale=[1.0, 1.0, 1.0], payload=[0.0, 20.0, 0.0])
    batch.set_base_mass(com_offset=[0.08, 0.0, 0.0], ids=[2])
    batch.reset()
    target = _stand_target(scene.model, batch.actuator_qposadr)
    _run(batch, target, 450)
    touches = []
    for _ in range(50):
        _run(batch, target, 1)
        touches.append(_touch(batch, scene))
    touch = np.mean(touches, axis=0)
    total = touch.sum(axis=1)
    assert total[1] - total[0] == pytest.approx(20.0 * G, rel=0.2)
    # A centre of mass moved forward loads the front feet.
    front = touch[:, :2].sum(axis=1) / total
    assert front[2] > front[0] + 0.025  # expected ~0.044: 26 kg x 8 cm over 80 kg x 0.6 m
    assert batch.get_model(1).body(c.BASE_BODY).mass[0] == pytest.approx(
        scene.model.body(c.BASE_BODY).mass[0] + 20.0
    )


def test_table_height_moves_table_and_object(scene):
    batch = SceneBatch(scene, 2, nthread=2)
    batch.set_table_height([0.3, 0.45])
    batch.reset()
    target = _stand_target(scene.model, batch.actuator_qposadr)
    z0 = _object_pos(batch, scene)[:, 2]
    _run(batch, target, 250)
    z = _object_pos(batch, scene)[:, 2]
    assert z[1] - z[0] == pytest.approx(0.15, abs=1e-3)
    np.testing.assert_allclose(z, z0, atol=5e-3)  # it rests on the table, at both heights
    top = scene.model.geom("table_top").id
    tops = [batch.get_data(i).geom_xpos[top, 2] for i in range(2)]
    assert tops[1] - tops[0] == pytest.approx(0.15)
    # The moved table is the table a scene compiled at that height has (pedestal grounded).
    moved, compiled = batch.get_model(1), build_scene(table_height=0.45).model
    for name in scene.info.table.geom_names:
        g = compiled.geom(name).id
        for field in ("geom_pos", "geom_size", "geom_aabb", "geom_rbound"):
            np.testing.assert_allclose(
                getattr(moved, field)[g], getattr(compiled, field)[g], atol=1e-12, err_msg=field
            )


def _push_object(scene, friction, object_mass, force) -> np.ndarray:
    """Object displacement in [m] after 0.4 s of a horizontal (-x) push at its CoM."""
    n = len(friction)
    batch = SceneBatch(scene, n, nthread=2)
    batch.set_friction(friction)
    batch.set_object_mass(object_mass)
    batch.reset()
    target = _stand_target(scene.model, batch.actuator_qposadr)
    obj = scene.model.body(scene.info.object_body).id
    push = np.zeros((n, scene.model.nbody, 6))
    push[:, obj, 0] = -np.asarray(force)
    start = _object_pos(batch, scene)
    batch.set("xfrc_applied", push)
    _run(batch, target, 200)
    return np.linalg.norm(_object_pos(batch, scene) - start, axis=1)


def _object_table_friction(scene) -> float:
    """Sliding friction of the object-table contact (the larger of the two, as MuJoCo)."""
    m, info = scene.model, scene.info
    return max(
        m.geom(info.object_geoms[0]).friction[0], m.geom(info.table.geom_names[0]).friction[0]
    )


def test_friction_scale_changes_sliding(scene):
    m = scene.model
    mu = _object_table_friction(scene)
    mass = m.body(scene.info.object_body).mass[0]
    moved = _push_object(scene, [0.2, 1.0], mass, 0.35 * mu * mass * G)
    assert moved[0] > 0.05  # slides at 0.2 mu
    assert moved[1] < 0.005  # holds at mu


def test_object_mass_changes_sliding(scene):
    mu = 0.2 * _object_table_friction(scene)
    moved = _push_object(scene, [0.2, 0.2], [0.25, 1.0], 2.0 * mu * 0.25 * G)
    assert moved[0] > 0.05
    assert moved[1] < 0.005


@pytest.mark.parametrize("seed", [0, 1])
def test_robot_stands_two_seconds_in_all_sims(scene, seed):
    batch = SceneBatch(scene, 6, nthread=2)
    batch.randomize(seed, RANGES)
    batch.reset()
    target = _stand_target(scene.model, batch.actuator_qposadr)
    _run(batch, target, 250, nstep=4)  # 2 s at a 2 ms step
    q = batch.qpos
    assert np.all(np.isfinite(q))
    assert np.allclose(batch.time, 2.0)
    assert np.all(q[:, 2] > 0.45)
    up = 1.0 - 2.0 * (q[:, 4] ** 2 + q[:, 5] ** 2)  # world z of the trunk's z axis
    assert np.all(up > 0.98)
    assert np.all(np.linalg.norm(q[:, :2], axis=1) < 0.1)
    assert np.all(_touch(batch, scene).min(axis=1) > 50.0)  # on four feet


def test_unactuated_robot_falls(scene):
    """The standing test's criterion is not met without the PD."""
    batch = SceneBatch(scene, 2, nthread=2)
    for _ in range(250):
        batch.step(np.zeros((2, batch.nu)), 4)
    assert np.all(batch.qpos[:, 2] < 0.45)


def test_same_seed_same_randomization(scene):
    p1 = SceneBatch(scene, 4, nthread=1).randomize(5, RANGES)
    p2 = SceneBatch(scene, 4, nthread=1).randomize(np.random.default_rng(5), RANGES)
    p3 = SceneBatch(scene, 4, nthread=1).randomize(6, RANGES)
    for a, b, d in zip(p1, p2, p3, strict=True):
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, d)
    assert np.unique(p1.friction_scale).size == 4


def test_bad_arguments_raise(scene):
    with pytest.raises(ValueError, match="nsim"):
        SceneBatch(scene, 0)
    with pytest.raises(ValueError, match="nsim"):
        SceneBatch(scene)
    with pytest.raises(ValueError, match="nthread"):
        SceneBatch(scene, 2, nthread=0)
    with pytest.raises(ValueError, match="nsim"):
        SceneBatch([SimConfig(), SimConfig()], nsim=3)
    with pytest.raises(ValueError, match="table_height"):
        SimConfig(table_height=0.7)
    batch = SceneBatch(scene, 2, nthread=1)
    with pytest.raises(ValueError, match="ctrl"):
        batch.step(np.zeros((3, batch.nu)))
    with pytest.raises(ValueError, match="ctrl"):
        batch.step(np.full((2, batch.nu), np.nan))
    with pytest.raises(ValueError, match="nstep"):
        batch.step(nstep=0)
    with pytest.raises(ValueError, match="ids"):
        batch.reset(ids=[2])
    with pytest.raises(ValueError, match="ids"):
        batch.set_friction(1.0, ids=[0, 0])
    with pytest.raises(ValueError, match="scale"):
        batch.set_friction(0.0)
    with pytest.raises(ValueError, match="scale"):
        batch.set_base_mass(scale=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="payload"):
        batch.set_base_mass(payload=-1.0)
    with pytest.raises(ValueError, match="com_offset"):
        batch.set_base_mass(com_offset=[0.0, 0.0])
    with pytest.raises(ValueError, match="height"):
        batch.set_table_height(0.7)
    with pytest.raises(ValueError, match="mass"):
        batch.set_object_mass(-0.1)
    with pytest.raises(ValueError, match="ranges.payload"):
        batch.randomize(0, RandomizationRanges(payload=(2.0, 1.0)))
    with pytest.raises(ValueError, match="i must be"):
        batch.get_model(2)
    with pytest.raises(ValueError, match="sensordata"):
        batch.set("sensordata", 0.0)
    nothing = SceneBatch(_bare_scene(), 1, nthread=1)
    with pytest.raises(ValueError, match="no table"):
        nothing.set_table_height(0.3)
    with pytest.raises(ValueError, match="no object"):
        nothing.set_object_mass(0.3)

    mixed = _mixed_batch()
    with pytest.raises(ValueError, match="qpos"):
        mixed.get("qpos")
    assert mixed.sensordata.shape[0] == 2  # same sizes in both groups


def _mixed_batch() -> SceneBatch:
    """Simulation 0 without table and object, simulation 1 the default scene."""

    def build(cfg: SimConfig) -> Scene:
        return _bare_scene() if cfg.object_category is None else build_scene()

    configs = [SimConfig(table_height=0.0, object_category=None), SimConfig()]
    return SceneBatch(configs, nthread=1, build=build)


def test_randomize_leaves_absent_table_and_object_alone():
    params = _mixed_batch().randomize(0, RANGES)
    assert np.isnan(params.table_height[0]) and np.isnan(params.object_mass[0])
    assert 0.2 <= params.table_height[1] <= 0.5 and 0.1 <= params.object_mass[1] <= 1.0
