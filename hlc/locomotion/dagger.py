"""DAgger from wbc_qp's QP controller: data collection in worker processes.

One :func:`collect` call runs ``num_envs`` simulations of the ``rl`` scene (5 ms
physics, PD at 50 Hz) for a number of policy ticks. Each tick the
:class:`~hlc.locomotion.expert.QPExpert` labels the state with its PD targets; the
executed action is the expert's with probability ``beta`` (per tick) and the student
policy's otherwise, so later rounds visit the states the student drives into
(DAgger, Ross et al. 2011). Every episode draws (:class:`CollectConfig`):

- terrain: plane, heightfield or trimesh, relief up to the curriculum level's amplitude;
- friction (feet, terrain) scaled in ``friction_range``, trunk mass in
  ``mass_range`` (payload and model error), centre of mass moved up to ``com_offset``;
- commands resampled every 1-3 s: standing, walking, turning, both, over the command
  ranges (v_x in [-0.6, 0.6] m/s, yaw rate in [-1, 1] rad/s); the EE target either
  held, or moving toward a goal drawn in the whole-body reach set (ahead of the
  shoulder, from ground level to above the trunk: the reaches a high-level policy asks
  for at tables of 0-0.6 m) with a random rotation drift;
- chattering segments: the command redrawn every 0.1 s, as a high-level policy trained
  on the ideal low level sends it;
- pushes: horizontal forces on the trunk.

Episodes end after ``episode_s`` or when the robot falls (counted).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin
import torch

from hlc.env.randomization import EpisodeParams, randomized_model
from hlc.locomotion.expert import QPExpert
from hlc.locomotion.gait_clock import clock_features
from hlc.locomotion.observations import ACTION_CLIP
from hlc.locomotion.policy import LocomotionPolicy
from hlc.lowlevel.command_frame import clip_to_reach
from hlc.lowlevel.rl import RLLowLevel
from robots.b1z1 import constants as c
from robots.b1z1.model import Scene


@dataclass(frozen=True)
class CollectConfig:
    """What the collection episodes draw (see the module doc)."""

    episode_s: float = 8.0
    """Episode length in [s]."""
    terrains: tuple[str, ...] = ("plane", "heightfield", "trimesh")
    """Terrains drawn uniformly."""
    amplitude: float = 0.03
    """Largest peak-to-peak relief of heightfield/trimesh terrain in [m] (curriculum)."""
    friction_range: tuple[float, float] = (0.3, 3.0)
    """Friction scale of feet and terrain (nominal 1.0)."""
    mass_range: tuple[float, float] = (0.8, 1.25)
    """Trunk mass scale (payload up to ~10 kg and -20 % model error)."""
    com_offset: float = 0.03
    """Largest trunk centre-of-mass offset per axis in [m]."""
    v_x_range: tuple[float, float] = (-0.6, 0.6)
    """Forward velocity commands in [m/s]."""
    yaw_rate_range: tuple[float, float] = (-1.0, 1.0)
    """Yaw-rate commands in [rad/s]."""
    stand_prob: float = 0.35
    """Probability that a command segment stands still."""
    reach_prob: float = 0.6
    """Probability that a segment moves the EE target toward a new goal."""
    chatter_prob: float = 0.25
    """Probability that a segment redraws the whole command every ``chatter_period``:
    velocities uniform over their ranges and EE deltas uniform up to the high level's
    action bounds (+-2 cm, +-0.06 rad per 0.1 s). PPO high-level policies trained on
    the ideal ``kinematic`` backend command like this (bang-bang yaw, stop-and-go)."""
    chatter_period: float = 0.1
    """The high level's period in [s] for chattering segments."""
    ee_speed: float = 0.15
    """Largest EE target speed toward its goal in [m/s]."""
    push_force: tuple[float, float] = (0.0, 120.0)
    """Push force magnitude range in [N] (0 disables)."""
    push_interval_s: float = 3.0
    """Mean time between pushes in [s] (pushes last 0.1-0.2 s)."""


@dataclass
class Batch:
    """Collected samples and episode statistics."""

    obs: np.ndarray
    actions: np.ndarray
    falls: int = 0
    seconds: float = 0.0
    student_seconds: float = 0.0
    v_err_sq: float = 0.0
    v_err_n: int = 0
    expert_failures: int = 0
    extras: dict = field(default_factory=dict)


#: Largest EE delta of a chattering command per high-level period: [m] x3, [rad] x3.
CHATTER_DELTA = np.array([0.02, 0.02, 0.02, 0.06, 0.06, 0.06])

#: Compiled scenes of this process, by (terrain, seed, amplitude).
_SCENES: dict[tuple[str, int, float], Scene] = {}


class _Sim:
    """One simulation: backend, scene per terrain, expert and episode state."""

    def __init__(self, policy: LocomotionPolicy, cfg: CollectConfig, rng: np.random.Generator):
        self.ll = RLLowLevel(policy=policy)
        self.ll.terrain_amplitude = cfg.amplitude
        self.cfg, self.rng = cfg, rng
        self.new_episode()

    def new_episode(self) -> None:
        cfg, rng, ll = self.cfg, self.rng, self.ll
        terrain = str(rng.choice(cfg.terrains))
        seed = 1000 + int(rng.integers(3))
        key = (terrain, seed, ll.terrain_amplitude)
        if key not in _SCENES:  # compiled once per worker process
            _SCENES[key] = ll.build_scene(terrain, 0.0, None, seed)
        scene = _SCENES[key]
        params = EpisodeParams(
            float(rng.uniform(*cfg.friction_range)),
            float(rng.uniform(*cfg.mass_range)),
            tuple(float(x) for x in rng.uniform(-cfg.com_offset, cfg.com_offset, 3)),
            0.0,
        )
        self.model = randomized_model(scene, params)
        self.data = mujoco.MjData(self.model)
        mujoco.mj_setConst(self.model, self.data)
        ll.bind(dataclasses.replace(scene, model=self.model))
        x, y = rng.uniform(-0.5, 0.5, 2)
        ll.reset(self.data, (float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
        self.expert = QPExpert(ll, self.data)
        self.t = 0.0
        self.next_command = 0.0
        self.next_push = rng.exponential(cfg.push_interval_s)
        self.push_end = -1.0
        self.command = (0.0, 0.0)
        self.chatter = False
        self.chatter_delta = np.zeros(6)
        self.next_chatter = 0.0
        self.ee_goal: np.ndarray | None = None
        self.ee_speed = 0.0
        self.ee_rot0 = ll.ee_rel.rotation.copy()
        self.ee_rot_goal = self.ee_rot0

    def _draw_command(self) -> None:
        cfg, rng = self.cfg, self.rng
        if rng.random() < cfg.stand_prob:
            self.command = (0.0, 0.0)
        else:
            v = float(rng.uniform(*cfg.v_x_range))
            w = float(rng.uniform(*cfg.yaw_rate_range))
            kind = rng.integers(3)  # walk, turn, both
            self.command = (v if kind != 1 else 0.0, w if kind != 0 else 0.0)
        self.ee_goal = None
        self.chatter = bool(rng.random() < cfg.chatter_prob)
        self.chatter_delta = np.zeros(6)
        self.next_chatter = self.t
        if not self.chatter and rng.random() < cfg.reach_prob:
            ll = self.ll
            az = rng.uniform(-1.0, 1.0)  # [rad] from straight ahead
            el = rng.uniform(-1.2, 0.7)  # [rad] below / above the shoulder
            r = rng.uniform(ll.reach.radius[0] + 0.15, ll.reach.radius[1])
            d = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
            shoulder = ll.shoulder
            self.ee_goal = clip_to_reach(shoulder + r * d, shoulder, ll.reach)
            self.ee_speed = float(rng.uniform(0.3, 1.0)) * cfg.ee_speed
            # an orientation within 0.6 rad of the reset one (no drift over segments)
            w = rng.normal(size=3)
            w *= rng.uniform(0.0, 0.6) / max(float(np.linalg.norm(w)), 1e-9)
            self.ee_rot_goal = pin.exp3(w) @ self.ee_rot0
        self.next_command = self.t + float(rng.uniform(1.0, 3.0))

    def _push(self) -> None:
        cfg, rng, d = self.cfg, self.rng, self.data
        base = self.ll.base_body
        if self.t >= self.next_push and cfg.push_force[1] > 0:
            ang = rng.uniform(-math.pi, math.pi)
            f = rng.uniform(*cfg.push_force)
            d.xfrc_applied[base, :2] = f * np.cos(ang), f * np.sin(ang)
            self.push_end = self.t + rng.uniform(0.1, 0.2)
            self.next_push = self.t + rng.exponential(cfg.push_interval_s) + 0.5
        elif self.t >= self.push_end:
            d.xfrc_applied[base] = 0.0

    def tick(self, beta: float, out_obs: list, out_act: list, stats: Batch) -> None:
        ll, d, cfg = self.ll, self.data, self.cfg
        if self.t >= self.next_command:
            self._draw_command()
        delta = np.zeros(6)
        if self.chatter:
            if self.t >= self.next_chatter - 1e-9:
                rng = self.rng
                self.command = (
                    float(rng.uniform(*cfg.v_x_range)),
                    float(rng.uniform(*cfg.yaw_rate_range)),
                )
                ticks = cfg.chatter_period / ll.control_dt
                self.chatter_delta = rng.uniform(-1, 1, 6) * CHATTER_DELTA / ticks
                self.next_chatter = self.t + cfg.chatter_period
            delta = self.chatter_delta.copy()
        elif self.ee_goal is not None:
            step = self.ee_goal - ll.ee_rel.translation
            dist = float(np.linalg.norm(step))
            lim = self.ee_speed * ll.control_dt
            delta[:3] = step if dist <= lim else step / dist * lim
            rot = pin.log3(self.ee_rot_goal @ ll.ee_rel.rotation.T)
            ang = float(np.linalg.norm(rot))
            lim = 0.4 * ll.control_dt  # [rad] per tick
            delta[3:] = rot if ang <= lim else rot / ang * lim
        ll.move_ee_target(delta)
        ll.command = self.command
        targets = self.expert.label(d, *self.command)
        # the clock and reference the policy sees follow the expert's gait, after its tick
        ll.track_reference(d, self.expert.controller.gait_switch)
        obs = ll.observe(d, clock_features(self.expert.controller.gait))
        label = np.clip(
            ll.targets_to_action(targets[: ll.policy.action_dim]), -ACTION_CLIP, ACTION_CLIP
        )
        out_obs.append(obs)
        out_act.append(label)
        student = self.rng.random() >= beta
        action = ll.policy.act(obs) if student else label
        ll.apply(d, action)
        ll.ramp_gripper(d, c.GRIPPER_OPEN, ll.steps_per_tick)
        self._push()
        mujoco.mj_step(self.model, d, ll.steps_per_tick)
        self.t += ll.control_dt
        stats.seconds += ll.control_dt
        stats.student_seconds += ll.control_dt * student
        if self.t > 1.0 and self.command[0] != 0.0:
            lin, _ = ll.base_velocity(d)
            stats.v_err_sq += (lin[0] - self.command[0]) ** 2
            stats.v_err_n += 1
        if ll.fallen(d) or self.t >= cfg.episode_s:
            stats.falls += int(ll.fallen(d))
            stats.expert_failures += self.expert.failures
            self.new_episode()


def collect(
    state_dict: dict | None,
    variant: str,
    beta: float,
    ticks: int,
    num_envs: int,
    seed: int,
    cfg: CollectConfig,
) -> Batch:
    """Run ``num_envs`` simulations for ``ticks`` policy ticks each; return the samples."""
    torch.set_num_threads(1)
    parent = os.getppid()
    policy = LocomotionPolicy(variant)
    if state_dict is not None:
        policy.load_state_dict(state_dict)
    policy.eval()
    rng = np.random.default_rng(seed)
    sims = [_Sim(policy, cfg, np.random.default_rng(rng.integers(2**63))) for _ in range(num_envs)]
    obs: list = []
    act: list = []
    stats = Batch(np.zeros(0), np.zeros(0))
    for t in range(ticks):
        if t % 50 == 0 and os.getppid() != parent:
            os._exit(1)  # the trainer was killed: do not run on as an orphan
        for sim in sims:
            sim.tick(beta, obs, act, stats)
    stats.obs = np.asarray(obs, dtype=np.float32)
    stats.actions = np.asarray(act, dtype=np.float32)
    return stats
