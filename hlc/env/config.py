"""Typed, frozen configuration of the loco-manipulation environment."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from robots.scene import OBJECT_CATEGORIES, TERRAINS
from robots.validation import check_choice, check_int, check_range, check_seed

#: The ``qp`` backend's reference physics step [s] and the range ``qp_physics_dt`` allows.
QP_PHYSICS_DT = 0.002
QP_PHYSICS_DT_RANGE = (0.001, 0.005)
#: The fast ``qp`` training setting (EnvConfig fields): 5 ms physics, the learned legs'
#: step, with the QP every 2nd step (100 Hz).
QP_FAST_TRAINING = {"qp_physics_dt": 0.005, "qp_decimation": 2}

Backend = Literal["kinematic", "qp", "non_phased", "rl", "qp+rl"]


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the staged reward ``r_state + r_varm + r_action`` and its helpers.

    The staged terms follow the reference: approach ``min(d_min - d, 0)``, execution
    ``min(D - D_max, 0)``, completion ``+1``, failure ``-1``. Because the printed staged
    terms never reward progress (they are 0 at best), a progress term (the decrease of
    ``d_min`` / increase of ``D_max`` this step, in [m]) is added with ``progress``.
    """

    approach: float = 1.0
    """Weight of ``r_arrived = min(d_min - d, 0)`` (d: gripper-object distance in [m])."""
    execution: float = 1.0
    """Weight of ``r_doing = min(D - D_max, 0)`` (D: object displacement in [m])."""
    progress: float = 10.0
    """Weight of the per-step progress ``(d_min_prev - d_min) + (D_max - D_max_prev)`` in [m]."""
    completion: float = 1.0
    """Reward ``r_over`` on success."""
    failure: float = -1.0
    """Reward on failure (dropped object, fallen robot, exhausted budget)."""
    arm_velocity_change: float = 0.002
    """Weight of ``r_varm = 1 - exp(mean|v_arm,t-1 - v_arm,t|)`` (arm joints, [rad/s])."""
    action_change: float = 0.01
    """Weight of ``r_action = 1 - exp(mean|a_t-1 - a_t|)`` (normalized actions)."""
    facing: float = 0.02
    """Weight of the auxiliary ``cos`` of the angle between the base heading and the object."""
    exp_clip: float = 2.0
    """Clip of the exponent of ``r_varm`` and ``r_action`` (keeps them bounded)."""
    settle: float = 0.0
    """Weight of a penalty on the object's speed in [m/s] (clipped at ``exp_clip``) per
    step while its hold runs (moved ``success_displacement``, not yet confirmed): an
    object pushed on after it moved ends off the table ("dropped"). 0 turns it off."""
    body_contact: float = 0.1
    """Weight of a penalty of ``-1`` per step while the robot touches the table or the
    ground with anything but its feet and its gripper (``link06``, ``gripperMover``): the
    trunk, the legs, the arm's links ``link00``-``link04``; read from the contacts at the
    step's end. 0 turns it off. Without it, a run with seed 1 learned to lean its trunk
    and arm on the table and stalled (falls, then timeouts with the arm lying on the
    table); with it, seeds 0, 1 and 2 all reach the success targets
    (``benchmarks/results/experiments/body_contact_aaa1740``)."""

    def __post_init__(self) -> None:
        for name in ("approach", "execution", "progress", "completion", "arm_velocity_change"):
            check_range(f"rewards.{name}", getattr(self, name), 0.0, 1e3)
        check_range("rewards.action_change", self.action_change, 0.0, 1e3)
        check_range("rewards.facing", self.facing, 0.0, 1e3)
        check_range("rewards.failure", self.failure, -1e3, 0.0)
        check_range("rewards.exp_clip", self.exp_clip, 1e-3, 20.0)
        check_range("rewards.body_contact", self.body_contact, 0.0, 1e3)
        check_range("rewards.settle", self.settle, 0.0, 1e3)


@dataclass(frozen=True)
class EnvConfig:
    """The high-level task: walk to an object on a table and move it."""

    num_envs: int = 32
    """Number of parallel simulations."""
    workers: int = 2
    """Processes the simulations are split over (one per core; 1 = in this process)."""
    backend: Backend = "kinematic"
    """Low-level backend (``hlc.lowlevel.LOWLEVELS``): ``kinematic`` (ideal diff-IK
    tracking, fast), ``qp`` (wbc_qp's inverse dynamics with its gait), ``non_phased``
    (ablation: the policy emits leg joint targets and the gripper pose itself), ``rl``
    (the learned locomotion policy), ``qp+rl`` (the QP with the policy as fallback)."""
    lowlevel_checkpoint: str = ""
    """Learned low-level policy for the ``rl`` and ``qp+rl`` backends (a ``hlc
    train-lowlevel`` ``policy.pt``); empty: the shipped ``hlc/assets/locomotion/legs.pt``."""
    qp_decimation: int = 1
    """``qp`` backend only: the QP ticks every this many physics steps (``qp_physics_dt``;
    1-4; the torques are held in between). At 2 ms, 2 makes a step ~1.6x cheaper and 4
    ~2.5-3x (``benchmarks/results/lowlevel.md``); 1 is the reference setting."""
    qp_physics_dt: float = QP_PHYSICS_DT
    """``qp`` backend only: its physics step in [s] (0.001-0.005, ``control_dt`` a whole
    multiple of it). 0.002 is the reference setting; 0.005 with ``qp_decimation`` 2 (the
    QP at 100 Hz, the learned legs' physics step) is the fast training setting: 20
    physics steps and 10 QP ticks per high-level step instead of 50 and 13 at 0.002
    with ``qp_decimation`` 4, its tracking figures beside the reference's in
    ``benchmarks/results/lowlevel.md``."""
    non_full_body: bool = False
    """Ablation: the low level locks base height and pitch."""
    command_time_constant: float = 0.0
    """Low-pass filter on the command every backend receives, its time constant in [s]
    (0: off). Each step the low level gets ``f <- k f + (1 - k) a`` of the (clipped)
    action ``a``, ``k = exp(-control_dt / tau)``; the gripper component passes as it is
    and ``f`` starts at zero each episode. Observations and the action-change reward see
    the policy's own action. A physical low level follows smooth commands: a bang-bang
    pattern that the kinematic backend tracks exactly saturates the QP's and the learned
    legs' tracking."""
    seed: int = 0
    """Seeds the scene pool, every episode's randomization and the sensors."""
    control_dt: float = 0.1
    """High-level period in [s] (10 Hz); the decimation is ``control_dt / physics_dt``."""
    episode_steps: int = 100
    """Step budget: high-level steps per episode (the reference's 100 attempts)."""
    teacher_fraction: float = 0.75
    """Fraction of the envs in the teacher group (the first ``round(f * N)``)."""
    terrains: tuple[str, ...] = TERRAINS
    """Terrain types drawn per episode."""
    categories: tuple[str, ...] = OBJECT_CATEGORIES
    """Object categories drawn per episode."""
    table_height_range: tuple[float, float] = (0.0, 0.5)
    """Table-top height in [m] (0 = object on the ground); 0.6 is the stretch setting."""
    start_distance_range: tuple[float, float] = (0.0, 0.5)
    """Distance in [m] of the start from the nominal approach pose."""
    heading_range: float = 0.5236
    """Start heading error in [rad] about facing the object (+-30 deg)."""
    approach_distance: float = 0.75
    """Nominal base-to-object horizontal distance in [m] of the approach pose."""
    friction_range: tuple[float, float] = (0.7, 1.3)
    """Scale on the sliding friction of terrain, table, object and feet."""
    base_mass_range: tuple[float, float] = (0.9, 1.1)
    """Scale on the trunk's mass and inertia."""
    com_offset: float = 0.03
    """Trunk centre-of-mass offset in [m], uniform in +-this per axis."""
    pool_size: int = 36
    """Distinct compiled scenes (terrain x object instance) episodes draw from."""
    success_displacement: float = 0.1
    """Object displacement in [m] that counts as success (moved) ..."""
    success_hold: float = 1.0
    """... when the object is still on its support (or held) this long in [s] after it
    first moved that far: an object dragged 0.1 m and then knocked off the table is not
    a success. 0 scores at the first crossing (the score before this rule); a multiple of
    ``control_dt``. An episode whose confirmation is pending at the step budget runs on
    until it is decided."""
    objects: Literal["train", "held_out"] = "train"
    """Which object instances the scene pool builds: ``train`` (build seeds drawn from
    ``seed`` in [0, 2^31)) or ``held_out`` (seeds in [2^31, 2^32), so never a training
    pool's): ``hlc eval`` evaluates on held-out objects by default."""
    lift_height: float = 0.05
    """Stricter metric: the object held this high in [m] above its start ..."""
    lift_hold_steps: int = 5
    """... for this many consecutive high-level steps."""
    grasp_distance: float = 0.06
    """Gripper-object distance in [m] below which the execution stage starts."""
    drop_depth: float = 0.1
    """The object counts as dropped when it falls this far in [m] below the table top."""
    points: int = 64
    """Points in the student's object cloud."""
    rewards: RewardConfig = field(default_factory=RewardConfig)
    """Reward weights."""

    def __post_init__(self) -> None:
        check_int("num_envs", self.num_envs, 1, 4096)
        check_int("workers", self.workers, 1, 256)
        if self.workers > self.num_envs:
            raise ValueError(f"workers ({self.workers}) must be <= num_envs ({self.num_envs})")
        from hlc.lowlevel import LOWLEVELS

        check_choice("backend", self.backend, sorted(LOWLEVELS))
        if self.lowlevel_checkpoint:
            if self.backend not in ("rl", "qp+rl"):
                raise ValueError(
                    "lowlevel_checkpoint is only used by the 'rl' and 'qp+rl' backends; "
                    f"backend is {self.backend!r}"
                )
            if not Path(self.lowlevel_checkpoint).is_file():
                raise ValueError(f"lowlevel_checkpoint: no file at {self.lowlevel_checkpoint}")
        check_int("qp_decimation", self.qp_decimation, 1, 4)
        if self.qp_decimation != 1 and self.backend != "qp":
            raise ValueError(
                f"qp_decimation is only used by the 'qp' backend; backend is {self.backend!r}"
            )
        check_range("qp_physics_dt", self.qp_physics_dt, *QP_PHYSICS_DT_RANGE)
        if self.qp_physics_dt != QP_PHYSICS_DT and self.backend != "qp":
            raise ValueError(
                f"qp_physics_dt is only used by the 'qp' backend; backend is {self.backend!r}"
            )
        check_range("command_time_constant", self.command_time_constant, 0.0, 5.0)
        check_seed("seed", self.seed)
        check_range("control_dt", self.control_dt, 0.02, 0.5)
        ratio = self.control_dt / self.qp_physics_dt
        if self.backend == "qp" and abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"qp_physics_dt must divide control_dt ({self.control_dt} s) into whole"
                f" steps; got {self.qp_physics_dt}"
            )
        check_int("episode_steps", self.episode_steps, 1, 100_000)
        check_range("teacher_fraction", self.teacher_fraction, 0.0, 1.0)
        for name, values, allowed in (
            ("terrains", self.terrains, TERRAINS),
            ("categories", self.categories, OBJECT_CATEGORIES),
        ):
            if len(values) == 0:
                raise ValueError(f"{name} must name at least one of {list(allowed)}")
            for v in values:
                check_choice(name, v, allowed)
        for name, (low, high), bounds in (
            ("table_height_range", self.table_height_range, (0.0, 0.6)),
            ("start_distance_range", self.start_distance_range, (0.0, 1.0)),
            ("friction_range", self.friction_range, (0.1, 5.0)),
            ("base_mass_range", self.base_mass_range, (0.5, 2.0)),
        ):
            check_range(f"{name}[0]", low, *bounds)
            check_range(f"{name}[1]", high, *bounds)
            if low > high:
                raise ValueError(f"{name} must be (low, high) with low <= high; got {(low, high)}")
        check_range("heading_range", self.heading_range, 0.0, 3.1416)
        check_range("approach_distance", self.approach_distance, 0.3, 1.5)
        check_range("com_offset", self.com_offset, 0.0, 0.1)
        check_int("pool_size", self.pool_size, 1, 10_000)
        check_range("success_displacement", self.success_displacement, 0.01, 1.0)
        check_range("success_hold", self.success_hold, 0.0, 10.0)
        steps = self.success_hold / self.control_dt
        if abs(steps - round(steps)) > 1e-6:
            raise ValueError(
                f"success_hold must be a multiple of control_dt ({self.control_dt} s); "
                f"got {self.success_hold}"
            )
        check_choice("objects", self.objects, ("train", "held_out"))
        check_range("lift_height", self.lift_height, 0.0, 0.5)
        check_int("lift_hold_steps", self.lift_hold_steps, 1, 1000)
        check_range("grasp_distance", self.grasp_distance, 0.0, 0.5)
        check_range("drop_depth", self.drop_depth, 0.01, 1.0)
        check_int("points", self.points, 1, 4096)
        if not isinstance(self.rewards, RewardConfig):
            raise ValueError(f"rewards must be a RewardConfig; got {self.rewards!r}")

    @property
    def success_hold_steps(self) -> int:
        """``success_hold`` in high-level steps."""
        return round(self.success_hold / self.control_dt)

    @property
    def command_keep(self) -> float:
        """The command filter's ``k``: the share of last step's filtered command kept."""
        tau = self.command_time_constant
        return math.exp(-self.control_dt / tau) if tau > 0 else 0.0

    @property
    def num_teacher_envs(self) -> int:
        """Envs ``[0, num_teacher_envs)`` are the teacher group, the rest the student group."""
        return int(round(self.teacher_fraction * self.num_envs))
