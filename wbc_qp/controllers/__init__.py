"""Controllers composed from wbc_qp's tasks, constraints, formulations and solvers."""

from wbc_qp.controllers.arm_controller import ArmController

__all__ = ["ArmController"]
