"""QP formulations: inverse dynamics (torque control) and differential IK (velocity control)."""

from wbc_qp.formulations.differential_ik import DifferentialIKQP
from wbc_qp.formulations.inverse_dynamics import InverseDynamicsQP, InverseDynamicsResult
from wbc_qp.formulations.qp_problem import QPProblem

__all__ = ["DifferentialIKQP", "InverseDynamicsQP", "InverseDynamicsResult", "QPProblem"]
