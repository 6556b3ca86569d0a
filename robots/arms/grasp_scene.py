"""A fixed-base Z1, a static pedestal and one free object: a bench for grasp tests.

The Z1 here carries the reflected rotor inertia of the B1 + Z1 model
(:data:`robots.b1z1.constants.ARMATURE`), which ``arms.arm_spec("z1")`` leaves out. The
gripper needs it: the bare jaw (0.28 kg, 3e-4 kg m^2 about its hinge, about 40 g at the
pads) chatters against a squeezed object at a 2 ms step, and the object walks out.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
import pinocchio as pin

from robots import conventions as cv
from robots.arms.registry import arm_spec, load_arm
from robots.b1z1.constants import ARMATURE
from robots.b1z1.gripper import GripperParams
from robots.validation import check_choice, check_positive, check_range

#: Name of the object's body, geom and free joint.
OBJECT = "object"
#: Name of the pedestal geom.
PEDESTAL = "pedestal"
#: Site added at the Z1's ``gripperStator`` frame (fixed to ``link06``).
STATOR_SITE = "gripperStator"


@dataclass(frozen=True)
class GraspObject:
    """A rigid object to grasp.

    Attributes:
        shape: ``"box"`` (a cube of side ``size``) or ``"cylinder"`` (upright, diameter
            ``size``).
        size: cube side or cylinder diameter in [m].
        height: cylinder height in [m] (ignored for a box).
        mass: in [kg].
        friction: sliding friction coefficient (the gripper pads override it).
    """

    shape: Literal["box", "cylinder"] = "box"
    size: float = 0.05
    height: float = 0.07
    mass: float = 0.15
    friction: float = 0.9

    def __post_init__(self) -> None:
        check_choice("shape", self.shape, ("box", "cylinder"))
        check_range("size", self.size, 0.005, 0.3)
        check_range("height", self.height, 0.005, 0.3)
        check_positive("mass", self.mass)
        check_positive("friction", self.friction)

    @property
    def full_height(self) -> float:
        """Height in [m] of the object standing on its base."""
        return self.size if self.shape == "box" else self.height


@dataclass(frozen=True)
class PedestalSpec:
    """A static box the object stands on.

    The default is low and near: a fixed-base Z1 can point its gripper straight down
    only up to about 0.30 m above the ground at 0.30 m reach (``joint4``'s limit), which
    leaves room for a top-down grasp of a 5-8 cm object plus a 10 cm lift.

    Attributes:
        center_xy: centre in [m], world frame.
        height: top-face height in [m].
        half_xy: half extents in [m].
    """

    center_xy: tuple[float, float] = (0.30, 0.0)
    height: float = 0.03
    half_xy: tuple[float, float] = (0.10, 0.10)

    def __post_init__(self) -> None:
        check_range("height", self.height, 0.01, 1.0)

    @property
    def top(self) -> np.ndarray:
        """Centre of the top face in [m], world frame."""
        return np.array([*self.center_xy, self.height])


def add_pedestal(spec: mujoco.MjSpec, pedestal: PedestalSpec) -> None:
    """Add ``pedestal`` to ``spec``'s world body (a world geom, see :mod:`conventions`)."""
    half_z = 0.5 * pedestal.height
    spec.worldbody.add_geom(
        name=PEDESTAL,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[*pedestal.center_xy, half_z],
        size=[*pedestal.half_xy, half_z],
        contype=cv.WORLD_CONTYPE,
        conaffinity=cv.WORLD_CONAFFINITY,
        group=cv.GROUP_WORLD,
        rgba=[0.55, 0.45, 0.35, 1.0],
    )


def add_object(
    spec: mujoco.MjSpec,
    obj: GraspObject,
    base_xy: Sequence[float],
    yaw: float = 0.0,
    z0: float = 0.0,
) -> None:
    """Add ``obj`` on a free joint, standing upright with its base at height ``z0`` [m].

    Args:
        spec: the spec to add to.
        obj: the object.
        base_xy: position in [m] of its base centre, world frame.
        yaw: rotation about the world z axis in [rad].
        z0: height in [m] of the surface it stands on.
    """
    body = spec.worldbody.add_body(
        name=OBJECT,
        pos=[*base_xy, z0 + 0.5 * obj.full_height],
        quat=[np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)],
    )
    body.add_freejoint(name=OBJECT)
    if obj.shape == "box":
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, [0.5 * obj.size] * 3
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [0.5 * obj.size, 0.5 * obj.height, 0.0]
    body.add_geom(
        name=OBJECT,
        type=kind,
        size=size,
        mass=obj.mass,
        friction=[obj.friction, 0.005, 0.0001],
        contype=cv.WORLD_CONTYPE,
        conaffinity=cv.WORLD_CONAFFINITY,
        group=cv.GROUP_OBJECT,
        rgba=[0.8, 0.2, 0.2, 1.0],
    )


def z1_grasp_spec(
    obj: GraspObject,
    pedestal: PedestalSpec | None = None,
    *,
    object_offset_xy: Sequence[float] = (0.0, 0.0),
    object_yaw: float = 0.0,
    gripper: GripperParams | None = None,
    armature: Mapping[str, float] | None = None,
) -> mujoco.MjSpec:
    """Return a fixed-base Z1 (``arms.arm_spec("z1")``) with a pedestal and ``obj`` on it.

    Args:
        obj: the object.
        pedestal: the pedestal (default :class:`PedestalSpec`).
        object_offset_xy: object position in [m] relative to the pedestal's centre.
        object_yaw: object yaw in [rad].
        gripper: jaw-pad parameters.
        armature: reflected rotor inertia in [kg m^2] per joint name; default the B1 +
            Z1's values for the arm and gripper joints.

    Returns:
        The spec, with a site :data:`STATOR_SITE` at the ``gripperStator`` frame.
    """
    pedestal = pedestal or PedestalSpec()
    spec = arm_spec("z1", gripper)
    if armature is None:
        armature = {j: a for j, a in ARMATURE.items() if spec.joint(j) is not None}
    for name, value in armature.items():
        joint = spec.joint(name)
        if joint is None:
            raise ValueError(f"armature names unknown joint {name!r}")
        joint.armature = check_positive(f"armature[{name!r}]", value, allow_zero=True)
    if spec.site(STATOR_SITE) is None:  # newer registries already add it
        desc = load_arm("z1")
        frame = desc.model.frames[desc.model.getFrameId(STATOR_SITE, pin.FrameType.BODY)]
        spec.body(desc.body_name(frame.parentJoint)).add_site(
            name=STATOR_SITE, pos=frame.placement.translation.tolist(), group=cv.GROUP_VISUAL
        )
    add_pedestal(spec, pedestal)
    xy = np.asarray(pedestal.center_xy) + np.asarray(object_offset_xy, dtype=float)
    add_object(spec, obj, xy.tolist(), object_yaw, pedestal.height)
    return spec
