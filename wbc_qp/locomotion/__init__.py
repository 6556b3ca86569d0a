"""Locomotion references for a whole-body QP: gait, footholds, swing feet and base motion.

Legs are named end effectors; nothing assumes four legs or three joints per leg. Every
class works in the world frame in SI units and imports only numpy (the command frame's EE
target is a ``pinocchio.SE3``). Invalid arguments raise
:class:`~wbc_qp.exceptions.ConfigurationError`, a ``ValueError`` naming the argument.

- :class:`Gait`, :class:`GaitScheduler`: periodic gaits (stand, trot, walk, or any phase
  offsets), contact state, phases and contact-force ramps. Gaits are values: a scheduler is
  asked for a :class:`Gait`, names serve display and serialization only.
- :class:`GaitSwitch`: the stand/walk rule driven by the velocity command, over a
  scheduler; its state is a value (:class:`GaitSwitchState`) to hand the schedule on.
- :class:`FootholdPlanner`: Raibert footholds with velocity feedback, yaw and reach clamping.
- :class:`SwingTrajectory`: C2 swing-foot trajectories with an apex, re-targetable.
- :class:`BaseReference`: desired base pose integrated from a velocity command, anti-windup,
  anchored over the feet while standing.
- :class:`CommandFrame`: the planar frame integrating the command, holding the EE target
  (:class:`ReachSet`, :func:`clip_to_reach`: where that target may be).

One control tick, for a swing leg ``leg`` (``swings[leg]`` made at its lift-off)::

    switch.update(v_x, w, dt)
    gaits = switch.scheduler
    base = reference.update(dt, v_x=v_x, yaw_rate=w, measured_position=p, measured_yaw=yaw)
    if switch.standing:
        reference.anchor(feet)
    phase = gaits.swing_phase(leg)
    foothold = footholds.target(
        leg, phase, base_position=p, base_yaw=yaw, base_velocity=v,
        command_velocity=(v_x, 0.0), command_yaw_rate=w,
        time_to_touchdown=gaits.time_to_touchdown(leg),
        stance_duration=gaits.gait.stance_duration,
    )
    swings[leg].retarget(foothold.position, phase)
    foot = swings[leg].evaluate(phase)  # position, velocity, acceleration references
    f_max = 700.0 * gaits.force_scale(other_leg)  # the QP's normal-force bound
"""

from wbc_qp.locomotion.base_reference import BaseReference, BaseTarget
from wbc_qp.locomotion.command_frame import CommandFrame, ReachSet, clip_to_reach
from wbc_qp.locomotion.foothold_planner import Foothold, FootholdPlanner
from wbc_qp.locomotion.gait import Gait
from wbc_qp.locomotion.gait_scheduler import GaitScheduler, GaitSchedulerState
from wbc_qp.locomotion.gait_switch import GaitSwitch, GaitSwitchState
from wbc_qp.locomotion.swing_trajectory import SwingState, SwingTrajectory

__all__ = [
    "BaseReference",
    "BaseTarget",
    "CommandFrame",
    "Foothold",
    "FootholdPlanner",
    "Gait",
    "GaitScheduler",
    "GaitSchedulerState",
    "GaitSwitch",
    "GaitSwitchState",
    "ReachSet",
    "SwingState",
    "SwingTrajectory",
    "clip_to_reach",
]
