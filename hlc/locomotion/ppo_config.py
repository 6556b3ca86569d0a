"""The learned low level's PPO environment: its configuration and reward terms.

:class:`PPOEnvConfig` configures :class:`~hlc.locomotion.ppo_env.PPOLocomotionEnv` (see
that module for the task); the reward terms are :class:`RewardTerm` data over a
:class:`RewardState` (one row per env), weighted per second (legged_gym's convention).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from hlc.lowlevel.base import FALL_HEIGHT, FALL_TILT
from hlc.lowlevel.non_phased import leg_limits
from robots.scene.terrain import TERRAINS
from wbc_qp.controllers import b1z1_config

#: wbc_qp's nominal base height in [m] above the ground (the QP the policy hands over with).
QP_BASE_HEIGHT = b1z1_config().base_height


class RewardState(NamedTuple):
    """What the reward terms read, one row per env (base frame unless stated)."""

    lin_vel: np.ndarray  # (N, 3) [m/s]
    ang_vel: np.ndarray  # (N, 3) [rad/s]
    command: np.ndarray  # (N, 2) v_x [m/s], yaw rate [rad/s]
    leg_pos: np.ndarray  # (N, 12) leg joint angles [rad]
    leg_torque: np.ndarray  # (N, 12) leg actuator torques [N m]
    action: np.ndarray  # (N, 12) this step's action
    last_action: np.ndarray  # (N, 12) the previous step's action
    base_height: np.ndarray  # (N,) base origin above the terrain under it [m]
    contact: np.ndarray  # (N, 4) bool, foot touching (FL, FR, RL, RR)
    clock_contact: np.ndarray  # (N, 4) bool, the clock's in_contact the policy was shown
    fallen: np.ndarray  # (N,) bool


def track_lin_vel(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """``exp(-|v_xy - (v_x cmd, 0)|^2 / sigma)`` (the lateral command is zero)."""
    err = np.square(s.lin_vel[:, 0] - s.command[:, 0]) + np.square(s.lin_vel[:, 1])
    return np.exp(-err / cfg.tracking_sigma_lin)


def track_yaw_rate(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """``exp(-(w_z - yaw cmd)^2 / sigma)``."""
    return np.exp(-np.square(s.ang_vel[:, 2] - s.command[:, 1]) / cfg.tracking_sigma_yaw)


def lin_vel_z(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Vertical base velocity squared [m^2/s^2]."""
    return np.square(s.lin_vel[:, 2])


def ang_vel_xy(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Roll and pitch rate squared [rad^2/s^2]."""
    return np.square(s.ang_vel[:, :2]).sum(1)


def torques(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Sum of squared leg torques [N^2 m^2]."""
    return np.square(s.leg_torque).sum(1)


def action_rate(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Squared change of the normalized action since the last step."""
    return np.square(s.action - s.last_action).sum(1)


def joint_limits(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """How far [rad] the legs are outside the soft limits (``soft_joint_limit`` of range)."""
    lo, hi = leg_limits()
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * cfg.soft_joint_limit
    return (np.maximum(mid - half - s.leg_pos, 0) + np.maximum(s.leg_pos - mid - half, 0)).sum(1)


def base_height(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Squared deviation [m^2] of the base height from ``base_height_target``."""
    return np.square(s.base_height - cfg.base_height_target)


def clock_contact(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """Fraction of feet whose contact matches the clock's ``in_contact`` schedule."""
    return (s.contact == s.clock_contact).mean(1)


def termination(s: RewardState, cfg: PPOEnvConfig) -> np.ndarray:
    """1 on a fall (time-outs are not terminations)."""
    return s.fallen.astype(float)


@dataclass(frozen=True)
class RewardTerm:
    """One reward term: a name, ``func(state, cfg) -> (N,)`` and a weight per second."""

    name: str
    func: Callable[[RewardState, PPOEnvConfig], np.ndarray]
    weight: float


def default_rewards() -> tuple[RewardTerm, ...]:
    """Return the default terms (legged_gym's scales, retuned for the 50 kg B1)."""
    return (
        RewardTerm("track_lin_vel", track_lin_vel, 1.0),
        RewardTerm("track_yaw_rate", track_yaw_rate, 0.5),
        RewardTerm("lin_vel_z", lin_vel_z, -2.0),
        RewardTerm("ang_vel_xy", ang_vel_xy, -0.05),
        RewardTerm("torques", torques, -2e-6),
        RewardTerm("action_rate", action_rate, -0.01),
        RewardTerm("joint_limits", joint_limits, -10.0),
        RewardTerm("base_height", base_height, -10.0),
        RewardTerm("clock_contact", clock_contact, 0.5),
        RewardTerm("termination", termination, -100.0),
    )


@dataclass(frozen=True)
class PPOEnvConfig:
    """The PPO environment (see the module doc); validated on construction."""

    num_envs: int = 64
    """Rows (parallel episodes)."""
    nthread: int = 2
    """Threads each scene group's ``mujoco.batch.Batch`` steps on."""
    seed: int = 0
    """Seeds commands, spawns, randomization and pushes."""
    episode_s: float = 10.0
    """Episode length in [s] (a time-out)."""
    terrains: tuple[str, ...] = TERRAINS
    """Terrain types; row ``i`` has type ``terrains[i % len(terrains)]``."""
    relief_levels: tuple[float, ...] = (0.02, 0.05, 0.08)
    """Curriculum levels: peak-to-peak relief in [m] of heightfield and trimesh."""
    init_level: int = 0
    """Level every row starts at."""
    promote_tracking: float = 0.7
    """Mean ``track_lin_vel`` term over an episode without a fall that moves a row up."""
    terrain_seed: int = 1000
    """Terrain seed of level 0 (level ``k`` uses ``terrain_seed + k``)."""
    command_interval_s: tuple[float, float] = (2.0, 4.0)
    """Time between command draws in [s], uniform."""
    v_x_range: tuple[float, float] = (-0.6, 0.6)
    """Forward velocity commands in [m/s]."""
    yaw_rate_range: tuple[float, float] = (-1.0, 1.0)
    """Yaw-rate commands in [rad/s]."""
    friction_range: tuple[float, float] = (0.3, 3.0)
    """Friction scale of feet and terrain (nominal 1), uniform per episode."""
    mass_scale_range: tuple[float, float] = (0.8, 1.2)
    """Trunk mass and inertia scale, uniform per episode."""
    payload_range: tuple[float, float] = (0.0, 5.0)
    """Mass added to the trunk in [kg], uniform per episode."""
    com_offset: float = 0.03
    """Largest trunk centre-of-mass offset per axis in [m]."""
    push_force_range: tuple[float, float] = (0.0, 150.0)
    """Push magnitude in [N], uniform; (0, 0) disables pushes."""
    push_duration_s: tuple[float, float] = (0.1, 0.2)
    """Push duration in [s], uniform."""
    push_interval_s: float = 3.0
    """Mean time between pushes in [s] (exponential, plus the push itself)."""
    spawn_radius: float = 2.0
    """Spawn positions uniform in a disc of this radius in [m] around the origin."""
    edge_margin: float = 0.6
    """An episode times out within this distance in [m] of the terrain's edge."""
    contact_threshold: float = 1.0
    """Touch-sensor force in [N] above which a foot is in contact."""
    tracking_sigma_lin: float = 0.1
    """Width of the linear-velocity tracking kernel [m^2/s^2]."""
    tracking_sigma_yaw: float = 0.1
    """Width of the yaw-rate tracking kernel [rad^2/s^2]."""
    base_height_target: float = QP_BASE_HEIGHT
    """Base origin height above the terrain in [m] the ``base_height`` term asks for
    (default: wbc_qp's nominal, so the policy keeps the QP's posture for handovers)."""
    soft_joint_limit: float = 0.9
    """Fraction of each leg joint's range inside which ``joint_limits`` is zero."""
    fall_height: float = FALL_HEIGHT
    """Fall rule: base origin height above the terrain in [m]."""
    fall_tilt: float = FALL_TILT
    """Fall rule: base tilt from the vertical in [rad]."""
    rewards: tuple[RewardTerm, ...] = field(default_factory=default_rewards)
    """The reward terms and weights."""

    def __post_init__(self) -> None:
        for name in ("num_envs", "nthread"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"{name} must be a positive integer; got {v!r}")
        for name in ("seed", "init_level", "terrain_seed"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ValueError(f"{name} must be a non-negative integer; got {v!r}")
        if not self.terrains or any(t not in TERRAINS for t in self.terrains):
            raise ValueError(
                f"terrains must be a non-empty subset of {TERRAINS}; got {self.terrains}"
            )
        if len(set(self.terrains)) != len(self.terrains):
            raise ValueError(f"terrains must be distinct; got {self.terrains}")
        levels = self.relief_levels
        if not levels or any(not 0.0 < a <= 0.2 for a in levels) or list(levels) != sorted(levels):
            raise ValueError(f"relief_levels must be increasing values in (0, 0.2] m; got {levels}")
        if self.init_level >= len(levels):
            raise ValueError(f"init_level must be < len(relief_levels); got {self.init_level}")
        ranges = {
            "command_interval_s": (1e-3, None),
            "v_x_range": (None, None),
            "yaw_rate_range": (None, None),
            "friction_range": (1e-6, None),
            "mass_scale_range": (1e-6, None),
            "payload_range": (0.0, None),
            "push_force_range": (0.0, None),
            "push_duration_s": (1e-3, None),
        }
        for name, (low, high) in ranges.items():
            v = getattr(self, name)
            ok = len(v) == 2 and all(math.isfinite(x) for x in v) and v[0] <= v[1]
            if not ok or (low is not None and v[0] < low) or (high is not None and v[1] > high):
                raise ValueError(f"{name} must be (low, high), low <= high, low >= {low}; got {v}")
        positive = (
            "episode_s",
            "push_interval_s",
            "contact_threshold",
            "tracking_sigma_lin",
            "tracking_sigma_yaw",
            "base_height_target",
            "fall_height",
            "fall_tilt",
        )
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0; got {v!r}")
        for name in ("com_offset", "spawn_radius", "edge_margin"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0; got {v!r}")
        for name in ("promote_tracking", "soft_joint_limit"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ValueError(f"{name} must be in (0, 1]; got {v!r}")
        names = [t.name for t in self.rewards]
        if len(set(names)) != len(names) or not all(
            isinstance(t, RewardTerm) for t in self.rewards
        ):
            raise ValueError(f"rewards must be RewardTerms with distinct names; got {names}")
        if not all(math.isfinite(t.weight) for t in self.rewards):
            raise ValueError("rewards: every weight must be finite")

    def to_dict(self) -> dict:
        """Return the config as JSON-friendly data (reward functions by name)."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        out["rewards"] = [{"name": t.name, "weight": t.weight} for t in self.rewards]
        return out

    def levels(self, terrain: str) -> tuple[float, ...]:
        """Return the relief levels of ``terrain`` (one, unused, for the plane)."""
        return (0.0,) if terrain == "plane" else self.relief_levels
