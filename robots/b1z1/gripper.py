"""Collision primitives of the Z1 gripper (replacing its 40k-triangle meshes).

The Z1 gripper is a fixed lower jaw on ``gripperStator`` and an upper jaw on
``gripperMover`` that *rotates* about ``jointGripper`` (axis y, 0.049 m ahead of the
stator frame; 0 = closed, negative = open). Coordinates below are in the stator frame S
(x along the fingers, z from the lower jaw towards the upper jaw) or the mover frame M
(S rotated about the hinge by ``q``).

Why a naive rotating jaw loses objects: two flat pads that meet when closed hold a 5 cm
object at q = -0.5 rad, i.e. in a 29 deg wedge opening towards the tips. The squeeze
itself then pushes the object out of the mouth, the tilted jaw touches a box only along
its tip edge (so the box rocks), and the tangential load this puts on the contacts makes
MuJoCo's soft friction creep. On the grasp bench (``tests/robots/test_gripper_grasp.py``)
such jaws let 4-6 cm cubes and cylinders slide 14-35 mm in 3 s of lift and hold, and
drop a 6 cm cylinder.

The design here (same bench, objects misplaced by up to 5 mm: 3-6 cm cubes and
cylinders move less than 3 mm in the hand, typically 0.1-0.5 mm; 7 cm ones, which meet
a 13 deg wedge opening towards the tips, up to 5 mm):

- **Pads parallel at the grasp.** The lower pad is flat (face at z = -0.009 m, x from the
  palm front 0.087 m to the tip 0.150 m). The upper pad is a plate tilted in M so that
  its face is parallel to the lower pad when the jaws are ``parallel_gap`` apart
  (default 6 cm, at ``q = parallel_angle()`` = -0.62 rad); it is carried by the jaw's
  root block, raised to meet it. At ``q = 0`` its tip edge lies on the lower pad's
  plane (the jaws still touch when closed) and the pads form a V opening *towards the
  palm*. Objects of 4-6 cm therefore meet pads within 13 deg of parallel, and the
  residual wedge pushes them *into* the hand, never out of it; flat faces meet flat
  faces (a box gets four contacts per pad, an upright cylinder a two-contact line), so
  nothing pivots about the squeeze axis. Use :func:`closing_angle` and :func:`jaw_gap`
  to relate jaw angle and object width. No lip at the tips: on a table the tips cannot
  reach under the object, and the V already keeps it from sliding out.
- **Pad contacts.** ``priority=1`` makes the pads' parameters win over the object's:
  sliding friction 1.5, ``condim=6`` (torsional 0.02 m and rolling 0.002 m friction
  against spin about the squeeze axis), ``solref=(0.004, 1)`` (the stiffest time constant
  MuJoCo accepts at a 2 ms step) and ``solimp=(0.995, 0.999, 0.001, 0.5, 2)``. The
  impedance matters most: MuJoCo's friction has no position term, so a held object
  creeps at a speed proportional to its tangential load times ``(1 - d) / d``. Grasp
  contacts are shallow (< 1 mm), where ``d`` is ``dmin``; the usual ``dmin = 0.95``
  lets a 6 cm cylinder creep 2 mm/s, ``dmin = 0.995`` ten times less.
- **Bounded squeeze.** Close with a torque-capped PD, :data:`SQUEEZE_TORQUE` = 6 N m
  (3-12 N m work as well): the contacts sit 0.04-0.09 m from the hinge, so the pads
  squeeze with 65-150 N, far above what a 0.1-0.2 kg object needs yet gentle enough
  that the closing jaw does not knock it away. Approach with the lower pad a few
  millimetres from the object and let the upper jaw push it over; grasp as deep as the
  table allows.
- **Jaw inertia.** The bare jaw (0.28 kg, 3e-4 kg m^2 about its hinge) chatters against
  a squeezed object at a 2 ms step and the object walks out, whatever the pads. The
  jaw needs the gearbox's reflected inertia, ``armature`` >= 0.001 kg m^2 on
  ``jointGripper``: the B1 + Z1 model has 0.005 (``constants.ARMATURE``), and
  ``robots.arms.grasp_scene`` adds it to the fixed-base Z1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from robots import conventions as cv
from robots.validation import check_range

#: Hinge of ``jointGripper`` in the stator frame, x in [m] (the URDF joint origin).
HINGE_X = 0.049
#: Height in [m] (stator z) of the lower pad's contact face.
LOWER_PAD_Z = -0.009
#: Stator x in [m] of the palm front and of the jaw tips.
PALM_FRONT_X = 0.087
TIP_X = 0.150
#: Recommended torque cap in [N m] of the gripper's closing PD (the motor allows 30).
SQUEEZE_TORQUE = 6.0

_PAD_HALF_WIDTH = 0.030  # [m] half width (y) of both pads
_UPPER_PAD_ROOT_X = 0.037  # [m] mover x where the upper pad's face meets the jaw body
_UPPER_PAD_THICKNESS = 0.010  # [m]


@dataclass(frozen=True)
class GripperParams:
    """Geometry and contact parameters of the jaw pads."""

    #: Jaw gap in [m] at which the two pad faces are parallel (design object width).
    parallel_gap: float = 0.060
    #: Sliding, torsional [m] and rolling [m] friction of the pads.
    pad_friction: tuple[float, float, float] = (1.5, 0.02, 0.002)
    #: MuJoCo contact dimensionality of the pads (6: sliding, torsional, rolling).
    pad_condim: int = 6
    #: MuJoCo solref (time constant [s], damping ratio) of pad contacts.
    pad_solref: tuple[float, float] = (0.004, 1.0)
    #: MuJoCo solimp (dmin, dmax, width [m], midpoint, power) of pad contacts.
    pad_solimp: tuple[float, float, float, float, float] = (0.995, 0.999, 0.001, 0.5, 2.0)

    def __post_init__(self) -> None:
        check_range("parallel_gap", self.parallel_gap, 0.02, 0.08)


def _tip_in_mover() -> np.ndarray:
    """Upper pad tip edge (x, z) in the mover frame: on the lower pad's plane at q = 0."""
    return np.array([TIP_X - HINGE_X, LOWER_PAD_Z])


def _upper_face_in_mover(params: GripperParams) -> tuple[np.ndarray, float]:
    """Tip and root (x, z) of the upper pad's face in the mover frame, and its tilt [rad].

    The face runs from the tip edge back to mover x = ``_UPPER_PAD_ROOT_X``, rising
    towards the palm at the tilt that makes it parallel to the lower pad at
    :func:`parallel_angle`.
    """
    tilt = -parallel_angle(params)
    tip = _tip_in_mover()
    root = np.array([_UPPER_PAD_ROOT_X, tip[1] + (tip[0] - _UPPER_PAD_ROOT_X) * math.tan(tilt)])
    return np.stack([tip, root]), tilt


def parallel_angle(params: GripperParams | None = None) -> float:
    """Return the ``jointGripper`` angle in [rad] at which the pad faces are parallel."""
    p = params or GripperParams()
    a, b = _tip_in_mover()
    # opening by phi lifts the tip to z = a sin(phi) + b cos(phi); the gap is z - LOWER_PAD_Z
    phi = math.asin((p.parallel_gap + LOWER_PAD_Z) / math.hypot(a, b)) - math.atan2(b, a)
    return -phi


def _upper_face(q: float, params: GripperParams) -> np.ndarray:
    """Tip and root (x, z) of the upper pad's face in the stator frame at ``q``."""
    face, _ = _upper_face_in_mover(params)
    c, s = math.cos(q), math.sin(q)
    rot = np.array([[c, s], [-s, c]])  # rotation about y by q, acting on (x, z)
    return np.array([HINGE_X, 0.0]) + face @ rot.T


def jaw_gap(q: float, params: GripperParams | None = None) -> float:
    """Return the gap in [m] between the pad faces at ``jointGripper = q`` [rad].

    The gap is measured normal to the lower pad, at the narrowest point of the upper
    pad's face ahead of the palm (its tip when ``q`` is above :func:`parallel_angle`,
    its back end or the palm front below); inf once the whole face is behind the palm.
    """
    (tip_x, tip_z), (back_x, back_z) = _upper_face(q, params or GripperParams())
    if tip_x <= PALM_FRONT_X:
        return math.inf
    if back_x < PALM_FRONT_X:  # only the part of the face ahead of the palm matters
        back_z += (tip_z - back_z) * (PALM_FRONT_X - back_x) / (tip_x - back_x)
    return float(min(tip_z, back_z) - LOWER_PAD_Z)


def closing_angle(width: float, params: GripperParams | None = None) -> float:
    """Return the ``jointGripper`` angle in [rad] at which the pads touch an object.

    Args:
        width: object thickness in [m] between the pads, in [0, 0.09].
        params: pad parameters.
    """
    width = check_range("width", width, 0.0, 0.09)
    lo, hi = -1.5707, 0.0  # jaw_gap decreases monotonically from lo to hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if jaw_gap(mid, params) > width else (lo, mid)
    return 0.5 * (lo + hi)


def _box(body: mujoco.MjsBody, name: str, center, half, offset, quat=None, **kw) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=(np.asarray(center, dtype=float) + offset).tolist(),
        quat=[1.0, 0.0, 0.0, 0.0] if quat is None else list(quat),
        size=list(half),
        contype=cv.ROBOT_CONTYPE,
        conaffinity=cv.ROBOT_CONAFFINITY,
        group=cv.GROUP_ROBOT,
        density=0.0,
        **kw,
    )


def add_gripper_geoms(
    stator_body: mujoco.MjsBody,
    stator_offset: np.ndarray,
    mover_body: mujoco.MjsBody,
    params: GripperParams | None = None,
) -> None:
    """Add the palm and jaw primitives.

    Args:
        stator_body: the MuJoCo body carrying the ``gripperStator`` frame (``link06``).
        stator_offset: position in [m] of the ``gripperStator`` frame in that body (its
            rotation is the identity in the Z1 URDF).
        mover_body: the MuJoCo body moved by ``jointGripper`` (its frame is the hinge).
        params: pad geometry and contact parameters.
    """
    p = params or GripperParams()
    pad = dict(
        friction=list(p.pad_friction),
        condim=p.pad_condim,
        solref=list(p.pad_solref),
        solimp=list(p.pad_solimp),
        priority=1,
    )
    off = np.asarray(stator_offset, dtype=float)
    zero = np.zeros(3)
    w = _PAD_HALF_WIDTH
    _box(stator_body, "gripper_palm", (0.040, 0.0, 0.0), (0.047, 0.038, 0.032), off)
    lower_half = (0.5 * (TIP_X - PALM_FRONT_X), w, 0.013)
    lower_center = (0.5 * (TIP_X + PALM_FRONT_X), 0.0, LOWER_PAD_Z - lower_half[2])
    _box(stator_body, "gripper_lower_jaw", lower_center, lower_half, off, **pad)
    (tip, root), tilt = _upper_face_in_mover(p)
    # Jaw body: the STL's root block, raised to carry the pad's root.
    top = max(0.024, root[1] + 0.002)
    x0, x1 = -0.015, _UPPER_PAD_ROOT_X + 0.002
    body_half = (0.5 * (x1 - x0), 0.036, 0.5 * top)
    _box(mover_body, "gripper_mover_body", (0.5 * (x0 + x1), 0.0, 0.5 * top), body_half, zero)
    # Upper pad: a plate whose lower face runs from the tip edge to the root.
    length = float(np.linalg.norm(tip - root))
    normal = np.array([math.sin(tilt), 0.0, math.cos(tilt)])  # into the pad, in M
    mid = 0.5 * (tip + root)
    center = np.array([mid[0], 0.0, mid[1]]) + 0.5 * _UPPER_PAD_THICKNESS * normal
    half = (0.5 * length, w, 0.5 * _UPPER_PAD_THICKNESS)
    quat = (math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0)  # about y: box z -> normal
    _box(mover_body, "gripper_upper_jaw", center, half, zero, quat, **pad)
