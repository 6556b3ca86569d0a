"""The learned low level's observation and action layout, from named term lists.

One policy tick (50 Hz) sees :func:`observation_terms`, in this order:

============== ==== ===========================================================
term           dim  meaning
============== ==== ===========================================================
base_lin_vel   3    base linear velocity, base frame [m/s]
base_ang_vel   3    base angular velocity, base frame [rad/s]
gravity        3    unit gravity direction in the base frame
joint_pos      18   legs + arm angles minus the default pose [rad]
joint_vel      18   legs + arm velocities x :data:`JOINT_VEL_SCALE` [rad/s]
last_action    A    the previous normalized action
command        2    forward velocity [m/s] and yaw rate [rad/s]
base_ref_error 3    the QP's base pose reference minus the base: heading-frame dx, dy
                    [m], dyaw [rad] (:class:`hlc.locomotion.base_tracker.BaseTracker`)
ee_target      9    EE target in the base frame: position [m], rotation columns 1-2
clock          17   :func:`hlc.locomotion.gait_clock.clock_features`
ee_error       6    ``full`` only: EE target minus EE pose in the base frame, position
                    [m] and rotation vector [rad] (the arm's tracking error)
============== ==== ===========================================================

Actions (``A`` = :func:`action_dim`) are joint position targets relative to the default
pose in units of :data:`ACTION_SCALE`: the 12 legs for the ``legs`` variant (the arm then
follows wbc_qp's differential IK), legs then the 6 arm joints for ``full``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from hlc.locomotion.base_tracker import BASE_REF_DIM
from hlc.locomotion.gait_clock import CLOCK_DIM

Variant = Literal["legs", "full"]
#: The two policy variants: RL legs with the arm on wbc_qp's IK, or legs and arm by RL.
VARIANTS: tuple[str, ...] = ("legs", "full")
#: Joint target offset in [rad] per unit of normalized action.
ACTION_SCALE = 0.5
#: Largest normalized action magnitude (targets at most 2 rad from the default pose).
ACTION_CLIP = 4.0
#: Joint velocity scale in the observation.
JOINT_VEL_SCALE = 0.05


def check_variant(variant: str) -> str:
    """Return ``variant`` or raise ``ValueError`` naming the allowed values."""
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {list(VARIANTS)}; got {variant!r}")
    return variant


def action_dim(variant: str) -> int:
    """Return the action size of ``variant``: 12 (legs) or 18 (legs and arm)."""
    return 12 if check_variant(variant) == "legs" else 18


def observation_terms(variant: str) -> tuple[tuple[str, int], ...]:
    """Return the ordered ``(name, dim)`` observation terms of ``variant``."""
    terms = (
        ("base_lin_vel", 3),
        ("base_ang_vel", 3),
        ("gravity", 3),
        ("joint_pos", 18),
        ("joint_vel", 18),
        ("last_action", action_dim(variant)),
        ("command", 2),
        ("base_ref_error", BASE_REF_DIM),
        ("ee_target", 9),
        ("clock", CLOCK_DIM),
    )
    return terms + (("ee_error", 6),) if variant == "full" else terms


def observation_dim(variant: str) -> int:
    """Return the observation size of ``variant`` (sum of its terms)."""
    return sum(d for _, d in observation_terms(variant))


def build_observation(
    variant: str,
    base_rot: np.ndarray,
    lin_vel: np.ndarray,
    ang_vel: np.ndarray,
    joint_pos: np.ndarray,
    joint_vel: np.ndarray,
    last_action: np.ndarray,
    command: tuple[float, float],
    base_ref_error: np.ndarray,
    ee_target_base: tuple[np.ndarray, np.ndarray],
    clock: np.ndarray,
    ee_error: np.ndarray | None = None,
) -> np.ndarray:
    """Assemble one observation in :func:`observation_terms` order.

    Args:
        variant: ``"legs"`` or ``"full"``.
        base_rot: (3, 3) base rotation in the world.
        lin_vel: (3,) base linear velocity in the base frame.
        ang_vel: (3,) base angular velocity in the base frame.
        joint_pos: (18,) joint angles minus the default pose.
        joint_vel: (18,) joint velocities (scaled here).
        last_action: previous normalized action.
        command: ``(v_x, yaw_rate)``.
        base_ref_error: (3,) base reference minus the base (heading frame), dyaw.
        ee_target_base: EE target position (3,) and rotation (3, 3) in the base frame.
        clock: (CLOCK_DIM,) clock features.
        ee_error: (6,) EE tracking error (``full`` only).
    """
    pos, rot = ee_target_base
    parts = (
        lin_vel,
        ang_vel,
        -base_rot[2],  # world -z in the base frame: R^T @ (0, 0, -1)
        joint_pos,
        joint_vel * JOINT_VEL_SCALE,
        last_action,
        command,
        base_ref_error,
        pos,
        rot[:, 0],
        rot[:, 1],
        clock,
    )
    if variant == "full":
        if ee_error is None:
            raise ValueError("the 'full' layout needs ee_error (6,)")
        parts = (*parts, ee_error)
    out = np.concatenate([np.asarray(p, dtype=float).reshape(-1) for p in parts])
    if out.shape != (observation_dim(variant),):
        raise ValueError(
            f"observation has {out.size} values; the {variant!r} layout has "
            f"{observation_dim(variant)}: {observation_terms(variant)}"
        )
    return out
