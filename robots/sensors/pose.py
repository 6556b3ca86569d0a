"""Rigid frames: a pose and the maps between world and frame coordinates."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from robots.validation import check_finite, check_shape


class Pose(NamedTuple):
    """Pose of a frame in the world: ``p_world = mat @ p_frame + pos``."""

    pos: np.ndarray
    """Origin of the frame in world coordinates in [m], (3,)."""
    mat: np.ndarray
    """Rotation from frame to world coordinates (columns: the frame's axes), (3, 3)."""


def make_pose(
    pos: np.ndarray, mat: np.ndarray, *, pos_name: str = "pos", mat_name: str = "mat"
) -> Pose:
    """Return a validated :class:`Pose`; ``mat`` may be given as (9,) (MuJoCo's xmat).

    Args:
        pos: frame origin in world coordinates in [m], (3,).
        mat: frame-to-world rotation matrix, (3, 3) or row-major (9,).
        pos_name: the name of ``pos`` in error messages.
        mat_name: the name of ``mat`` in error messages.

    Raises:
        ValueError: if a shape is wrong, an entry is not finite, or ``mat`` is not a
            rotation (orthonormal with determinant +1, to 1e-6).
    """
    pos = check_shape(pos_name, pos, (3,))
    mat = check_finite(mat_name, mat)
    if mat.shape == (9,):
        mat = mat.reshape(3, 3)
    mat = check_shape(mat_name, mat, (3, 3))
    if not np.allclose(mat.T @ mat, np.eye(3), atol=1e-6) or np.linalg.det(mat) < 0:
        raise ValueError(
            f"{mat_name} must be a rotation matrix (orthonormal, det +1); got {mat.tolist()}"
        )
    return Pose(pos, mat)


def _points(points: np.ndarray) -> np.ndarray:
    pts = check_finite("points", points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3); got {pts.shape}")
    return pts


def to_frame(points: np.ndarray, pose: Pose) -> np.ndarray:
    """Express world points in the frame ``pose``: ``mat.T @ (p - pos)``.

    Args:
        points: points in world coordinates in [m], (N, 3).
        pose: the frame's pose in the world.

    Returns:
        The points in frame coordinates in [m], (N, 3).
    """
    return (_points(points) - pose.pos) @ pose.mat


def from_frame(points: np.ndarray, pose: Pose) -> np.ndarray:
    """Express points given in the frame ``pose`` in world coordinates: ``mat @ p + pos``.

    Args:
        points: points in frame coordinates in [m], (N, 3).
        pose: the frame's pose in the world.

    Returns:
        The points in world coordinates in [m], (N, 3).
    """
    return _points(points) @ pose.mat.T + pose.pos
