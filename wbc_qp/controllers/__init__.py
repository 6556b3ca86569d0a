"""Controllers composed from wbc_qp's tasks, constraints, formulations and solvers."""

from wbc_qp.controllers.arm_controller import ArmController
from wbc_qp.controllers.legged_config import LeggedManipulatorConfig, TaskGains
from wbc_qp.controllers.legged_manipulator import ControlOutput, LeggedManipulatorController
from wbc_qp.controllers.presets import b1z1_config

__all__ = [
    "ArmController",
    "ControlOutput",
    "LeggedManipulatorConfig",
    "LeggedManipulatorController",
    "TaskGains",
    "b1z1_config",
]
