"""Observation groups as data: each group is a named list of terms, its size their sum.

The environment computes one :class:`RobotSnapshot` per env and step; each term maps it
to a flat vector. Dimensions are never written by hand: ``group_dim(TERMS)``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass
class RobotSnapshot:
    """What one env's terms read, all in the robot's base frame unless stated.

    ``object_*`` fields are simulator ground truth: only privileged terms read them.
    """

    joint_pos: np.ndarray  # (19,) [rad] / gripper [m or rad]
    joint_vel: np.ndarray  # (19,)
    ee_pos: np.ndarray  # (3,) [m]
    ee_rot: np.ndarray  # (3, 3)
    ee_target_pos: np.ndarray  # (3,) [m]
    base_lin_vel: np.ndarray  # (3,) [m/s]
    base_ang_vel: np.ndarray  # (3,) [rad/s]
    gravity: np.ndarray  # (3,) unit gravity direction in the base frame
    prev_action: np.ndarray  # (A,) normalized
    object_pos: np.ndarray  # (3,) [m]
    object_rot: np.ndarray  # (3, 3)
    time_left: np.ndarray = dataclasses.field(default_factory=lambda: np.ones(1))  # (1,)


def rot6d(mat: np.ndarray) -> np.ndarray:
    """Return the first two columns of a rotation matrix (a continuous 6-D orientation)."""
    return np.asarray(mat)[:, :2].T.reshape(6)


@dataclass(frozen=True)
class ObsTerm:
    """One observation term: a name, its size and how it is read from a snapshot."""

    name: str
    dim: int
    func: Callable[[RobotSnapshot], np.ndarray]


def proprio_terms(num_joints: int, num_actions: int, gripper_index: int) -> tuple[ObsTerm, ...]:
    """Proprioception ``o_p``: joints, EE pose, base velocities, previous action.

    Joint velocities exclude the gripper's (index ``gripper_index``).
    """
    keep = np.array([i for i in range(num_joints) if i != gripper_index])
    return (
        ObsTerm("joint_pos", num_joints, lambda s: s.joint_pos),
        ObsTerm("joint_vel", len(keep), lambda s: s.joint_vel[keep]),
        ObsTerm("ee_pos", 3, lambda s: s.ee_pos),
        ObsTerm("ee_rot6d", 6, lambda s: rot6d(s.ee_rot)),
        ObsTerm("ee_target_pos", 3, lambda s: s.ee_target_pos),
        ObsTerm("base_lin_vel", 3, lambda s: s.base_lin_vel),
        ObsTerm("base_ang_vel", 3, lambda s: s.base_ang_vel),
        ObsTerm("gravity", 3, lambda s: s.gravity),
        ObsTerm("prev_action", num_actions, lambda s: s.prev_action),
    )


PRIVILEGED_TERMS: tuple[ObsTerm, ...] = (
    ObsTerm("object_pos", 3, lambda s: s.object_pos),
    ObsTerm("object_rot6d", 6, lambda s: rot6d(s.object_rot)),
)
"""Privileged state ``s_p``: the object's pose in the robot frame (teacher and critic)."""


def group_dim(terms: tuple[ObsTerm, ...]) -> int:
    """Size of a group: the sum of its terms' sizes."""
    return sum(t.dim for t in terms)


def fill(terms: tuple[ObsTerm, ...], snapshot: RobotSnapshot, out: np.ndarray) -> None:
    """Write the terms of ``snapshot`` into ``out`` (one row) in order, checking sizes."""
    i = 0
    for t in terms:
        v = t.func(snapshot)
        # a flat array of the right size is written as is (the slice assignment casts it
        # to ``out``'s dtype, as np.asarray(v, out.dtype) would); anything else is checked
        if not (isinstance(v, np.ndarray) and v.shape == (t.dim,)):
            v = np.asarray(v, dtype=out.dtype).reshape(-1)
            if v.size != t.dim:
                raise ValueError(f"observation term {t.name!r} has size {v.size}, expected {t.dim}")
        out[i : i + t.dim] = v
        i += t.dim
