"""The command frame of the low levels: :mod:`wbc_qp.locomotion.command_frame`, plus rotations.

:class:`CommandFrame`, :class:`ReachSet`, :func:`clip_to_reach` and :func:`rz` are wbc_qp's
(the QP controller holds its EE target in the same frame); they are re-exported here for the
backends. :func:`rx`, :func:`ry` and :func:`ypr` are the rotation helpers the kinematic
backend uses besides.
"""

from __future__ import annotations

import numpy as np

from wbc_qp.locomotion.command_frame import CommandFrame, ReachSet, clip_to_reach, rz

__all__ = ["CommandFrame", "ReachSet", "clip_to_reach", "rx", "ry", "ypr", "rz"]


def ry(a: float) -> np.ndarray:
    """Return the rotation matrix (3, 3) about y by ``a`` [rad]."""
    c_, s_ = np.cos(a), np.sin(a)
    return np.array([[c_, 0.0, s_], [0.0, 1.0, 0.0], [-s_, 0.0, c_]])


def rx(a: float) -> np.ndarray:
    """Return the rotation matrix (3, 3) about x by ``a`` [rad]."""
    c_, s_ = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c_, -s_], [0.0, s_, c_]])


def ypr(rot: np.ndarray) -> tuple[float, float, float]:
    """Return ZYX Euler angles (yaw, pitch, roll) in [rad] of ``rot = Rz Ry Rx``."""
    yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
    # min/max: np.clip's value at ~5 us less on a scalar
    pitch = float(np.arcsin(min(max(-rot[2, 0], -1.0), 1.0)))
    roll = float(np.arctan2(rot[2, 1], rot[2, 2]))
    return yaw, pitch, roll
