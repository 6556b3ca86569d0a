"""Whole-body QP control on Pinocchio + ProxQP (standalone; imports neither MuJoCo nor torch).

Build a :class:`RobotModel`, choose tasks and constraints, build a QP with a formulation
(:class:`InverseDynamicsQP` for torque control, :class:`DifferentialIKQP` for velocity
control) and solve it with :class:`ProxQPSolver` (or :class:`QpsolversSolver` to
cross-check). Ready controllers: :class:`ArmController` for fixed-base arms and
:class:`LeggedManipulatorController` for legged manipulators (``b1z1_config()``).
"""

from wbc_qp.constraints import (
    BaseBounds,
    FloatingBaseDynamics,
    JointLimits,
    PointContact,
    SupportPolygon,
    TorqueLimits,
)
from wbc_qp.controllers import (
    ArmController,
    ControlOutput,
    LeggedManipulatorConfig,
    LeggedManipulatorController,
    TaskGains,
    b1z1_config,
)
from wbc_qp.exceptions import ConfigurationError, NoSolutionFound, WbcError
from wbc_qp.formulations import (
    DifferentialIKQP,
    InverseDynamicsQP,
    InverseDynamicsResult,
    QPProblem,
)
from wbc_qp.model import RobotModel
from wbc_qp.solvers import ProxQPSolver, QPSolution, QpsolversSolver
from wbc_qp.tasks import (
    BaseTask,
    ComTask,
    ContactForceTask,
    FrameOrientationTask,
    FramePositionTask,
    FrameTask,
    PostureTask,
    Task,
)

__version__ = "0.1.0"

__all__ = [
    "ArmController",
    "BaseBounds",
    "BaseTask",
    "ComTask",
    "ConfigurationError",
    "ContactForceTask",
    "ControlOutput",
    "DifferentialIKQP",
    "FloatingBaseDynamics",
    "FrameOrientationTask",
    "FramePositionTask",
    "FrameTask",
    "InverseDynamicsQP",
    "InverseDynamicsResult",
    "JointLimits",
    "LeggedManipulatorConfig",
    "LeggedManipulatorController",
    "NoSolutionFound",
    "PointContact",
    "PostureTask",
    "ProxQPSolver",
    "QPProblem",
    "QPSolution",
    "QpsolversSolver",
    "RobotModel",
    "SupportPolygon",
    "Task",
    "TaskGains",
    "TorqueLimits",
    "WbcError",
    "b1z1_config",
]
