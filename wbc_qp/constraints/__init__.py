"""Constraints of the whole-body QPs.

Floating-base dynamics and torque limits couple every variable of the inverse-dynamics
QP and are always part of it; contacts and joint limits are objects the caller
configures.
"""

from wbc_qp.constraints.base_bounds import BaseBounds
from wbc_qp.constraints.floating_base_dynamics import FloatingBaseDynamics, TorqueLimits
from wbc_qp.constraints.joint_limits import JointLimits
from wbc_qp.constraints.point_contact import PointContact
from wbc_qp.constraints.support_polygon import SupportPolygon

__all__ = [
    "BaseBounds",
    "FloatingBaseDynamics",
    "JointLimits",
    "PointContact",
    "SupportPolygon",
    "TorqueLimits",
]
