"""Whole-body QP control on Pinocchio + ProxQP (standalone; imports neither MuJoCo nor torch).

The controller itself lands with its own issue; this package holds nothing else yet.
"""

__version__ = "0.1.0"
