"""QP solvers: persistent warm-started ProxQP, DAQP, and qpsolvers backends for checks."""

from wbc_qp.solvers.daqp_solver import DaqpSolver
from wbc_qp.solvers.proxqp_solver import ProxQPSolver
from wbc_qp.solvers.qpsolvers_solver import QpsolversSolver
from wbc_qp.solvers.solution import QPSolution

__all__ = ["DaqpSolver", "ProxQPSolver", "QPSolution", "QpsolversSolver"]
