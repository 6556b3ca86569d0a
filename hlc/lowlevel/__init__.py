"""Low-level backends: one interface (:class:`LowLevel`), chosen by name.

``make_lowlevel("kinematic")`` (ideal diff-IK tracking, for fast training) and
``make_lowlevel("qp")`` (wbc_qp's inverse-dynamics controller with its gait, 2 ms
physics), ``make_lowlevel("rl")`` (the learned locomotion policy, PD at 5 ms),
``make_lowlevel("qp+rl")`` (the QP with the policy as fallback) and ``non_phased`` (the
ablation's joint PD). The environment and training code use only :class:`LowLevel`.
New backends subclass it and register with :func:`register`.
"""

from hlc.lowlevel.base import (
    ARM_READY,
    EE_SITE,
    GRASP_POINT,
    V_X_RANGE,
    YAW_RATE_RANGE,
    LowLevel,
    LowLevelCommand,
    LowLevelStatus,
)
from hlc.lowlevel.command_frame import CommandFrame, ReachSet
from hlc.lowlevel.kinematic import KinematicLowLevel
from hlc.lowlevel.kinematic_config import KinematicConfig
from hlc.lowlevel.non_phased import NonPhasedCommand, NonPhasedLowLevel
from hlc.lowlevel.qp import QPLowLevel
from hlc.lowlevel.qp_rl import QPRLLowLevel
from hlc.lowlevel.registry import LOWLEVELS, make_lowlevel, register
from hlc.lowlevel.rl import RLLowLevel

__all__ = [
    "ARM_READY",
    "EE_SITE",
    "GRASP_POINT",
    "LOWLEVELS",
    "V_X_RANGE",
    "YAW_RATE_RANGE",
    "CommandFrame",
    "KinematicConfig",
    "KinematicLowLevel",
    "LowLevel",
    "LowLevelCommand",
    "LowLevelStatus",
    "NonPhasedCommand",
    "NonPhasedLowLevel",
    "QPLowLevel",
    "QPRLLowLevel",
    "RLLowLevel",
    "ReachSet",
    "make_lowlevel",
    "register",
]
