import dataclasses

import mujoco
import numpy as np
import pytest
import torch

from hlc.env import OUTCOMES, EnvConfig, LocoManipEnv, group_dim
from hlc.env.config import RewardConfig
from hlc.env.loco_manip_env import body_contact_masks, body_touching
from hlc.env.scene_pool import NO_TABLE, ScenePool
from hlc.lowlevel import make_lowlevel

CATS = ("cuboidal", "spherical")


def _kinematic():
    return make_lowlevel("kinematic")


SMALL = dict(
    num_envs=2,
    pool_size=2,
    teacher_fraction=0.5,
    terrains=("plane",),
    categories=("cuboidal", "spherical"),
)


@pytest.fixture(scope="module")
def env():
    return LocoManipEnv(EnvConfig(**SMALL, episode_steps=4, seed=3))


def test_observation_groups_match_terms(env):
    obs = env.get_observations()
    n = env.num_envs
    assert obs["proprio"].shape == (n, group_dim(env.proprio_terms))
    assert obs["privileged"].shape == (n, group_dim(env.privileged_terms))
    assert obs["points"].shape == (n, env.cfg.points, 3)
    assert obs["points_mask"].shape == (n, env.cfg.points)
    assert obs["shape_latent"].shape[0] == n
    assert obs["role"][:, 0].tolist() == [0.0, 1.0]
    for v in obs.values():
        assert torch.isfinite(v).all()


def test_step_shapes_and_timeout(env):
    rng = np.random.default_rng(0)
    ended = []
    for _ in range(4):
        a = torch.as_tensor(rng.uniform(-0.3, 0.3, (env.num_envs, 9)), dtype=torch.float32)
        obs, rew, done, extras = env.step(a)
        assert rew.shape == (env.num_envs,) and torch.isfinite(rew).all()
        assert done.dtype == torch.bool
        ended += env.last_episodes
    # The budget is 4 steps: every env ended exactly once by the 4th step.
    assert sorted(e["env"] for e in ended) == [0, 1]
    for e in ended:
        assert e["outcome"] in OUTCOMES and e["outcome"] != "lifted"
        assert e["steps"] <= 4
    assert "log" in extras and "Episode/success" in extras["log"]


def test_bad_actions_and_config_raise(env):
    with pytest.raises(ValueError, match="actions must have shape"):
        env.step(torch.zeros(env.num_envs, 8))
    with pytest.raises(ValueError, match="teacher_fraction"):
        EnvConfig(teacher_fraction=1.5)
    with pytest.raises(ValueError, match="terrains"):
        EnvConfig(terrains=("lava",))
    with pytest.raises(ValueError, match="table_height_range"):
        EnvConfig(table_height_range=(0.4, 0.2))


def test_same_seed_same_numbers():
    cfg = EnvConfig(**SMALL, seed=11, episode_steps=10)
    a, b = LocoManipEnv(cfg), LocoManipEnv(cfg)
    act = torch.full((2, 9), 0.2)
    for _ in range(2):
        oa, ra, _, _ = a.step(act)
        ob, rb, _, _ = b.step(act)
    for k in oa.keys():
        assert torch.equal(oa[k], ob[k]), k
    assert torch.equal(ra, rb)


def test_recycled_models_give_the_same_episodes(monkeypatch):
    """Resets that reuse an ended episode's model and data run as fresh copies do."""
    import hlc.env.loco_manip_env as lme

    cfg = EnvConfig(
        **{**SMALL, "pool_size": 1, "categories": ("cuboidal",)}, seed=5, episode_steps=3
    )
    real = mujoco.MjData
    runs = []
    for spares in (lme.MAX_SPARES, 0):
        monkeypatch.setattr(lme, "MAX_SPARES", spares)
        made = []
        monkeypatch.setattr(mujoco, "MjData", lambda m, made=made: made.append(m) or real(m))
        env = LocoManipEnv(cfg)
        rng = np.random.default_rng(0)
        trace = []
        for _ in range(7):  # two whole episodes per env and a step of a third
            a = torch.as_tensor(rng.uniform(-1, 1, (2, 9)), dtype=torch.float32)
            obs, rew, _, _ = env.step(a)
            trace.append((obs["proprio"].clone(), obs["privileged"].clone(), rew.clone()))
        runs.append((trace, len(made)))
    (reused, n_reused), (fresh, n_fresh) = runs
    assert n_fresh - n_reused >= 3  # 6 resets after the first 2: most reused a model
    for a, b in zip(reused, fresh, strict=True):
        for x, y in zip(a, b, strict=True):
            assert torch.equal(x, y)


def test_table_height_and_object_on_it(env):
    slot = env.slots[0]
    h = slot.spec.params.table_height
    m, d = slot.model, slot.data
    obj = d.xpos[slot.object_body]
    if h >= NO_TABLE:
        top = m.geom("table_top").id
        top_z = d.geom_xpos[top, 2] + m.geom_size[top, 2]
        assert top_z == pytest.approx(h, abs=1e-6)
        assert slot.support_z == pytest.approx(h, abs=1e-6)
    assert obj[2] > slot.support_z - 0.01


def _object_qpos(slot) -> int:
    return slot.model.jnt_qposadr[slot.model.body_jntadr[slot.object_body]]


def _slide_object(slot, dx: float = 0.15) -> None:
    adr = _object_qpos(slot)
    slot.data.qpos[adr] += dx  # slide the object along the table
    slot.data.qpos[adr + 2] += 0.005
    mujoco.mj_forward(slot.model, slot.data)


def test_moving_the_object_counts_as_success_once_it_stays_one_second():
    env = LocoManipEnv(EnvConfig(**SMALL, seed=5, episode_steps=50), perception=False)
    assert env.cfg.success_hold_steps == 10  # 1 s at 10 Hz
    slot = env.slots[0]
    _slide_object(slot)
    _, rew, done, _ = env.step(torch.zeros(2, 9))
    assert not bool(done[0]) and rew[0] > 0.5  # the completion reward at the first crossing
    for _ in range(9):
        _, rew, done, _ = env.step(torch.zeros(2, 9))
        assert not bool(done[0])
    _, rew, done, _ = env.step(torch.zeros(2, 9))
    assert bool(done[0])
    e = env.last_episodes[0]
    assert e["outcome"] == "success" and e["success"] and e["success_first_crossing"]
    assert e["steps"] == 11


def test_without_the_hold_the_first_crossing_ends_the_episode():
    cfg = EnvConfig(**SMALL, seed=5, episode_steps=50, success_hold=0.0)
    env = LocoManipEnv(cfg, perception=False)
    _slide_object(env.slots[0])
    _, rew, done, _ = env.step(torch.zeros(2, 9))
    assert bool(done[0]) and env.last_episodes[0]["outcome"] == "success"
    assert env.last_episodes[0]["success"] and rew[0] > 0.5


def test_an_object_moved_then_knocked_off_the_table_is_not_a_success():
    cfg = dataclasses.replace(
        EnvConfig(**SMALL, seed=6, episode_steps=50), table_height_range=(0.3, 0.4)
    )
    env = LocoManipEnv(cfg, perception=False)
    slot = env.slots[1]
    _slide_object(slot)
    _, _, done, _ = env.step(torch.zeros(2, 9))
    assert not bool(done[1])
    adr = _object_qpos(slot)
    slot.data.qpos[adr : adr + 3] = (2.5, 2.5, 0.1)  # then off the table, on the floor
    mujoco.mj_forward(slot.model, slot.data)
    _, _, done, _ = env.step(torch.zeros(2, 9))
    assert bool(done[1])
    e = env.last_episodes[-1]
    assert e["outcome"] == "dropped" and not e["success"] and e["success_first_crossing"]


def test_an_object_off_its_support_when_the_hold_is_up_is_unsettled():
    cfg = dataclasses.replace(
        EnvConfig(**SMALL, seed=6, episode_steps=50), table_height_range=(0.3, 0.4)
    )
    env = LocoManipEnv(cfg, perception=False)
    slot = env.slots[1]
    _slide_object(slot)
    for _ in range(10):  # it moved at step 1: the hold is up at step 11
        _, _, done, _ = env.step(torch.zeros(2, 9))
        assert not bool(done[1])
    # before the 11th step, lift it off beside the table: it falls for one step, lower
    # than on its support but not yet dropped
    adr = _object_qpos(slot)
    start_z = slot.start_obj_pos[2]
    slot.data.qpos[adr : adr + 3] = (2.5, 2.5, start_z - 0.5 * cfg.drop_depth + 0.03)
    slot.data.qvel[slot.model.jnt_dofadr[slot.model.body_jntadr[slot.object_body]] :][:6] = 0
    mujoco.mj_forward(slot.model, slot.data)
    _, rew, done, _ = env.step(torch.zeros(2, 9))
    assert bool(done[1]) and rew[1] < -0.5
    e = env.last_episodes[-1]
    assert e["outcome"] == "unsettled" and not e["success"] and e["success_first_crossing"]


def test_a_hold_pending_at_the_budget_is_decided_after_it():
    env = LocoManipEnv(EnvConfig(**SMALL, seed=5, episode_steps=4), perception=False)
    for _ in range(2):
        env.step(torch.zeros(2, 9))
    _slide_object(env.slots[0])
    ended, time_left = [], []
    for _ in range(12):
        env.step(torch.zeros(2, 9))
        ended += [e for e in env.last_episodes if e["env"] == 0]
        if ended:
            break
        time_left.append(float(env.observation_arrays["proprio"][0, -1]))
    assert ended[0]["outcome"] == "success" and ended[0]["steps"] == 13
    assert time_left[1] == 0.0 and min(time_left) == 0.0  # past the budget: 0, not negative


def test_dropping_the_object_is_a_failure():
    cfg = dataclasses.replace(EnvConfig(**SMALL, seed=6), table_height_range=(0.3, 0.4))
    env = LocoManipEnv(cfg, perception=False)
    slot = env.slots[1]
    adr = slot.model.jnt_qposadr[slot.model.body_jntadr[slot.object_body]]
    slot.data.qpos[adr : adr + 3] = (2.5, 2.5, 0.1)  # off the table, on the floor
    mujoco.mj_forward(slot.model, slot.data)
    _, rew, done, _ = env.step(torch.zeros(2, 9))
    assert bool(done[1]) and env.last_episodes[-1]["outcome"] == "dropped"
    assert rew[1] < -0.5


def _body_contact_env(weight: float) -> LocoManipEnv:
    cfg = dataclasses.replace(
        EnvConfig(**SMALL, seed=5, episode_steps=50),
        table_height_range=(0.3, 0.4),
        rewards=RewardConfig(body_contact=weight),
    )
    return LocoManipEnv(cfg, perception=False)


def test_body_contact_masks_name_the_trunk_legs_and_arm_not_the_feet_or_gripper():
    env = _body_contact_env(0.1)
    slot = env.slots[0]
    m = slot.model
    body, world = body_contact_masks(m, m.body("base").id, slot.object_geoms)
    penalized = {m.geom(g).name for g in np.flatnonzero(body[: m.ngeom])}
    assert {"trunk_0", "FL_calf_0", "RR_thigh_0", "link02_0", "link04_0"} <= penalized
    assert not penalized & {"FL_foot_0", "gripper_palm", "gripper_upper_jaw", "link06_0"}
    others = {m.geom(g).name for g in np.flatnonzero(world[: m.ngeom])}
    assert {"table_top", "table_pedestal", "terrain_plane"} <= others
    assert not others & {m.geom(g).name for g in slot.object_geoms}
    assert not body[-1] and not world[-1]  # the padded row flex contacts index with -1
    assert not _body_contact_env(0.0)._contact_masks  # off: nothing computed


def test_body_contact_penalizes_the_trunk_on_the_table():
    """The same state with and without the penalty: the rewards differ by its weight."""
    rewards = []
    for weight in (0.5, 0.0):
        env = _body_contact_env(weight)
        slot = env.slots[0]
        m, d = slot.model, slot.data
        top = m.geom("table_top").id
        # Move the table (a mocap body) and the object on it so the top cuts the trunk.
        shift = d.geom_xpos[m.geom("trunk_0").id] - d.geom_xpos[top]
        shift[2] -= m.geom_size[top, 2]
        d.mocap_pos[m.body_mocapid[m.body("table").id]] += shift
        adr = m.jnt_qposadr[m.body_jntadr[slot.object_body]]
        d.qpos[adr : adr + 3] += shift
        mujoco.mj_forward(m, d)
        if weight > 0:
            assert body_touching(d, slot.body_geoms, slot.world_geoms)
            other = env.slots[1]
            assert not body_touching(other.data, other.body_geoms, other.world_geoms)
        rewards.append(env.step(torch.zeros(2, 9))[1])
    assert float(rewards[1][0] - rewards[0][0]) == pytest.approx(0.5, abs=1e-6)
    assert float(rewards[1][1]) == pytest.approx(float(rewards[0][1]), abs=1e-6)
    with pytest.raises(ValueError, match="rewards.body_contact"):
        RewardConfig(body_contact=-0.1)


def test_worker_envs_balance_the_roles():
    from hlc.env.subproc_env import worker_envs

    assert [w.tolist() for w in worker_envs(32, 24, 2)] == [
        list(range(12)) + [24, 25, 26, 27],
        list(range(12, 24)) + [28, 29, 30, 31],
    ]
    assert [w.tolist() for w in worker_envs(5, 5, 2)] == [[0, 1, 2], [3, 4]]
    # a role split that would leave a worker empty falls back to contiguous blocks
    assert [w.tolist() for w in worker_envs(3, 1, 3)] == [[0], [1], [2]]


def test_subprocess_env_matches_layout_and_steps():
    from hlc.env.subproc_env import SubprocLocoManipEnv

    cfg = EnvConfig(**{**SMALL, "num_envs": 6, "teacher_fraction": 4 / 6}, workers=2, seed=2)
    env = SubprocLocoManipEnv(cfg, perception=False)
    try:
        obs = env.get_observations()
        assert obs["role"][:, 0].tolist() == [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]
        assert env.num_teacher_envs == 4
        # Worker 0 runs teachers 0-1 and student 4 with seed 2: the same as a one-process
        # env of those three
        ref = LocoManipEnv(
            dataclasses.replace(cfg, num_envs=3, workers=1, teacher_fraction=2 / 3),
            perception=False,
        )
        mine = [0, 1, 4]
        act = torch.full((6, 9), 0.1)
        for _ in range(2):
            obs, rew, done, _ = env.step(act)
            r_obs, r_rew, _, _ = ref.step(act[mine])
        assert torch.equal(obs["proprio"][mine], r_obs["proprio"])
        assert torch.equal(obs["role"][mine], r_obs["role"])
        assert torch.equal(rew[mine], r_rew)
        with pytest.raises(ValueError, match="actions must have shape"):
            env.step(torch.zeros(3, 9))
    finally:
        env.close()
    with pytest.raises(ValueError, match="workers"):
        EnvConfig(num_envs=2, workers=3)


def test_checkpoint_with_another_layout_is_refused(tmp_path):
    from hlc.algorithms import TeacherStudentConfig, make_train_cfg
    from hlc.training.runner import HlcRunner

    algo = TeacherStudentConfig(num_steps_per_env=2)
    env = LocoManipEnv(EnvConfig(**SMALL, seed=1), perception=False)
    runner = HlcRunner(env, make_train_cfg(algo), None, progress=False)
    path = tmp_path / "ck.pt"
    runner.save(str(path))
    # Same layout: loads; the normalizer statistics and actions round-trip.
    again = HlcRunner(env, make_train_cfg(algo), None, progress=False)
    again.load(str(path))
    obs = env.get_observations()
    p1, p2 = runner.get_inference_policy(), again.get_inference_policy()
    assert torch.equal(p1(obs), p2(obs))
    # Another point count: refused, naming the group.
    other = LocoManipEnv(EnvConfig(**SMALL, seed=1, points=32), perception=False)
    runner2 = HlcRunner(other, make_train_cfg(algo), None, progress=False)
    with pytest.raises(ValueError, match=r"group 'points': checkpoint \[64, 3\], env \[32, 3\]"):
        runner2.load(str(path))


@pytest.mark.parametrize("backend", sorted(__import__("hlc.lowlevel").lowlevel.LOWLEVELS))
def test_every_backend_smoke(backend):
    """Build, reset, zero and random actions: shapes from the term lists, no NaN."""
    cfg = EnvConfig(**{**SMALL, "pool_size": 1}, backend=backend, episode_steps=3, seed=4)
    env = LocoManipEnv(cfg)
    assert env.num_actions == env.slots[0].backend.action_dim
    rng = np.random.default_rng(0)
    for action in (np.zeros((2, env.num_actions)), rng.uniform(-1, 1, (2, env.num_actions))):
        obs, rew, done, _ = env.step(torch.as_tensor(action, dtype=torch.float32))
        assert obs["proprio"].shape == (2, group_dim(env.proprio_terms))
        assert obs["privileged"].shape == (2, group_dim(env.privileged_terms))
        assert all(torch.isfinite(v).all() for v in obs.values())
        assert torch.isfinite(rew).all()


def test_learned_lowlevel_checkpoint_reaches_the_backend():
    ckpt = "hlc/assets/locomotion/full.pt"
    env = LocoManipEnv(EnvConfig(**SMALL, backend="rl", lowlevel_checkpoint=ckpt))
    assert env.slots[0].backend.variant == "full"
    obs, *_ = env.step(torch.zeros(env.num_envs, env.num_actions))
    assert torch.isfinite(obs["proprio"]).all()
    with pytest.raises(ValueError, match="only used by the 'rl' and 'qp\\+rl' backends"):
        EnvConfig(lowlevel_checkpoint=ckpt)
    with pytest.raises(ValueError, match="lowlevel_checkpoint: no file"):
        EnvConfig(backend="rl", lowlevel_checkpoint="missing.pt")


def test_qp_decimation_reaches_the_backend():
    small = {**SMALL, "num_envs": 1, "workers": 1}
    cfg = EnvConfig(**small, backend="qp", qp_decimation=4, episode_steps=2)
    env = LocoManipEnv(cfg, perception=False)
    assert env.slots[0].backend.decimation == 4
    obs, rew, *_ = env.step(torch.zeros(1, env.num_actions))
    assert torch.isfinite(obs["proprio"]).all() and torch.isfinite(rew).all()
    with pytest.raises(ValueError, match="qp_decimation"):
        EnvConfig(backend="qp", qp_decimation=5)
    with pytest.raises(ValueError, match="qp_decimation is only used by the 'qp' backend"):
        EnvConfig(qp_decimation=2)


def test_qp_physics_dt_reaches_the_backend_and_its_scene():
    small = {**SMALL, "num_envs": 1, "workers": 1}
    cfg = EnvConfig(**small, backend="qp", qp_physics_dt=0.005, qp_decimation=2, episode_steps=2)
    env = LocoManipEnv(cfg, perception=False)
    backend = env.slots[0].backend
    assert backend.physics_dt == 0.005 and backend.decimation == 2
    assert env.decimation == 20  # physics steps per 0.1 s high-level step
    slot = env.slots[0]
    assert slot.model.opt.timestep == 0.005
    t0 = slot.data.time
    obs, rew, *_ = env.step(torch.zeros(1, env.num_actions))
    assert torch.isfinite(obs["proprio"]).all() and torch.isfinite(rew).all()
    assert slot.data.time - t0 == pytest.approx(0.1)
    with pytest.raises(ValueError, match="qp_physics_dt"):
        EnvConfig(backend="qp", qp_physics_dt=0.01)
    with pytest.raises(ValueError, match="qp_physics_dt must divide control_dt"):
        EnvConfig(backend="qp", qp_physics_dt=0.003)
    with pytest.raises(ValueError, match="qp_physics_dt is only used by the 'qp' backend"):
        EnvConfig(qp_physics_dt=0.005)


def test_runner_gives_the_workers_the_cores_during_rollouts():
    # with env workers the parent infers on one thread and updates on all of them;
    # afterwards its thread count and the algorithm's update are as before
    from hlc.algorithms import TeacherStudentConfig, make_train_cfg
    from hlc.env.subproc_env import SubprocLocoManipEnv
    from hlc.training.runner import HlcRunner

    cfg = EnvConfig(**{**SMALL, "num_envs": 2}, workers=2, seed=2)
    env = SubprocLocoManipEnv(cfg, perception=False)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        runner = HlcRunner(
            env, make_train_cfg(TeacherStudentConfig(num_steps_per_env=2)), None, progress=False
        )
        seen = {"step": set(), "update": set()}
        step, update = env.step, runner.alg.update

        def spy_step(actions):
            seen["step"].add(torch.get_num_threads())
            return step(actions)

        def spy_update(*args, **kwargs):
            seen["update"].add(torch.get_num_threads())
            return update(*args, **kwargs)

        env.step, runner.alg.update = spy_step, spy_update
        runner.learn(2)
        assert seen == {"step": {1}, "update": {2}}
        assert torch.get_num_threads() == 2
        assert runner.alg.update is spy_update  # what it was before learn()
    finally:
        torch.set_num_threads(threads)
        env.close()


def test_fill_writes_terms_in_order_and_checks_sizes():
    from hlc.env.observations import ObsTerm, RobotSnapshot, fill

    z3 = np.zeros(3)
    snap = RobotSnapshot(z3, z3, z3, np.eye(3), z3, z3, z3, z3, z3, z3, np.eye(3))
    terms = (
        ObsTerm("flat", 2, lambda s: np.array([1.0, 2.0])),
        ObsTerm("matrix", 4, lambda s: np.array([[3.0, 4.0], [5.0, 6.0]])),  # flattened
        ObsTerm("list", 1, lambda s: [7.0]),
    )
    out = np.zeros(7, np.float32)
    fill(terms, snap, out)
    assert out.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    bad = (ObsTerm("short", 3, lambda s: np.zeros(2)),)
    with pytest.raises(ValueError, match="'short' has size 2, expected 3"):
        fill(bad, snap, np.zeros(3, np.float32))


def test_held_out_pools_never_share_an_object_with_a_training_pool():
    train = {e.seed for s in (0, 1) for e in ScenePool(_kinematic(), ("plane",), CATS, 6, s)}
    held = [e.seed for e in ScenePool(_kinematic(), ("plane",), CATS, 6, 0, held_out=True)]
    assert min(held) >= 2**31 > max(train) and len(set(held)) == 6
    cfg = EnvConfig(**SMALL, seed=3, objects="held_out")
    env = LocoManipEnv(cfg, perception=False)
    assert all(e.seed >= 2**31 for e in env.pool.entries)
    with pytest.raises(ValueError, match="objects"):
        EnvConfig(objects="test")
    with pytest.raises(ValueError, match="success_hold"):
        EnvConfig(success_hold=0.15)  # not a multiple of the 0.1 s step


def test_the_command_filter_low_passes_what_the_low_level_receives(monkeypatch):
    """``f <- k f + (1 - k) a`` per step, the gripper unfiltered, zero at each episode."""
    env = LocoManipEnv(
        EnvConfig(**SMALL, episode_steps=3, seed=3, command_time_constant=0.28, success_hold=0)
    )
    keep = np.exp(-0.1 / 0.28)
    assert env.cfg.command_keep == pytest.approx(keep)
    sent: list[np.ndarray] = []
    backend = env.slots[0].backend
    convert = backend.command_from_action

    def recording(action):
        sent.append(np.array(action))
        return convert(action)

    monkeypatch.setattr(backend, "command_from_action", recording)
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1.0, 1.0, (3, env.num_envs, 9))
    f = np.zeros(9)
    for t in range(3):
        sent.clear()
        env.step_arrays(actions[t])
        f[:-1] = keep * f[:-1] + (1 - keep) * actions[t, 0, :-1]
        f[-1] = actions[t, 0, -1]
        np.testing.assert_allclose(sent[0], f, rtol=0, atol=1e-12)
    # the budget of 3 steps ended the episode: the filter starts again from zero
    np.testing.assert_array_equal(env.filtered_actions, 0.0)
    with pytest.raises(ValueError, match="command_time_constant"):
        EnvConfig(**SMALL, command_time_constant=-0.1)


def test_without_the_command_filter_the_low_level_gets_the_action(monkeypatch):
    env = LocoManipEnv(EnvConfig(**SMALL, episode_steps=3, seed=3))
    assert env.cfg.command_keep == 0.0
    sent: list[np.ndarray] = []
    backend = env.slots[0].backend
    convert = backend.command_from_action
    monkeypatch.setattr(
        backend, "command_from_action", lambda a: sent.append(np.array(a)) or convert(a)
    )
    a = np.random.default_rng(2).uniform(-1.0, 1.0, (env.num_envs, 9))
    env.step_arrays(a)
    np.testing.assert_array_equal(sent[0], a[0])


def test_the_settle_penalty_charges_object_motion_during_the_hold():
    """Two envs on the same seed, one with ``rewards.settle``: only the hold's steps differ."""
    rewards = []
    for settle in (0.0, 2.0):
        cfg = EnvConfig(**SMALL, seed=5, episode_steps=50, rewards=RewardConfig(settle=settle))
        env = LocoManipEnv(cfg, perception=False)
        slot = env.slots[0]
        _slide_object(slot)
        r0 = float(env.step(torch.zeros(2, 9))[1][0])  # the crossing: no penalty yet
        _slide_object(slot, 0.03)  # pushed on 3 cm during the hold
        r1 = float(env.step(torch.zeros(2, 9))[1][0])
        rewards.append((r0, r1))
    (a0, a1), (b0, b1) = rewards
    assert b0 == pytest.approx(a0, abs=1e-9)
    # 3 cm in one 0.1 s step is 0.3 m/s: a penalty of 2 x 0.3 (the settling itself adds a
    # little motion, the same in both)
    assert a1 - b1 == pytest.approx(0.6, abs=0.05)
    with pytest.raises(ValueError, match="rewards.settle"):
        RewardConfig(settle=-1.0)
