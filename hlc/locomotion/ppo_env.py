"""PPOLocomotionEnv: the learned low level's PPO environment (an rsl-rl ``VecEnv``).

``num_envs`` rows, each driving one B1 + Z1 of a :class:`robots.batch.SceneBatch` of
the ``rl`` backend's scene (:meth:`hlc.lowlevel.rl.RLLowLevel.build_scene`: MuJoCo
position-PD actuators with the policy's gains, 5 ms physics). One env step is one
policy tick (``control_dt`` = 20 ms, 4 physics steps):

- **Actions** (12, normalized, clipped to +-``ACTION_CLIP``): leg PD targets
  ``default + ACTION_SCALE * a``, as :meth:`RLLowLevel.apply` sets them. The arm holds
  :data:`~hlc.lowlevel.base.ARM_READY` by PD plus gravity/Coriolis feed-forward
  (``qfrc_bias / kp`` as a target offset, the rl backend's arm control, without its
  IK); the gripper target is open.
- **Observations.** Group ``policy``: exactly :func:`~hlc.locomotion.observations.
  build_observation`'s ``legs`` layout, vectorized (:func:`policy_observations`). The
  EE target is the one the rl backend holds after a reset: the EE pose with the arm
  ready on a standing robot, fixed in the base's heading frame (terrain under the
  base, its yaw), expressed in the measured base frame every step. The clock is one
  :class:`~hlc.locomotion.gait_clock.GaitClock` per row and ``base_ref_error`` one
  :class:`~hlc.locomotion.base_tracker.BaseTracker` per row (the QP's base pose
  reference), both advanced under the command before each observation in the rl
  backend's order (clock, then reference, from the measured base and feet). Base and
  joint states are read from ``qpos``/``qvel`` after the step; the rl backend reads its
  base velocity and the tracker's inputs from MuJoCo's derived fields, which after
  ``mj_step`` describe the state one physics step (5 ms) earlier except after its
  ``mj_forward`` at the end of each ``step`` call. Group ``critic``: the same plus
  :data:`PRIVILEGED_TERMS` (friction and mass scale, CoM offset, base height above the
  terrain, foot contacts, the push force).
- **Commands** are redrawn every ``command_interval_s``: stand, walk, turn or both
  (equally likely), ``v_x`` and ``yaw_rate`` uniform in their ranges.
- **Rewards** are :class:`RewardTerm` data (``PPOEnvConfig.rewards``; the config and the
  terms live in :mod:`hlc.locomotion.ppo_config`, re-exported here): per step
  ``control_dt * sum(weight * term)`` (legged_gym's convention: weights per second).
  ``clock_contact`` rewards feet whose MuJoCo contact (touch sensor above
  ``contact_threshold``) matches the clock's ``in_contact`` schedule the policy was
  shown, so the policy keeps walking to wbc_qp's gait clock (the ``qp+rl`` backend hands
  that clock between the QP and the policy).
- **Terminations**: fall (base origin < ``fall_height`` above the terrain under it,
  tilt > ``fall_tilt``, non-finite state or a MuJoCo error); time-outs, reported in
  ``extras["time_outs"]`` (bootstrapped by PPO): the episode length and leaving the
  terrain square.
- **Domain randomization** per episode through the SceneBatch setters: friction scale,
  trunk mass scale plus payload, CoM offset; pushes are horizontal forces on the trunk
  (``xfrc_applied``) of random direction and size for 0.1-0.2 s at random times.

**Terrain curriculum.** SceneBatch compiles one model per structural key, so a
simulation's terrain and relief never change. The env therefore keeps a *pool*: for
every terrain type and relief level (:attr:`PPOEnvConfig.relief_levels` for
heightfield and trimesh, one level for the plane) as many simulations as there are rows
of that terrain type, stepped only while a row uses them (``Batch.step(ids)``: an idle
simulation costs memory only). A row keeps its terrain type; its level moves up after
an episode that lasted at least half ``episode_s`` without a fall and tracked the
forward command well (mean ``track_lin_vel`` term >= ``promote_tracking``), down after a
fall, and at its next
reset the row takes a free simulation of its new level. Every row's experience counts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
from mujoco.batch import SimulationError
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hlc.locomotion.base_tracker import BASE_REF_DIM, BaseTracker
from hlc.locomotion.gait_clock import CLOCK_DIM, GaitClock
from hlc.locomotion.observations import (
    ACTION_CLIP,
    ACTION_SCALE,
    JOINT_VEL_SCALE,
    action_dim,
    observation_terms,
)
from hlc.locomotion.policy import LocomotionPolicy
from hlc.locomotion.ppo_config import (  # noqa: F401 (re-exported: the env's public names)
    QP_BASE_HEIGHT,
    PPOEnvConfig,
    RewardState,
    RewardTerm,
    action_rate,
    ang_vel_xy,
    base_height,
    clock_contact,
    default_rewards,
    joint_limits,
    lin_vel_z,
    termination,
    torques,
    track_lin_vel,
    track_yaw_rate,
)
from hlc.lowlevel.rl import RLLowLevel, default_pose
from robots.b1z1 import constants as c
from robots.b1z1.model import Scene, foot_geom_ids
from robots.batch import SceneBatch, SimConfig

VARIANT = "legs"
#: Privileged critic terms after the policy observation: (name, dim).
PRIVILEGED_TERMS: tuple[tuple[str, int], ...] = (
    ("friction_scale", 1),
    ("mass_scale", 1),
    ("com_offset", 3),
    ("base_height", 1),
    ("foot_contact", 4),
    ("push_force", 2),
)
#: Column of each leg's ``in_contact`` flag in the clock features (per leg: in_contact,
#: swing phase, stance phase, force ramp; see ``gait_clock.clock_features``).
CLOCK_CONTACT = np.arange(4) * 4
_STAGE_NONE = int(mujoco.mjtStage.mjSTAGE_NONE)
#: Derived MjData fields read each step (touch sensors, arm feed-forward, torques, feet).
OUTPUTS = ("sensordata", "qfrc_bias", "actuator_force", "site_xpos")


@dataclass(frozen=True)
class ReliefConfig(SimConfig):
    """A :class:`SimConfig` whose terrain relief is part of its structural key."""

    amplitude: float = 0.03
    """Peak-to-peak relief of heightfield/trimesh terrain in [m]."""

    @property
    def key(self) -> tuple:
        """The SimConfig key plus the relief amplitude."""
        return (*super().key, self.amplitude)


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) of quaternions (N, 4) ``wxyz`` (normalized here)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), -1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), -1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), -1),
        ),
        1,
    )


def ee_target_in_base(
    rot: np.ndarray,
    pos: np.ndarray,
    ground: np.ndarray,
    rel_pos: np.ndarray,
    rel_rot: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Return the heading-frame target ``(rel_pos, rel_rot)`` in each base frame.

    Args:
        rot: base rotations (N, 3, 3) in the world.
        pos: base positions (N, 3) in the world [m].
        ground: terrain height (N,) under each base [m] (the heading frame's origin).
        rel_pos: the target's position (3,) in the heading frame [m].
        rel_rot: the target's rotation (3, 3) in the heading frame.
    """
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    cy, sy, zero, one = np.cos(yaw), np.sin(yaw), np.zeros_like(yaw), np.ones_like(yaw)
    rz = np.stack((np.stack((cy, -sy, zero), -1), np.stack((sy, cy, zero), -1)), 1)
    rz = np.concatenate((rz, np.stack((zero, zero, one), -1)[:, None]), 1)
    origin = np.column_stack((pos[:, :2], ground))
    p_world = origin + rz @ rel_pos
    rt = rot.transpose(0, 2, 1)
    return np.einsum("nij,nj->ni", rt, p_world - pos), rt @ rz @ rel_rot


def policy_observations(
    rot: np.ndarray,
    lin_vel: np.ndarray,
    ang_vel: np.ndarray,
    joint_pos: np.ndarray,
    joint_vel: np.ndarray,
    last_action: np.ndarray,
    command: np.ndarray,
    base_ref_error: np.ndarray,
    ee_target_base: tuple[np.ndarray, np.ndarray],
    clock: np.ndarray,
) -> np.ndarray:
    """Row-wise :func:`~hlc.locomotion.observations.build_observation` (``legs``).

    Same arguments with a leading env axis; ``joint_pos`` is relative to the default.
    """
    ee_pos, ee_rot = ee_target_base
    parts = {
        "base_lin_vel": lin_vel,
        "base_ang_vel": ang_vel,
        "gravity": -rot[:, 2, :],
        "joint_pos": joint_pos,
        "joint_vel": joint_vel * JOINT_VEL_SCALE,
        "last_action": last_action,
        "command": command,
        "base_ref_error": base_ref_error,
        "ee_target": np.concatenate((ee_pos, ee_rot[:, :, 0], ee_rot[:, :, 1]), 1),
        "clock": clock,
    }
    cols = []
    for name, dim in observation_terms(VARIANT):
        if name not in parts:
            raise ValueError(
                f"observation term {name!r} of the {VARIANT!r} layout has no batched source "
                f"here (this env computes {sorted(parts)})"
            )
        part = np.asarray(parts[name], dtype=float)
        if part.shape[1:] != (dim,):
            raise ValueError(f"term {name!r} has shape {part.shape[1:]}; the layout says ({dim},)")
        cols.append(part)
    return np.concatenate(cols, 1)


class _Group:
    """One compiled scene's batch: live state views and the rows now on it."""

    def __init__(self, sb_group, scene: Scene) -> None:
        b = sb_group.batch
        self.batch = b
        self.ids = sb_group.ids
        self.height_at = scene.info.terrain.height_at
        self.half_size = 0.5 * scene.info.terrain.size
        self.key_id = scene.model.key(c.STAND_KEY).id
        self.key_qpos = scene.model.key_qpos[self.key_id].copy()
        fields = ("qpos", "qvel", "ctrl", "xfrc_applied", *OUTPUTS)
        self.views = {name: b.bind(name) for name in fields}
        self.rows = np.zeros(0, int)  # rows on this group
        self.local = np.zeros(0, int)  # their sims' local indices


class PPOLocomotionEnv(VecEnv):
    """The learned low level's PPO environment (see the module doc).

    Args:
        cfg: the environment's configuration.
        policy: the policy whose PD gains and periods the scene uses (default: a
            ``LocomotionPolicy("legs")``, i.e. the default gains); must be ``legs``.
        device: torch device of the returned tensors.
    """

    def __init__(
        self,
        cfg: PPOEnvConfig,
        policy: LocomotionPolicy | None = None,
        device: str = "cpu",
    ) -> None:
        if not isinstance(cfg, PPOEnvConfig):
            raise ValueError(f"cfg must be a PPOEnvConfig; got {cfg!r}")
        policy = LocomotionPolicy(VARIANT) if policy is None else policy
        if policy.variant != VARIANT:
            raise ValueError(f"policy must be the {VARIANT!r} variant; got {policy.variant!r}")
        self.cfg = cfg
        self.device = torch.device(device)
        self.num_envs = n = cfg.num_envs
        self.num_actions = action_dim(VARIANT)
        self.control_dt = policy.control_dt
        self.decimation = round(policy.control_dt / policy.physics_dt)
        self.max_episode_length = round(cfg.episode_s / self.control_dt)
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.policy_terms = observation_terms(VARIANT)
        self.critic_terms = self.policy_terms + PRIVILEGED_TERMS
        self._rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7]))
        self._build(policy)
        self.default = default_pose()
        self._kp_arm = policy.gains["kp_arm"]
        # rows: terrain type fixed, level moves (curriculum), one simulation each
        self.row_terrain = np.arange(n) % len(cfg.terrains)
        self.row_level = np.array(
            [min(cfg.init_level, len(cfg.levels(cfg.terrains[t])) - 1) for t in self.row_terrain]
        )
        self.row_sim = np.full(n, -1)
        self.command = np.zeros((n, 2))
        self.next_command = np.zeros(n)
        self.push = np.zeros((n, 2))
        self.push_end = np.zeros(n)
        self.next_push = np.zeros(n)
        self.action = np.zeros((n, self.num_actions))
        self.last_action = np.zeros((n, self.num_actions))
        self.clocks = [GaitClock() for _ in range(n)]
        self.clock = np.zeros((n, CLOCK_DIM))
        self.trackers = [BaseTracker() for _ in range(n)]
        self.ref_error = np.zeros((n, BASE_REF_DIM))
        self._ep_sums = {t.name: np.zeros(n) for t in cfg.rewards}
        self._ep_track = np.zeros(n)
        self._ep_steps = np.zeros(n, int)
        self.last_episodes: list[dict] = []
        """Records of the episodes that ended in the last :meth:`step`."""
        self._reset_rows(np.arange(n))
        self._read_state()
        self._reset_trackers(np.arange(n))
        self._draw_commands(np.zeros(n), np.arange(n))
        self._advance_clocks()
        self._compute_observations()

    # ----------------------------------------------------------------- set-up
    def _build(self, policy: LocomotionPolicy) -> None:
        cfg, n = self.cfg, self.cfg.num_envs
        ll = RLLowLevel(policy=policy)

        def build(config: SimConfig) -> Scene:
            # the plane has no relief (its key says 0); keep build_scene's default amplitude
            ll.terrain_amplitude = config.amplitude if config.terrain != "plane" else 0.03
            return ll.build_scene(config.terrain, 0.0, None, config.seed)

        configs, self._slots = [], {}
        for t, terrain in enumerate(cfg.terrains):
            rows = int(np.sum(np.arange(n) % len(cfg.terrains) == t))
            for lvl, amp in enumerate(cfg.levels(terrain)):
                sim = ReliefConfig(terrain, 0.0, None, cfg.terrain_seed + lvl, amplitude=amp)
                self._slots[(t, lvl)] = list(range(len(configs), len(configs) + rows))
                configs += [sim] * rows
        self.sb = SceneBatch(
            configs,
            nthread=cfg.nthread,
            build=build,
            outputs=OUTPUTS,
        )
        self._free = {k: list(reversed(v)) for k, v in self._slots.items()}
        self.groups = [_Group(g, g.scene) for g in self.sb.groups]
        self._half = np.array([g.half_size for g in self.groups])
        self._group_of = np.empty(len(configs), int)
        self._local_of = np.empty(len(configs), int)
        for gi, g in enumerate(self.groups):
            self._group_of[g.ids] = gi
            self._local_of[g.ids] = np.arange(len(g.ids))
        m = self.sb.groups[0].scene.model
        for g in self.sb.groups[1:]:
            if (g.scene.model.nq, g.scene.model.nv) != (m.nq, m.nv):
                raise ValueError("every scene group must have the plane's nq and nv")
        joints = [m.joint(j) for j in c.ACTUATED_JOINTS]
        self._qadr = np.array([int(j.qposadr[0]) for j in joints])
        self._vadr = np.array([int(j.dofadr[0]) for j in joints])
        self._free_q = int(m.joint(m.body(c.BASE_BODY).jntadr[0]).qposadr[0])
        self._free_v = int(m.joint(m.body(c.BASE_BODY).jntadr[0]).dofadr[0])
        self._act = np.array([m.actuator(j).id for j in c.ACTUATED_JOINTS])
        self._base = m.body(c.BASE_BODY).id
        self._touch = np.array([m.sensor_adr[m.sensor(f"{leg}_touch").id] for leg in c.LEGS])
        self._foot_sites = np.array([m.site(f).id for f in c.FOOT_FRAMES])
        self._mass0 = float(m.body_mass[self._base])
        # the rl backend's EE target after a reset, in the heading frame, and the feet
        scene = self.sb.groups[0].scene
        ll.bind(scene)
        data = mujoco.MjData(scene.model)
        ll.reset(data, (0.0, 0.0, 0.0))
        self.ee_rel = (ll.ee_rel.translation.copy(), ll.ee_rel.rotation.copy())
        feet = foot_geom_ids(m, required=True)
        self._feet_xy = (data.geom_xpos[feet] - data.xpos[self._base])[:, :2]
        self.nq, self.nv = m.nq, m.nv

    # ----------------------------------------------------------------- VecEnv
    def get_observations(self) -> TensorDict:
        """Return the observation groups ``policy`` and ``critic``."""
        return TensorDict(
            {k: torch.from_numpy(v.copy()).to(self.device) for k, v in self._obs.items()},
            batch_size=[self.num_envs],
            device=self.device,
        )

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply normalized leg actions (N, 12) for one policy tick."""
        a = np.asarray(actions.detach().cpu().numpy(), dtype=float)
        rewards, dones, time_outs = self.step_arrays(a)
        extras = {"time_outs": torch.as_tensor(time_outs, device=self.device)}
        if self.last_episodes:
            extras["log"] = self._episode_log()
        return (
            self.get_observations(),
            torch.as_tensor(rewards, dtype=torch.float32, device=self.device),
            torch.as_tensor(dones, device=self.device),
            extras,
        )

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step with numpy actions (N, 12); return rewards, dones and time-outs (N,)."""
        cfg, n = self.cfg, self.num_envs
        if actions.shape != (n, self.num_actions):
            raise ValueError(
                f"actions must have shape {(n, self.num_actions)}; got {actions.shape}"
            )
        a = np.clip(np.nan_to_num(actions, nan=0.0), -ACTION_CLIP, ACTION_CLIP)
        self.action = a
        ctrl = np.zeros((n, len(self._act)))
        ctrl[:, :12] = self.default[:12] + ACTION_SCALE * a
        ctrl[:, 12:18] = self.default[12:] + self._bias[:, 12:18] / self._kp_arm
        ctrl[:, 18] = c.GRIPPER_OPEN
        self.episode_length_buf += 1
        steps = self.episode_length_buf.numpy()
        t = steps * self.control_dt
        self._update_pushes(t)
        failed = self._physics(ctrl)
        self._read_state()
        s = self._reward_state(failed)
        rewards = np.zeros(n)
        for term in cfg.rewards:
            r = term.weight * self.control_dt * term.func(s, cfg)
            r = np.where(np.isfinite(r), r, 0.0)  # a diverged simulation: only its fall counts
            self._ep_sums[term.name] += r
            rewards += r
        self._ep_track += track_lin_vel(s, cfg)
        self._ep_steps += 1
        xy = self.qpos[:, self._free_q : self._free_q + 2]
        out = np.abs(xy).max(1) > self._half[self._row_groups()] - cfg.edge_margin
        time_outs = ~s.fallen & ((steps >= self.max_episode_length) | out)
        dones = s.fallen | time_outs
        self.last_action = a.copy()
        self.last_episodes = []
        done = np.flatnonzero(dones)
        if done.size:
            self._end_episodes(done, s.fallen[done])
            self._reset_rows(done)
            self._read_state()
            self._reset_trackers(done)
        self._draw_commands(t, done)
        self._advance_clocks()
        self._compute_observations()
        return rewards, dones, time_outs

    # ----------------------------------------------------------------- physics
    def _row_groups(self) -> np.ndarray:
        return self._group_of[self.row_sim]

    def _regroup(self) -> None:
        """Refresh each group's rows and local indices after rows changed simulations."""
        groups = self._row_groups()
        for gi, g in enumerate(self.groups):
            rows = np.flatnonzero(groups == gi)
            local = self._local_of[self.row_sim[rows]]
            order = np.argsort(local)  # Batch calls take sorted ids
            g.rows, g.local = rows[order], local[order]

    def _physics(self, ctrl: np.ndarray) -> np.ndarray:
        """Step the rows' simulations ``decimation`` times; return the rows that failed."""
        failed = np.zeros(self.num_envs, bool)
        for g in self.groups:
            if not g.rows.size:
                continue
            g.views["ctrl"][g.local] = ctrl[g.rows]
            xfrc = np.zeros((g.rows.size, 6))
            xfrc[:, :2] = self.push[g.rows]
            g.views["xfrc_applied"][g.local, self._base] = xfrc
            try:
                g.batch.step(ids=g.local, nstep=self.decimation)
            except SimulationError as err:  # those simulations kept their state
                failed[g.rows[np.isin(g.local, err.ids)]] = True
        return failed

    def _read_state(self) -> None:
        """Copy the rows' state and derived fields out of the groups."""
        n = self.num_envs
        self.qpos = np.zeros((n, self.nq))
        self.qvel = np.zeros((n, self.nv))
        self._bias = np.zeros((n, 19))
        self._torque = np.zeros((n, 19))
        self._touch_f = np.zeros((n, 4))
        self.feet = np.zeros((n, 4, 3))
        self.ground = np.zeros(n)
        for g in self.groups:
            if not g.rows.size:
                continue
            v, r, loc = g.views, g.rows, g.local
            self.qpos[r] = v["qpos"][loc]
            self.qvel[r] = v["qvel"][loc]
            self._bias[r] = v["qfrc_bias"][loc][:, self._vadr]
            self._torque[r] = v["actuator_force"][loc][:, self._act]
            self._touch_f[r] = v["sensordata"][loc][:, self._touch]
            self.feet[r] = v["site_xpos"][loc][:, self._foot_sites]
            p = np.nan_to_num(self.qpos[r, self._free_q : self._free_q + 2])
            self.ground[r] = g.height_at(p[:, 0], p[:, 1])
        q = self._free_q
        self.rot = quat_to_mat(self.qpos[:, q + 3 : q + 7])
        rt = self.rot.transpose(0, 2, 1)
        self.lin_vel = np.einsum("nij,nj->ni", rt, self.qvel[:, self._free_v : self._free_v + 3])
        self.ang_vel = self.qvel[:, self._free_v + 3 : self._free_v + 6].copy()
        self.base_height = self.qpos[:, q + 2] - self.ground
        self.contact = self._touch_f > self.cfg.contact_threshold

    def _reward_state(self, failed: np.ndarray) -> RewardState:
        cfg = self.cfg
        finite = np.isfinite(self.qpos).all(1) & np.isfinite(self.qvel).all(1)
        tilt = self.rot[:, 2, 2] < math.cos(cfg.fall_tilt)
        fallen = failed | ~finite | tilt | (self.base_height < cfg.fall_height)
        return RewardState(
            lin_vel=self.lin_vel,
            ang_vel=self.ang_vel,
            command=self.command,
            leg_pos=self.qpos[:, self._qadr[:12]],
            leg_torque=self._torque[:, :12],
            action=self.action,
            last_action=self.last_action,
            base_height=self.base_height,
            contact=self.contact,
            clock_contact=self.clock[:, CLOCK_CONTACT] > 0.5,
            fallen=fallen,
        )

    # ----------------------------------------------------------------- episodes
    def _end_episodes(self, rows: np.ndarray, fell: np.ndarray) -> None:
        """Record the ended episodes and move their rows' curriculum levels."""
        cfg = self.cfg
        for i, r in enumerate(rows):
            steps = max(int(self._ep_steps[r]), 1)  # this env's steps (not episode_length_buf,
            seconds = steps * self.control_dt  # which rsl-rl may start at random values)
            track = self._ep_track[r] / steps
            terrain = cfg.terrains[self.row_terrain[r]]
            rec = {
                "terrain": terrain,
                "level": int(self.row_level[r]),
                "fallen": bool(fell[i]),
                "seconds": seconds,
                "track_lin_vel": float(track),
                "rewards": {k: float(v[r]) / seconds for k, v in self._ep_sums.items()},
            }
            self.last_episodes.append(rec)
            top = len(cfg.levels(terrain)) - 1
            if fell[i]:
                self.row_level[r] = max(self.row_level[r] - 1, 0)
            elif track >= cfg.promote_tracking and 2 * steps >= self.max_episode_length:
                self.row_level[r] = min(self.row_level[r] + 1, top)

    def _episode_log(self) -> dict:
        eps = self.last_episodes
        log = {
            f"Episode_Reward/{k}": torch.tensor([e["rewards"][k] for e in eps])
            for k in self._ep_sums
        }
        log["Episode/fall"] = torch.tensor([float(e["fallen"]) for e in eps])
        log["Episode/track_lin_vel"] = torch.tensor([e["track_lin_vel"] for e in eps])
        log["Episode/length_s"] = torch.tensor([e["seconds"] for e in eps])
        for t, terrain in enumerate(self.cfg.terrains):
            if terrain != "plane":
                lv = self.row_level[self.row_terrain == t]
                log[f"Curriculum/level_{terrain}"] = torch.tensor(float(lv.mean()))
        return log

    def _reset_rows(self, rows: np.ndarray) -> None:
        """Give ``rows`` a simulation of their level, randomize it and stand the robot."""
        cfg, rng, k = self.cfg, self._rng, rows.size
        for r in rows:
            if self.row_sim[r] >= 0:
                self._free[self._slot_of(self.row_sim[r])].append(int(self.row_sim[r]))
            self.row_sim[r] = self._free[(int(self.row_terrain[r]), int(self.row_level[r]))].pop()
        self._regroup()
        sims = self.row_sim[rows]
        self.sb.set_friction(rng.uniform(*cfg.friction_range, k), ids=sims)
        self.sb.set_base_mass(
            rng.uniform(*cfg.mass_scale_range, k),
            rng.uniform(*cfg.payload_range, k),
            rng.uniform(-cfg.com_offset, cfg.com_offset, (k, 3)),
            ids=sims,
        )
        radius = cfg.spawn_radius * np.sqrt(rng.uniform(0, 1, k))
        ang = rng.uniform(-np.pi, np.pi, k)
        yaw = rng.uniform(-np.pi, np.pi, k)
        xy = np.column_stack((radius * np.cos(ang), radius * np.sin(ang)))
        groups = self._group_of[sims]
        for gi in np.unique(groups):
            g, sel = self.groups[gi], np.flatnonzero(groups == gi)
            sel = sel[np.argsort(self._local_of[sims[sel]])]  # Batch calls take sorted ids
            loc = self._local_of[sims[sel]]
            cy, sy = np.cos(yaw[sel]), np.sin(yaw[sel])
            fx = (
                xy[sel, None, 0]
                + cy[:, None] * self._feet_xy[:, 0]
                - sy[:, None] * self._feet_xy[:, 1]
            )
            fy = (
                xy[sel, None, 1]
                + sy[:, None] * self._feet_xy[:, 0]
                + cy[:, None] * self._feet_xy[:, 1]
            )
            ground = np.max(
                np.column_stack([g.height_at(xy[sel, 0], xy[sel, 1]), g.height_at(fx, fy)]), 1
            )
            qpos = np.tile(g.key_qpos, (sel.size, 1))
            q = self._free_q
            qpos[:, q : q + 2] = xy[sel]
            qpos[:, q + 2] = ground + c.STAND_BASE_HEIGHT
            qpos[:, q + 3 : q + 7] = 0.0
            qpos[:, q + 3], qpos[:, q + 6] = np.cos(yaw[sel] / 2), np.sin(yaw[sel] / 2)
            qpos[:, self._qadr[:18]] = self.default
            qpos[:, self._qadr[18]] = c.GRIPPER_OPEN
            ctrl = np.zeros((sel.size, len(self._act)))
            ctrl[:, :18] = self.default
            ctrl[:, 18] = c.GRIPPER_OPEN
            g.batch.reset(ids=loc, keyframe=g.key_id, stage=_STAGE_NONE)
            g.views["qpos"][loc] = qpos
            g.views["qvel"][loc] = 0.0
            g.views["ctrl"][loc[:, None], self._act] = ctrl
            g.views["xfrc_applied"][loc] = 0.0
            g.batch.forward(ids=loc)
        self.episode_length_buf[torch.as_tensor(rows)] = 0
        self.last_action[rows] = 0.0
        self.push[rows] = 0.0
        self.push_end[rows] = 0.0
        self.next_push[rows] = rng.exponential(cfg.push_interval_s, k)
        self.next_command[rows] = 0.0
        for r in rows:
            self.clocks[r] = GaitClock()
            for v in self._ep_sums.values():
                v[r] = 0.0
        self._ep_track[rows] = 0.0
        self._ep_steps[rows] = 0

    def _slot_of(self, sim: int) -> tuple[int, int]:
        for key, sims in self._slots.items():
            if sims[0] <= sim <= sims[-1]:
                return key
        raise KeyError(sim)

    # ----------------------------------------------------------------- commands
    def _draw_commands(self, t: np.ndarray, reset: np.ndarray) -> None:
        """Draw new commands for the rows whose interval ran out (and the reset rows)."""
        cfg, rng = self.cfg, self._rng
        t = t.copy()
        t[reset] = 0.0
        due = np.flatnonzero(t >= self.next_command)
        if not due.size:
            return
        kind = rng.integers(4, size=due.size)  # stand, walk, turn, both
        v = rng.uniform(*cfg.v_x_range, due.size) * np.isin(kind, (1, 3))
        w = rng.uniform(*cfg.yaw_rate_range, due.size) * np.isin(kind, (2, 3))
        self.command[due] = np.column_stack((v, w))
        self.next_command[due] = t[due] + rng.uniform(*cfg.command_interval_s, due.size)

    def _update_pushes(self, t: np.ndarray) -> None:
        cfg, rng = self.cfg, self._rng
        self.push[t >= self.push_end] = 0.0
        start = np.flatnonzero((t >= self.next_push) & (cfg.push_force_range[1] > 0))
        if start.size:
            f = rng.uniform(*cfg.push_force_range, start.size)
            ang = rng.uniform(-np.pi, np.pi, start.size)
            self.push[start] = np.column_stack((f * np.cos(ang), f * np.sin(ang)))
            self.push_end[start] = t[start] + rng.uniform(*cfg.push_duration_s, start.size)
            self.next_push[start] = self.push_end[start] + rng.exponential(
                cfg.push_interval_s, start.size
            )

    def _advance_clocks(self) -> None:
        """Advance every row's clock, then its base reference, one tick (the rl backend's)."""
        dt, pos = self.control_dt, self.qpos[:, self._free_q : self._free_q + 3]
        yaw = np.arctan2(self.rot[:, 1, 0], self.rot[:, 0, 0])
        for r, (clock, tracker) in enumerate(zip(self.clocks, self.trackers, strict=True)):
            v, w = float(self.command[r, 0]), float(self.command[r, 1])
            self.clock[r] = clock.update(v, w, dt)
            standing = clock.switch.standing
            self.ref_error[r] = tracker.update(dt, v, w, pos[r], yaw[r], self.feet[r], standing)

    def _reset_trackers(self, rows: np.ndarray) -> None:
        """Start the rows' base references at the measured base (after a reset)."""
        pos = self.qpos[:, self._free_q : self._free_q + 3]
        yaw = np.arctan2(self.rot[:, 1, 0], self.rot[:, 0, 0])
        for r in rows:
            self.trackers[r] = BaseTracker()
            self.trackers[r].reset(pos[r], float(yaw[r]), self.feet[r])

    # ----------------------------------------------------------------- observations
    def _compute_observations(self) -> None:
        ee = ee_target_in_base(
            self.rot, self.qpos[:, self._free_q : self._free_q + 3], self.ground, *self.ee_rel
        )
        pol = policy_observations(
            self.rot,
            self.lin_vel,
            self.ang_vel,
            self.qpos[:, self._qadr[:18]] - self.default,
            self.qvel[:, self._vadr[:18]],
            self.last_action,
            self.command,
            self.ref_error,
            ee,
            self.clock,
        )
        p = self.sb.params
        sims = self.row_sim
        priv = {
            "friction_scale": p.friction_scale[sims, None],
            "mass_scale": ((p.base_mass_scale * self._mass0 + p.payload) / self._mass0)[sims, None],
            "com_offset": p.com_offset[sims],
            "base_height": self.base_height[:, None],
            "foot_contact": self.contact.astype(float),
            "push_force": self.push / 100.0,
        }
        cols = [pol] + [priv[name] for name, _ in PRIVILEGED_TERMS]
        self._obs = {
            "policy": pol.astype(np.float32),
            "critic": np.concatenate(cols, 1).astype(np.float32),
        }

    @property
    def observation_arrays(self) -> dict[str, np.ndarray]:
        """The current observation groups as numpy arrays (the env's buffers)."""
        return self._obs
