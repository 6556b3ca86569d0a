"""LocoManipEnv: walk the B1 + Z1 to an object on a table and move it (an rsl-rl ``VecEnv``).

N independent MuJoCo simulations, each driven by its own low-level backend instance
(``hlc.lowlevel``); the high level acts every ``control_dt`` (10 Hz by default, i.e. a
decimation of ``control_dt / physics_dt`` physics steps). Actions are normalized: each
component is clipped to [-1, 1] and the backend scales it to its command
(:meth:`hlc.lowlevel.LowLevel.command_from_action`; for the phased backends
:attr:`~hlc.lowlevel.LowLevel.ACTION_SCALE`: end-effector deltas +-2 cm and +-0.06 rad per
step, v_x +-0.6 m/s, yaw rate +-1 rad/s, gripper closed when the last component is > 0).

Episode outcome (``extras["log"]`` when episodes end, and :attr:`last_episodes`):
- success ("moved"): the object's displacement from its settled start exceeds
  ``success_displacement`` while it is still on its support, and ``success_hold``
  (1 s) later it is still on its support or held (the completion reward comes at the
  first crossing; the episode ends, as a success, once the hold is confirmed). Records
  also carry ``success_first_crossing``, the score without the hold;
- lifted and held (stricter): its lowest point ``lift_height`` above the start for
  ``lift_hold_steps`` consecutive steps;
- failures: ``dropped`` (fell ``drop_depth`` below the table top), ``fallen`` (the
  backend's rule), ``unsettled`` (moved, but off its support and not held when the
  hold was up), ``invalid_spawn`` (the object did not settle on its support),
  ``timeout`` (step budget exhausted; a terminal failure with reward ``failure``, not a
  bootstrap time-out).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np
import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from hlc.env.config import EnvConfig
from hlc.env.episode import EpisodeSampler, EpisodeSpec, default_sampler
from hlc.env.observations import (
    PRIVILEGED_TERMS,
    ObsTerm,
    RobotSnapshot,
    fill,
    group_dim,
    proprio_terms,
)
from hlc.env.randomization import randomized_model
from hlc.env.scene_pool import ScenePool, set_table_height
from hlc.lowlevel import LowLevel, LowLevelCommand, make_lowlevel
from hlc.lowlevel.base import V_X_RANGE, YAW_RATE_RANGE
from robots.b1z1 import constants as c
from robots.b1z1.model import foot_geom_ids

#: Size of the phased backends' action: the 9-D command (EE pose delta 6, v_x and yaw
#: rate 2, gripper 1).
NUM_ACTIONS = LowLevel.action_dim
#: The object's settle time in [s] after reset, before its start pose is recorded.
SETTLE_TIME = 0.04
#: Ended episodes' models and data kept per pool entry for reuse by later resets.
MAX_SPARES = 2
#: Horizontal clearance in [m] kept between the robot's start and the table's front edge.
TABLE_CLEARANCE = 0.6
OUTCOMES = ("success", "lifted", "dropped", "fallen", "unsettled", "invalid_spawn", "timeout")


def observation_dict(obs: dict[str, np.ndarray], num_envs: int, device) -> TensorDict:
    """Copy numpy observation groups into a TensorDict on ``device``."""
    return TensorDict(
        {k: torch.from_numpy(v.copy()).to(device) for k, v in obs.items()},
        batch_size=[num_envs],
        device=device,
    )


def check_actions(actions: np.ndarray, num_envs: int, num_actions: int) -> np.ndarray:
    """Return ``actions`` as a float array, raising ``ValueError`` unless (N, A)."""
    a = np.asarray(actions, dtype=float)
    if a.shape != (num_envs, num_actions):
        raise ValueError(f"actions must have shape {(num_envs, num_actions)}; got {a.shape}")
    return a


def episode_extras(episodes: list[dict], num_envs: int, device) -> dict:
    """rsl-rl's ``extras``: no bootstrap time-outs, and the ended episodes' outcomes."""
    extras: dict = {"time_outs": torch.zeros(num_envs, dtype=torch.bool, device=device)}
    if episodes:
        log = {
            f"Episode/{k}": torch.tensor([float(e[k]) for e in episodes])
            for k in ("success", "lifted")
        }
        for k in OUTCOMES[2:]:
            log[f"Episode/fail_{k}"] = torch.tensor([float(e["outcome"] == k) for e in episodes])
        for role in ("teacher", "student"):
            mine = [float(e["success"]) for e in episodes if e["role"] == role]
            if mine:
                log[f"Episode/success_{role}"] = torch.tensor(mine)
        extras["log"] = log
    return extras


def diagnostics(g: _Diagnostics) -> dict:
    """Return an episode's failure-mode figures (the fields the eval report summarizes).

    - ``max_displacement_m``: the object's largest displacement from its start;
    - ``base_command_saturated``: share of steps with v_x or the yaw rate at its limit;
    - ``yaw_flips_per_step``: sign changes of the yaw-rate command (above 0.05 rad/s) per
      step, a bang-bang pattern the physical low levels cannot follow;
    - ``forward_tracking`` / ``yaw_tracking``: achieved over commanded base velocity
      (least-squares slope over the episode's steps; None without commands);
    - ``ee_target_error_m``: median distance of the EE from the low level's EE target;
    - ``lowlevel_failures``: QP (or IK) failure ticks; ``fallback_switches``: ``qp+rl``
      hand-overs between the QP and the learned fallback.
    """
    n = max(g.steps, 1)
    return {
        "max_displacement_m": float(g.displacement),
        "base_command_saturated": g.saturated / n,
        "yaw_flips_per_step": g.yaw_flips / n,
        "forward_tracking": g.forward[0] / g.forward[1] if g.forward[1] > 1e-9 else None,
        "yaw_tracking": g.yaw[0] / g.yaw[1] if g.yaw[1] > 1e-9 else None,
        "ee_target_error_m": float(np.median(g.ee_errors)) if g.ee_errors else None,
        "lowlevel_failures": g.failures,
        "fallback_switches": g.switches,
    }


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def _quat_mat(q: np.ndarray) -> np.ndarray:
    m = np.zeros(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, dtype=float))
    return m.reshape(3, 3)


@dataclasses.dataclass
class _Diagnostics:
    """Per-episode sums behind the failure-mode breakdown (see :func:`diagnostics`)."""

    steps: int = 0
    saturated: int = 0  # steps with the forward or yaw command at its limit
    yaw_flips: int = 0  # sign changes of the yaw command between steps
    last_yaw: float = 0.0
    forward: list = dataclasses.field(default_factory=lambda: [0.0, 0.0])  # sum c a, sum c^2
    yaw: list = dataclasses.field(default_factory=lambda: [0.0, 0.0])
    ee_errors: list = dataclasses.field(default_factory=list)  # |EE - its target| per step
    failures: int = 0  # low-level QP / IK failure ticks
    switches: int = 0  # qp+rl hand-overs
    displacement: float = 0.0  # the object's largest displacement from its start


@dataclasses.dataclass
class _EnvSlot:
    """One simulation and its episode's bookkeeping."""

    backend: LowLevel
    spec: EpisodeSpec | None = None
    model: mujoco.MjModel | None = None
    data: mujoco.MjData | None = None
    sensor: object | None = None
    object_body: int = -1
    object_geoms: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, int))
    support_z: float = 0.0
    start_obj_pos: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    prev_obj_pos: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    start_lowest: float = 0.0
    start_base_xy: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(2))
    d_min: float = np.inf
    disp_max: float = 0.0
    executing: bool = False
    lift_count: int = 0
    moved: bool = False
    moved_at: int = -1
    confirmed: bool = False
    lifted: bool = False
    invalid: bool = False
    prev_arm_vel: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(6))
    diag: _Diagnostics = dataclasses.field(default_factory=lambda: _Diagnostics())
    body_geoms: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1, bool))
    world_geoms: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(1, bool))


#: Robot bodies whose contacts with the table or the ground the ``body_contact`` penalty
#: allows (the gripper; the feet are geoms of the calves, told apart by name).
CONTACT_OK_BODIES = ("link06", c.EE_FRAME)


def body_contact_masks(
    model: mujoco.MjModel, robot_body: int, object_geoms: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Return the ``body_contact`` penalty's two masks over ``model``'s geoms.

    The first marks the robot's colliding geoms other than the feet and the gripper
    (:data:`CONTACT_OK_BODIES`); the second the geoms they may not touch (everything but
    the robot and the object: the table, the terrain). Both have a padded last row, False,
    for the ``-1`` of flex contacts.
    """
    n = model.ngeom
    root = model.body_rootid[model.geom_bodyid]
    robot = root == model.body_rootid[robot_body]
    colliding = (model.geom_contype | model.geom_conaffinity) != 0
    ok_bodies = [model.body(b).id for b in CONTACT_OK_BODIES]
    feet = foot_geom_ids(model, required=True)
    allowed = np.isin(model.geom_bodyid, ok_bodies) | np.isin(np.arange(n), feet)
    body = np.zeros(n + 1, bool)
    body[:n] = robot & colliding & ~allowed
    world = np.zeros(n + 1, bool)
    world[:n] = ~robot & colliding
    world[np.asarray(object_geoms, int)] = False
    return body, world


def body_touching(data: mujoco.MjData, body: np.ndarray, world: np.ndarray) -> bool:
    """Whether ``data``'s contacts pair a geom of ``body`` with one of ``world``."""
    if data.ncon == 0:
        return False
    g = data.contact.geom
    return bool(np.any((body[g[:, 0]] & world[g[:, 1]]) | (body[g[:, 1]] & world[g[:, 0]])))


class LocoManipEnv(VecEnv):
    """The high-level loco-manipulation task over N MuJoCo simulations.

    Args:
        cfg: the environment's configuration.
        device: torch device of the returned tensors.
        sampler: a factory ``sampler(cfg, pool)`` returning the ``(env_id, rng) ->
            EpisodeSpec`` function called at every reset (default
            :func:`~hlc.env.episode.default_sampler`: draw from ``cfg``); evaluation passes
            one that fixes categories, heights and start distances.
        terminate_on_success: end an episode as soon as it succeeds (training); with
            False it runs to its budget or a failure, so "lifted and held" can be seen.
        perception: build the student's depth-camera cloud sensors (False skips them:
            the "points" group is then all zeros with mask 0). Only student-group envs
            render: teacher rows never read "points" (and L_rec averages over student rows).
    """

    def __init__(
        self,
        cfg: EnvConfig,
        device: str = "cpu",
        sampler: Callable[[EnvConfig, ScenePool], EpisodeSampler] | None = None,
        terminate_on_success: bool = True,
        perception: bool = True,
    ) -> None:
        if not isinstance(cfg, EnvConfig):
            raise ValueError(f"cfg must be an EnvConfig; got {cfg!r}")
        self.cfg = cfg
        self.device = torch.device(device)
        self.num_envs = cfg.num_envs
        self.max_episode_length = cfg.episode_steps
        self.teacher_fraction = cfg.teacher_fraction
        self.num_teacher_envs = cfg.num_teacher_envs
        self.terminate_on_success = bool(terminate_on_success)
        self.perception = bool(perception)
        self._hold_steps = cfg.success_hold_steps
        self._rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 1]))

        ll_cfg: dict = {"checkpoint": cfg.lowlevel_checkpoint} if cfg.lowlevel_checkpoint else {}
        if cfg.backend == "qp":
            ll_cfg["decimation"] = cfg.qp_decimation
            ll_cfg["physics_dt"] = cfg.qp_physics_dt
        self.slots = [_EnvSlot(make_lowlevel(cfg.backend, **ll_cfg)) for _ in range(self.num_envs)]
        self.physics_dt = self.slots[0].backend.physics_dt
        self.num_actions = int(self.slots[0].backend.action_dim)
        # The action that holds still: zero, with the gripper open (its last component).
        self._zero_action = np.zeros(self.num_actions)
        self._zero_action[-1] = -1.0
        self.decimation = int(round(cfg.control_dt / self.physics_dt))
        self.pool = ScenePool(
            self.slots[0].backend,
            cfg.terrains,
            cfg.categories,
            cfg.pool_size,
            cfg.seed,
            held_out=cfg.objects == "held_out",
        )
        if sampler is not None and not callable(sampler):
            raise ValueError(f"sampler must be callable (cfg, pool) -> sampler; got {sampler!r}")
        self.sampler: EpisodeSampler = (sampler or default_sampler)(cfg, self.pool)
        gripper = c.ACTUATED_JOINTS.index(c.GRIPPER_JOINT)
        arm = [c.ACTUATED_JOINTS.index(j) for j in c.ARM_JOINTS]
        self._arm_idx = np.array(arm)
        self.proprio_terms: tuple[ObsTerm, ...] = proprio_terms(
            len(c.ACTUATED_JOINTS), self.num_actions, gripper
        ) + (ObsTerm("time_left", 1, lambda s: s.time_left),)
        self.privileged_terms = PRIVILEGED_TERMS
        self._latents = self._shape_latents()
        n = self.num_envs
        self._obs = {
            "proprio": np.zeros((n, group_dim(self.proprio_terms)), np.float32),
            "privileged": np.zeros((n, group_dim(self.privileged_terms)), np.float32),
            "shape_latent": np.zeros((n, self._latent_dim), np.float32),
            "points": np.zeros((n, cfg.points, 3), np.float32),
            "points_mask": np.zeros((n, cfg.points), np.float32),
            "role": (np.arange(n) >= self.num_teacher_envs).astype(np.float32)[:, None],
        }
        self.prev_actions = np.zeros((n, self.num_actions))
        #: the command filter's state per env (``EnvConfig.command_time_constant``)
        self.filtered_actions = np.zeros((n, self.num_actions))
        self._command_keep = cfg.command_keep
        self.episode_length_buf = torch.zeros(n, dtype=torch.long, device=self.device)
        self.last_episodes: list[dict] = []
        """Records of the episodes that ended during the last :meth:`step`."""
        self.frame_hook: Callable[[int, _EnvSlot], None] | None = None
        """If set, each step runs the low level in ``frame_slices`` slices and calls
        ``frame_hook(env_id, slot)`` after each (``hlc play`` renders frames there)."""
        self.frame_slices = 1
        self._spares: dict[int, list[tuple[mujoco.MjModel, mujoco.MjData]]] = {}
        """Ended episodes' models and data per pool entry, reused by resets (copying a
        model and allocating its data cost ~1 ms, a quarter of a reset)."""
        self._contact_masks: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        """:func:`body_contact_masks` per pool entry (with ``rewards.body_contact`` > 0)."""
        for i in range(n):
            self._reset_env(i)
        self._compute_observations()

    # ----------------------------------------------------------------- set-up
    def _shape_latents(self) -> list[np.ndarray]:
        from hlc.perception import ShapeLatentCache, load_shape_encoder

        cache = ShapeLatentCache(load_shape_encoder())
        latents = [cache.get(e.key, e.scene.info.object) for e in self.pool.entries]
        self._latent_dim = int(latents[0].shape[-1])
        return latents

    # ----------------------------------------------------------------- VecEnv
    def get_observations(self) -> TensorDict:
        """Return the current observations as a TensorDict of named groups."""
        return observation_dict(self._obs, self.num_envs, self.device)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """Apply normalized actions (N, 9) for one high-level step."""
        rewards, dones = self.step_arrays(np.asarray(actions.detach().cpu().numpy(), dtype=float))
        return (
            self.get_observations(),
            torch.as_tensor(rewards, dtype=torch.float32, device=self.device),
            torch.as_tensor(dones, dtype=torch.bool, device=self.device),
            episode_extras(self.last_episodes, self.num_envs, self.device),
        )

    def step_arrays(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step with numpy actions (N, 9); return rewards (N,) and dones (N,) as numpy.

        Observations are then in :attr:`observation_arrays`, ended episodes in
        :attr:`last_episodes` (the envs that ended are already reset).
        """
        a = check_actions(actions, self.num_envs, self.num_actions)
        a = np.clip(np.nan_to_num(a, nan=0.0), -1.0, 1.0)
        rewards = np.zeros(self.num_envs)
        dones = np.zeros(self.num_envs, bool)
        self.last_episodes = []
        self.episode_length_buf += 1
        steps = self.episode_length_buf.cpu().numpy()
        keep = self._command_keep
        for i, slot in enumerate(self.slots):
            sent = a[i]
            if keep > 0.0:  # the command filter (the gripper component passes)
                f = self.filtered_actions[i]
                f[:-1] = keep * f[:-1] + (1.0 - keep) * a[i, :-1]
                f[-1] = a[i, -1]
                sent = f
            rewards[i], dones[i], outcome = self._step_env(i, slot, a[i], int(steps[i]), sent)
            self.prev_actions[i] = a[i]
            if dones[i]:
                self.last_episodes.append(self._record(i, slot, outcome, int(steps[i])))
                self._reset_env(i)
                self.episode_length_buf[i] = 0
        self._compute_observations()
        return rewards, dones

    @property
    def observation_arrays(self) -> dict[str, np.ndarray]:
        """The current observation groups as numpy arrays (the env's buffers: copy them)."""
        return self._obs

    # ----------------------------------------------------------------- one env
    def command(self, action: np.ndarray, i: int = 0):
        """Return env ``i``'s low-level command of a normalized action (clipped to [-1, 1])."""
        return self.slots[i].backend.command_from_action(action)

    def _step_env(
        self, i: int, slot: _EnvSlot, action: np.ndarray, t: int, sent: np.ndarray
    ) -> tuple[float, bool, str]:
        """Step env ``i``: ``sent`` (the filtered ``action``) goes to the low level."""
        cfg, w = self.cfg, self.cfg.rewards
        command = slot.backend.command_from_action(sent)
        status = self._run_lowlevel(i, slot, command)
        obj_pos, obj_rot = self._object_pose(slot)
        d = self._gripper_distance(slot, obj_pos, obj_rot)
        disp = float(np.linalg.norm(obj_pos - slot.start_obj_pos))
        self._diagnose(slot, command, status, disp)
        lowest = self._object_lowest(slot, obj_pos, obj_rot)
        slot.lift_count = slot.lift_count + 1 if lowest > slot.start_lowest + cfg.lift_height else 0
        slot.lifted = slot.lifted or slot.lift_count >= cfg.lift_hold_steps
        outcome = ""
        if slot.invalid:
            outcome = "invalid_spawn"
        elif obj_pos[2] < slot.support_z - cfg.drop_depth:
            outcome = "dropped"
        elif slot.backend.fallen(slot.data) or status.status == "fallen":
            outcome = "fallen"
        if outcome:
            return w.failure, True, outcome
        # Displacement counts up to the success threshold (no reward for flinging it).
        disp_c = min(disp, cfg.success_displacement)
        d_prev, disp_prev = slot.d_min, slot.disp_max
        slot.d_min = min(slot.d_min, d)
        slot.disp_max = max(slot.disp_max, disp_c)
        slot.executing = slot.executing or slot.d_min < cfg.grasp_distance
        if slot.executing:
            r = w.execution * min(disp_c - slot.disp_max, 0.0)
        else:
            r = w.approach * min(slot.d_min - d, 0.0)
        gain = (d_prev - slot.d_min if np.isfinite(d_prev) else 0.0) + slot.disp_max - disp_prev
        r += w.progress * gain
        _, v = slot.backend.joint_state(slot.data)
        dv = float(np.mean(np.abs(v[self._arm_idx] - slot.prev_arm_vel)))
        slot.prev_arm_vel = v[self._arm_idx].copy()
        da = float(np.mean(np.abs(action - self.prev_actions[i])))
        r += w.arm_velocity_change * (1.0 - np.exp(min(dv, w.exp_clip)))
        r += w.action_change * (1.0 - np.exp(min(da, w.exp_clip)))
        r += w.facing * self._facing(slot, obj_pos)
        if w.body_contact > 0 and body_touching(slot.data, slot.body_geoms, slot.world_geoms):
            r -= w.body_contact
        if w.settle > 0 and slot.moved and not slot.confirmed:
            speed = float(np.linalg.norm(obj_pos - slot.prev_obj_pos)) / cfg.control_dt
            r -= w.settle * min(speed, w.exp_clip)
        slot.prev_obj_pos = obj_pos.copy()
        # on its support, or held above it (a lifted object counts)
        on_support = obj_pos[2] > slot.start_obj_pos[2] - 0.5 * cfg.drop_depth
        if disp > cfg.success_displacement and on_support and not slot.moved:
            slot.moved, slot.moved_at = True, t
            r += w.completion
        if slot.moved and not slot.confirmed and t == slot.moved_at + self._hold_steps:
            # the hold is up: still on its support (or held), or it was knocked off
            if not on_support:
                return r + w.failure, True, "unsettled"
            slot.confirmed = True
            if self.terminate_on_success:
                return r, True, "success"
        if t >= cfg.episode_steps:
            if slot.confirmed:
                return r, True, "success"
            if slot.moved:  # its hold is still running: decided within success_hold
                return r, False, ""
            return r + w.failure, True, "timeout"
        return r, False, ""

    def _diagnose(self, slot: _EnvSlot, command, status, disp: float) -> None:
        """Add this step to the episode's diagnostics (commands against what the robot did)."""
        g = slot.diag
        g.steps += 1
        g.displacement = max(g.displacement, disp)
        info = status.info
        g.failures += int(info.get("qp_failures", 0)) + int(info.get("ik_failures", 0))
        g.switches += int(info.get("switches", 0))
        backend = slot.backend
        ee_p, _ = backend.ee_pose(slot.data)
        tgt_p, _ = backend.ee_target()
        g.ee_errors.append(float(np.linalg.norm(ee_p - tgt_p)))
        v_x, wz = getattr(command, "v_x", None), getattr(command, "yaw_rate", None)
        if v_x is None or wz is None:  # a backend without base velocity commands
            return
        lin, ang = backend.base_velocity(slot.data)
        g.forward[0] += v_x * float(lin[0])
        g.forward[1] += v_x * v_x
        g.yaw[0] += wz * float(ang[2])
        g.yaw[1] += wz * wz
        vx_range, wz_range = V_X_RANGE, YAW_RATE_RANGE
        g.saturated += bool(
            v_x <= vx_range[0] + 1e-6
            or v_x >= vx_range[1] - 1e-6
            or wz <= wz_range[0] + 1e-6
            or wz >= wz_range[1] - 1e-6
        )
        if abs(wz) > 0.05:
            g.yaw_flips += bool(g.last_yaw * wz < 0.0)
            g.last_yaw = wz

    def _run_lowlevel(self, i: int, slot: _EnvSlot, command: LowLevelCommand):
        if self.frame_hook is None or self.frame_slices <= 1:
            return slot.backend.step(slot.data, command, self.cfg.control_dt)
        dt = self.cfg.control_dt / self.frame_slices
        hold = slot.backend.hold_command(command)  # the EE delta counts once
        for k in range(self.frame_slices):
            status = slot.backend.step(slot.data, command if k == 0 else hold, dt)
            self.frame_hook(i, slot)
        return status

    def _record(self, i: int, slot: _EnvSlot, outcome: str, steps: int) -> dict:
        entry = self.pool[slot.spec.pool_index]
        return {
            "env": i,
            "outcome": outcome,
            "success": slot.confirmed and outcome == "success",
            "success_first_crossing": slot.moved,
            "lifted": slot.lifted,
            "steps": steps,
            "category": entry.category,
            "terrain": entry.terrain,
            "table_height": slot.spec.params.table_height,
            "start_distance": slot.spec.start_distance,
            "role": "student" if i >= self.num_teacher_envs else "teacher",
            "tag": slot.spec.tag,
            "closest_gripper_m": float(slot.d_min) if np.isfinite(slot.d_min) else None,
            **diagnostics(slot.diag),
        }

    def _reset_env(self, i: int) -> None:
        slot = self.slots[i]
        spec = self.sampler(i, self._rng)
        if not isinstance(spec, EpisodeSpec) or not 0 <= spec.pool_index < len(self.pool):
            raise ValueError(f"sampler returned an invalid EpisodeSpec: {spec!r}")
        entry = self.pool[spec.pool_index]
        if slot.spec is not None:  # recycle the ended episode's model and data
            spares = self._spares.setdefault(slot.spec.pool_index, [])
            if len(spares) < MAX_SPARES:
                spares.append((slot.model, slot.data))
        spares = self._spares.get(spec.pool_index)
        model, data = spares.pop() if spares else (None, None)
        model = randomized_model(entry.scene, spec.params, into=model)
        scene = dataclasses.replace(entry.scene, model=model)
        slot.backend.bind(scene)
        if data is None:
            data = mujoco.MjData(model)
        mujoco.mj_setConst(model, data)  # derived constants after the mass changes
        mujoco.mj_resetDataKeyframe(model, data, model.key(c.STAND_KEY).id)
        support_z = set_table_height(model, data, entry.scene, spec.params.table_height)
        info = entry.scene.info
        slot.object_body = model.body(info.object_body).id
        slot.object_geoms = np.array([model.geom(g).id for g in info.object_geoms])
        if self.cfg.rewards.body_contact > 0:
            masks = self._contact_masks.get(spec.pool_index)
            if masks is None:  # a pool entry's randomized models share its geoms
                robot_body = model.body(c.EE_FRAME).id
                masks = body_contact_masks(model, robot_body, slot.object_geoms)
                self._contact_masks[spec.pool_index] = masks
            slot.body_geoms, slot.world_geoms = masks
        obj_xy = self._place_object(model, data, entry, spec, support_z)
        base = self._start_pose(entry, obj_xy, spec)
        slot.backend.reset(data, base, non_full_body=self.cfg.non_full_body)
        slot.spec, slot.model, slot.data = spec, model, data
        slot.support_z = support_z
        # Let the object settle under the robot's stand command before recording its start.
        slot.backend.step(data, slot.backend.command_from_action(self._zero_action), SETTLE_TIME)
        pos, rot = self._object_pose(slot)
        slot.start_obj_pos = pos.copy()
        slot.prev_obj_pos = pos.copy()
        slot.start_lowest = self._object_lowest(slot, pos, rot)
        slot.invalid = bool(slot.start_lowest < slot.support_z - 0.02)
        slot.start_base_xy = np.array(base[:2])
        slot.d_min, slot.disp_max = np.inf, 0.0
        slot.executing = slot.moved = slot.confirmed = slot.lifted = False
        slot.diag = _Diagnostics()
        slot.moved_at = -1
        slot.lift_count = 0
        slot.prev_arm_vel = np.zeros(len(self._arm_idx))
        self.prev_actions[i] = 0.0
        self.filtered_actions[i] = 0.0
        student = i >= self.num_teacher_envs
        slot.sensor = self._make_sensor(model, slot, i) if self.perception and student else None

    def _make_sensor(self, model: mujoco.MjModel, slot: _EnvSlot, i: int):
        from hlc.perception import ObjectCloudConfig, ObjectCloudSensor

        seed = int(self._rng.integers(0, 2**31 - 1))
        cfg = ObjectCloudConfig(num_points=self.cfg.points, seed=seed)
        return ObjectCloudSensor(model, slot.object_geoms, cfg)

    def _place_object(self, model, data, entry, spec: EpisodeSpec, support_z: float) -> np.ndarray:
        info = entry.scene.info
        table, place, shape = info.table, info.placement, info.object
        margin = float(shape.radius) + 0.02
        cx, cy = table.center
        hx, hy = table.half_extents
        front = cx - hx
        x_lo, x_hi = front + margin, min(front + margin + 0.12, cx + hx - margin)
        x = x_lo + spec.object_depth * max(x_hi - x_lo, 0.0)
        y = cy + spec.object_lateral * max(hy - margin, 0.0)
        quat = _quat_mul(_yaw_quat(spec.object_yaw), np.asarray(place.quat))
        jnt = model.body_jntadr[model.body(info.object_body).id]
        adr = model.jnt_qposadr[jnt]
        # The rest pose is about the object's frame origin: keep its height above the support.
        data.qpos[adr : adr + 3] = (x, y, place.pos[2] - place.support_z + support_z)
        data.qpos[adr + 3 : adr + 7] = quat
        return np.array([x, y])

    def _start_pose(
        self, entry, obj_xy: np.ndarray, spec: EpisodeSpec
    ) -> tuple[float, float, float]:
        table = entry.scene.info.table
        nominal = obj_xy - np.array([self.cfg.approach_distance, 0.0])
        offset = spec.start_distance * np.array(
            [np.cos(spec.start_angle), np.sin(spec.start_angle)]
        )
        start = nominal + offset
        limit = table.center[0] - table.half_extents[0] - TABLE_CLEARANCE
        if start[0] > limit:
            start[0] = nominal[0] - abs(offset[0])
        to_obj = obj_xy - start
        yaw = float(np.arctan2(to_obj[1], to_obj[0]) + spec.heading_error)
        return float(start[0]), float(start[1]), yaw

    # ----------------------------------------------------------------- read-outs
    def _object_pose(self, slot: _EnvSlot) -> tuple[np.ndarray, np.ndarray]:
        b = slot.object_body
        return slot.data.xpos[b].copy(), slot.data.xmat[b].reshape(3, 3).copy()

    def _object_lowest(self, slot: _EnvSlot, pos: np.ndarray, rot: np.ndarray) -> float:
        shape = self.pool[slot.spec.pool_index].scene.info.object
        return float(pos[2] - shape.support(rot.T @ np.array([0.0, 0.0, -1.0])))

    def _gripper_distance(self, slot: _EnvSlot, obj_pos: np.ndarray, obj_rot: np.ndarray) -> float:
        ee = slot.backend.grasp_point(slot.data)
        shape = self.pool[slot.spec.pool_index].scene.info.object
        local = obj_rot.T @ (ee - obj_pos)
        return float(max(shape.sdf(local[None])[0], 0.0))

    def _facing(self, slot: _EnvSlot, obj_pos: np.ndarray) -> float:
        pos, quat = slot.backend.base_pose(slot.data)
        heading = _quat_mat(quat)[:2, 0]
        to_obj = obj_pos[:2] - pos[:2]
        n = np.linalg.norm(heading) * np.linalg.norm(to_obj)
        return float(heading @ to_obj / n) if n > 1e-9 else 0.0

    def snapshot(self, i: int) -> RobotSnapshot:
        """Env ``i``'s state in its robot's base frame (terms read it)."""
        slot = self.slots[i]
        q, v = slot.backend.joint_state(slot.data)
        pos, quat = slot.backend.base_pose(slot.data)
        R = _quat_mat(quat)
        lin, ang = slot.backend.base_velocity(slot.data)
        ee_p, ee_R = slot.backend.ee_pose(slot.data)
        tgt_p, _ = slot.backend.ee_target()
        obj_p, obj_R = self._object_pose(slot)
        t = int(self.episode_length_buf[i])
        snap = RobotSnapshot(
            joint_pos=q,
            joint_vel=v,
            ee_pos=R.T @ (ee_p - pos),
            ee_rot=R.T @ ee_R,
            ee_target_pos=R.T @ (tgt_p - pos),
            base_lin_vel=lin,
            base_ang_vel=ang,
            gravity=R.T @ np.array([0.0, 0.0, -1.0]),
            prev_action=self.prev_actions[i],
            object_pos=R.T @ (obj_p - pos),
            object_rot=R.T @ obj_R,
            # clipped: an episode whose success hold is pending runs past its budget
            time_left=np.array([max(1.0 - t / self.cfg.episode_steps, 0.0)]),
        )
        return snap

    def _compute_observations(self) -> None:
        for i, slot in enumerate(self.slots):
            snap = self.snapshot(i)
            fill(self.proprio_terms, snap, self._obs["proprio"][i])
            fill(self.privileged_terms, snap, self._obs["privileged"][i])
            self._obs["shape_latent"][i] = self._latents[slot.spec.pool_index]
            if slot.sensor is not None:
                pos, quat = slot.backend.base_pose(slot.data)
                pts, mask = slot.sensor.observe(slot.data, pos, quat)
                self._obs["points"][i] = pts
                self._obs["points_mask"][i] = mask
