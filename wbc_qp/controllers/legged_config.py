"""Configuration of :class:`LeggedManipulatorController` (frozen dataclasses)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class TaskGains:
    """Weight and gains of one task (scalars or per-row tuples)."""

    weight: float | tuple[float, ...]
    kp: float | tuple[float, ...]
    kd: float | tuple[float, ...]


@dataclass(frozen=True)
class LeggedManipulatorConfig:
    """Everything robot-specific the legged manipulator controller needs.

    Frame names come from the robot's URDF; numbers are SI ([m], [s], [rad], [N]).
    """

    base_frame: str
    """Frame of the floating base."""
    feet: dict[str, str]
    """Leg name -> foot frame (point-contact frame, e.g. the foot sphere centre)."""
    ee_frame: str
    """Frame the end-effector task acts on (one that the gripper joint does not move)."""
    arm_joints: tuple[str, ...]
    """Arm joint names (for posture weights)."""
    gripper_joints: tuple[str, ...] = ()
    """Gripper joint names; their posture target follows the gripper command."""
    arm_posture: tuple[float, ...] = ()
    """Posture reference of the arm joints (empty: the initial configuration's). A
    reference away from the joint limits keeps the arm out of its folded corner."""
    gripper_open: tuple[float, ...] = ()
    """Gripper joint positions when open, one per gripper joint."""
    gripper_closed: tuple[float, ...] = ()
    """Gripper joint positions when closed."""
    trot_pairs: tuple[tuple[str, ...], ...] = ()
    """Leg groups that swing together in the trot (e.g. diagonals)."""
    arm_base_frame: str = ""
    """Frame at the arm's shoulder; the reach projection is centred on it."""
    dt: float = 0.002
    """Control period in [s]."""
    base_height: float = 0.50
    """Nominal base height in [m] above the ground."""
    height_bounds: tuple[float, float] = (0.30, 0.60)
    """Hard bounds in [m] of the base origin's height (full-body mode)."""
    hip_frames: tuple[str, ...] = ()
    """Hip frames kept within ``hip_height`` above the ground: a pitched base otherwise
    lifts the far hips out of the legs' reach (the feet leave the ground)."""
    hip_height: tuple[float, float] = (0.2, 0.6)
    """Height bounds in [m] of the hip frames above the ground."""
    knee_frames: tuple[str, ...] = ()
    """Knee frames kept at least ``knee_clearance`` above the ground."""
    knee_clearance: float = 0.08
    """Minimum knee height in [m] above the ground (a deep squat with a pitched base
    otherwise kneels on the calves)."""
    pitch_limit: float = 0.6
    """Hard base pitch bound in [rad] (|pitch| <= limit)."""
    gait_period: float = 0.5
    """Trot period in [s]."""
    duty: float = 0.6
    """Fraction of the period a foot is in stance."""
    swing_height: float = 0.08
    """Swing apex height in [m]."""
    foot_radius: float = 0.0
    """Height in [m] of the foot frame above the ground in contact."""
    raibert_gain: float = 0.1
    """Foothold velocity-feedback gain in [s]."""
    max_step: float = 0.3
    """Max foothold distance from the hip in [m]."""
    mu: float = 0.6
    """Friction coefficient of the contact pyramid."""
    fmax: float = 700.0
    """Max normal force per foot in [N]."""
    fmin: float = 20.0
    """Min normal force per stance foot in [N] (a foot the QP may unload is a foot the
    robot may tip about); ramped to 0 with the contact before lift-off."""
    contact_ramp: float = 0.05
    """Normal-force ramp duration around lift-off and touch-down in [s]."""
    base: TaskGains = TaskGains(
        (10, 10, 20, 20, 20, 10), (40, 40, 200, 300, 300, 150), (15, 15, 30, 35, 35, 25)
    )
    """Base task [fwd, lat, z, roll, pitch, yaw] in full-body mode."""
    walking_base: TaskGains = TaskGains(
        (100, 100, 20, 20, 20, 50), (100, 100, 200, 300, 300, 150), (40, 40, 30, 35, 35, 25)
    )
    """Base task while walking (height and pitch weights: ``walking_height_weight``,
    ``walking_pitch_weight``). Stiffer in the plane than ``base``: the velocity command is
    tracked within about 0.01 m/s; standing keeps ``base`` so the legs may shift the base
    for reach."""
    full_body_height_weight: float = 1.0
    """Weight of base height in full-body mode (low: traded for reach)."""
    full_body_pitch_weight: float = 1.0
    """Weight of base pitch in full-body mode (low: traded for reach)."""
    locked_xy_weight: float = 300.0
    """Weight of the base's horizontal position while standing with ``non_full_body``
    (anchored over the feet): low, a target the arm cannot reach drags the base forward
    until it tips (full-body mode keeps ``base.weight``: there shifting the base helps the
    legs reach low)."""
    max_relax: int = 2
    """How far an infeasible QP is relaxed before the safe command: 0 not at all, 1
    without the state bounds (base height, pitch, knee/hip heights, support polygon), 2
    also without the joint-limit bounds."""
    walking_height_weight: float = 20.0
    """Weight of base height while walking (full-body mode): a base that squats for
    reach while trotting fast runs into the knee and height bounds."""
    walking_pitch_weight: float = 20.0
    """Weight of base pitch while walking (full-body mode)."""
    walking_ee_weight_scale: float = 1.0
    """Factor on the EE task's weights while walking (< 1 trades EE accuracy for base
    velocity tracking)."""
    locked_weight: float = 500.0
    """Weight of base height and pitch when ``non_full_body`` locks them."""
    swing: TaskGains = TaskGains(100.0, 1000.0, 60.0)
    """Swing-foot position task."""
    ee: TaskGains = TaskGains((30.0, 30.0, 30.0, 3.0, 3.0, 3.0), 200.0, 28.0)
    """End-effector pose task [x, y, z, rx, ry, rz]."""
    ee_ki: float = 1000.0
    """Integral gain in [1/s^3] on the EE position error: removes the steady error the
    arm's simulated joint friction leaves (keep below ``kp * kd``)."""
    ee_max_speed: float = 0.4
    """The EE reference moves toward a new target at most this fast in [m/s] (and
    ``ee_max_angular_speed`` in [rad/s]): large steps in the target never become large
    task errors that would yank the whole body."""
    ee_max_angular_speed: float = 1.5
    """Angular rate limit of the EE reference in [rad/s]."""
    ee_integral_limit: float = 0.02
    """Anti-windup clamp of the integrated EE position error in [m s]."""
    posture_weights: dict[str, float] = field(
        default_factory=lambda: {"legs": 0.01, "arm": 0.1, "gripper": 10.0}
    )
    """Posture-task weights by joint group."""
    posture_kp: float = 50.0
    """Posture proportional gain."""
    posture_kd: float = 10.0
    """Posture derivative gain."""
    force_weight: float = 1e-4
    """Contact-force regularization weight (toward m g / n_stance)."""
    reach_radius: tuple[float, float] = (0.2, 0.75)
    """Full-body reach: min/max distance in [m] of the EE target from the shoulder."""
    reach_radius_locked: tuple[float, float] = (0.2, 0.45)
    """Arm-only reach (non-full-body): min/max distance from the shoulder in [m]."""
    reach_height: tuple[float, float] = (0.10, 1.0)
    """Full-body EE target height bounds in [m] above the ground."""
    reach_height_locked: tuple[float, float] = (0.50, 1.0)
    """Arm-only EE target height bounds in [m]."""
    command_frame_max_error: tuple[float, float] = (0.0, 0.0)
    """While walking, the largest distance in [m] and yaw difference in [rad] of the
    command frame (the EE target's frame) from the base reference."""
    v_x_range: tuple[float, float] = (-0.6, 0.6)
    """Forward velocity command range in [m/s] (clipped)."""
    yaw_rate_range: tuple[float, float] = (-1.0, 1.0)
    """Yaw-rate command range in [rad/s] (clipped)."""
    joint_limit_margin: float = 0.05
    """Distance in [rad] kept from every joint's position limit: a joint that reaches
    its hard stop gets a limit force the QP knows nothing about."""
    support_margin: float = 0.06
    """Distance in [m] the CoM keeps from the support polygon's edges (standing)."""
    eps_abs: float = 1e-6
    """ProxQP tolerance (at 1e-5 warm-started solves were measured up to 43 N off the
    exact optimum on 7% of walking QPs; see benchmarks/results/wbc.md)."""
    solver: Literal["proxqp", "daqp"] = "daqp"
    """QP solver: ``"daqp"`` (DAQP's exact dual active set, cold every tick, so an
    answer depends on the state alone) or ``"proxqp"`` (persistent, warm-started
    ProxQP). On the B1 + Z1 walking QPs DAQP solves in about half ProxQP's time with
    no cold retries, and the closed-loop tracking figures are the same
    (``benchmarks/bench_wbc.py``, ``benchmarks/bench_wbc_tracking.py --solver``)."""
    foothold_replan_period: float = 0.02
    """A swing foot's foothold is re-planned from the measured base velocity at most
    this often in [s], and at once when the command changes (at lift-off always);
    between re-plans its swing curve is only evaluated. 0 re-plans every tick."""
    qp_max_iter: int = 50
    """ProxQP outer-iteration limit per solve (a tick's QP converges in a few)."""
    qp_max_iter_in: int = 50
    """ProxQP inner iterations per outer one: with ``qp_max_iter`` it bounds the time a
    failing solve can take (at ProxQP's defaults an infeasible QP took up to 3.7 s; at
    50 x 50 the worst measured was 32 ms)."""
