"""KinematicConfig: the settings of the kinematic low level (frozen, SI units)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hlc.lowlevel.base import ARM_READY
from hlc.lowlevel.command_frame import ReachSet
from robots.b1z1 import constants as c
from wbc_qp.controllers import b1z1_config

_QP = b1z1_config()


@dataclass(frozen=True)
class KinematicConfig:
    """Settings of :class:`KinematicLowLevel` (SI units)."""

    physics_dt: float = 0.005
    """Physics step in [s] of the kinematic scene. 0.01 (with the servos at the same
    ``servo_frequency``) halves the physics cost and kept the shipped student's
    ``hlc eval`` success (81 % against 75 %, 20 episodes per category), but MuJoCo then
    softens the gripper pads' contacts (their 4 ms time constant is raised to two steps):
    the jaws sink ~0.09 rad deeper into a grasped box and a 10 cm lift rises 13.6 cm
    (``tests/hlc/test_lowlevel.py``'s grasp test fails), so it is not the default."""
    servo_frequency: float = 80.0
    """Natural frequency in [rad/s] of the joint servos (the scene's ``servo_bandwidth``
    is ``servo_frequency * physics_dt``, which must stay in (0, 1])."""
    ik_dt: float = 0.1
    """Period in [s] of the differential-IK update (a multiple of ``physics_dt``):
    10 Hz, one update per 0.1 s high-level step (the EE target changes once per step).
    ``python -m hlc.lowlevel.benchmark kinematic --set ik_dt=...`` measures the cost per
    0.1 s step and the EE error after a 2 cm + 2 cm step (this machine, no contacts but
    the feet, physics skipped): 0.4 ms and 0.8 mm after 0.1 s at 10 Hz, 0.7 ms and 1.3 mm
    at 20 Hz (with ``ik_correction`` 0.8); < 0.1 mm after 0.5 s either way."""
    ik_correction: float = 1.0
    """Fraction of the EE, base and feet task errors corrected per IK update (the
    tasks' error gain is ``ik_correction / ik_dt`` in [1/s]); 1 at 10 Hz (0.8 leaves
    6 mm of a 2 cm + 2 cm step after 0.1 s)."""
    ik_solver: str = "daqp"
    """Solver of the IK QP: ``"daqp"`` (:class:`wbc_qp.solvers.DaqpSolver`, exact, cold)
    or ``"proxqp"`` (:class:`wbc_qp.ProxQPSolver`, warm-started)."""
    posture_gain: float = 2.0
    """Error gain in [1/s] of the posture task."""
    ee_weight: tuple[float, ...] = (30.0, 30.0, 30.0, 3.0, 3.0, 3.0)
    """EE task weights ``[x, y, z, rx, ry, rz]`` (world rows)."""
    base_weight: tuple[float, ...] = (100.0, 100.0, 0.3, 100.0, 0.3, 100.0)
    """Base task weights ``[fwd, lat, z, roll, pitch, yaw]`` in full-body mode."""
    locked_weight: float = 1000.0
    """Base height and pitch weight when ``non_full_body`` locks them."""
    foot_weight: float = 10.0
    """Weight of the walking feet's position tasks."""
    posture_weight: float = 0.02
    """Posture task weight (legs and arm); the gripper joint is held by the IK."""
    arm_ready: tuple[float, ...] = ARM_READY
    """Arm joint angles [rad] at reset (see :data:`hlc.lowlevel.base.ARM_READY`)."""
    base_height: float = c.STAND_BASE_HEIGHT
    """Nominal base height in [m] above the terrain."""
    height_bounds: tuple[float, float] = _QP.height_bounds
    """Hard bounds in [m] of the base height above the terrain (the qp backend's)."""
    pitch_limit: float = _QP.pitch_limit
    """Hard bound in [rad] of the base pitch (the qp backend's)."""
    moving_threshold: float = 0.02
    """``|v_x|`` [m/s] or ``|yaw_rate|`` [rad/s] above which the robot walks."""
    reach: ReachSet = ReachSet(_QP.reach_radius, _QP.reach_height)
    """Full-body reach set of the EE target (command frame, around the shoulder); the
    qp backend's (``wbc_qp.controllers.b1z1_config``), so both clip alike."""
    reach_locked: ReachSet = ReachSet(_QP.reach_radius_locked, _QP.reach_height_locked)
    """Arm-only reach set (``non_full_body``), the qp backend's."""

    skip_free_physics: bool = True
    """Skip MuJoCo's physics over servo intervals where no robot geom can touch anything
    and the object rests on its support (:mod:`hlc.lowlevel.contact_free`): the ideal
    servos then only follow their ramps, which is set directly (~20x cheaper). The
    gripper must be still too, unless ``lone_gripper``."""
    lone_gripper: bool = False
    """Also skip the physics while the gripper moves, its joint then simulated on its own
    (:mod:`hlc.lowlevel.lone_joint`, ~70 us per 0.1 s; within 1e-3 rad of the whole
    physics while it closes in free space, ``tests/hlc/test_contact_free.py``). Off by
    default. On 2026-12-19, ``benchmarks/bench_train_ab.py --base 5370a1f --new 96df372``
    (2 rounds, ``--quick``) measured rollouts 1.38-1.60x and end to end 1.25-1.46x from
    a fresh policy, but 1.12-1.14x rollouts and 0.93x end to end from the shipped
    policy: late in training the physics runs at the table anyway. The shipped policy
    evaluated the same with it (teacher 94.3 %, student 93.3 %, 300 episodes, against
    95.3 / 91.3 %). A whole default ``hlc train`` with it on (96df372, seed 0) learned
    slower than the two default runs before it: after 58.5 min (2,175 iterations, 476
    env-steps/s on a slow day for this machine) it evaluated teacher 76.7 % and student
    69.0 %, against 95.0 / 94.0 % and 95.3 / 91.3 %. One run each, so chance may explain
    it; an earlier variant, the moving gripper as an ideal servo (commit daab229,
    reverted), also evaluated lower (83.0 % teacher against 95.3 %)."""
    free_margin: float = 0.02
    """Clearance in [m] beyond the motion bound below which the physics runs."""

    resync_tolerance: tuple[float, float] = (0.02, 0.1)
    """Servo lag in [m] (base position) and [rad] (other joints) beyond which the IK
    restarts from the measured configuration (see :meth:`KinematicLowLevel._resync`)."""

    frame_lead: tuple[float, float] = (0.05, 0.1)
    """How far in [m] and [rad] the command frame may lead the measured base after a
    resync (a blocked base stops the frame too, so the EE target stays reachable)."""

    def __post_init__(self) -> None:
        if not (0 < self.ik_correction <= 1):
            raise ValueError(f"ik_correction must be in (0, 1]; got {self.ik_correction}")
        if self.ik_solver not in ("daqp", "proxqp"):
            raise ValueError(f"ik_solver must be 'daqp' or 'proxqp'; got {self.ik_solver!r}")
        if not (np.isfinite(self.free_margin) and self.free_margin >= 0):
            raise ValueError(f"free_margin must be finite and >= 0; got {self.free_margin}")
        for name in ("physics_dt", "ik_dt", "posture_gain", "base_height", "servo_frequency"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0; got {value}")
        if self.servo_frequency * self.physics_dt > 1.0:
            raise ValueError(
                f"servo_frequency * physics_dt must be <= 1; got {self.servo_frequency}"
                f" * {self.physics_dt}"
            )
        k = self.ik_dt / self.physics_dt
        if abs(k - round(k)) > 1e-6 or round(k) < 1:
            raise ValueError(
                f"ik_dt must be a multiple of physics_dt ({self.physics_dt}); got {self.ik_dt}"
            )
