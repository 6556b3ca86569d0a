"""Registry of the fixed-base arms: URDF, end-effector frame, ready pose."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from robots import conventions as cv
from robots.b1z1.constants import ARM_JOINTS, ARMATURE, GRIPPER_JOINT
from robots.b1z1.gripper import GripperParams, add_gripper_geoms
from robots.paths import robot_file, share_dir
from robots.urdf import RobotDescription, build_mjspec, load_urdf
from robots.validation import check_choice

Z1_ARMATURE = {j: ARMATURE[j] for j in ARM_JOINTS + (GRIPPER_JOINT,)}


@dataclass(frozen=True)
class ArmInfo:
    """What a controller needs to know about an arm.

    Attributes:
        name: registry key.
        urdf: path below example-robot-data's ``robots/``.
        ee_frame: end-effector frame name.
        ready: a ready configuration in [rad] / [m], Pinocchio order.
        skip_geoms: URDF collision geometry replaced by primitives (or dropped).
        armature: reflected rotor inertia in [kg m^2] per joint, in both engines.
    """

    name: str
    urdf: str
    ee_frame: str
    ready: tuple[float, ...]
    skip_geoms: tuple[str, ...] = ()
    armature: tuple[tuple[str, float], ...] = ()


ARMS: dict[str, ArmInfo] = {
    "z1": ArmInfo(
        "z1",
        "z1_description/urdf/z1.urdf",
        "gripperStator",  # fixed to link06: arm tasks must not see the jaw move
        (0.0, 1.0, -1.2, 0.2, 0.0, 0.0, 0.0),
        ("gripperStator_0", "gripperMover_0"),
        # the same rotor inertia as on the B1 + Z1; a bare jaw (3e-4 kg m^2 about its
        # hinge) chatters against a squeezed object at a 2 ms step
        tuple((j, a) for j, a in Z1_ARMATURE.items()),
    ),
    "panda": ArmInfo(
        "panda",
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785, 0.02, 0.02),
    ),
    "ur5": ArmInfo(
        "ur5",
        "ur_description/urdf/ur5_joint_limited_robot.urdf",
        "tool0",
        (0.0, -1.57, 1.57, -1.57, -1.57, 0.0),
    ),
}


def arm_info(name: str) -> ArmInfo:
    """Return the registry entry of arm ``name``."""
    return ARMS[check_choice("robot", name, tuple(ARMS))]


def load_arm(name: str) -> RobotDescription:
    """Parse arm ``name``'s URDF (Pinocchio model plus collision geometry)."""
    info = arm_info(name)
    return load_urdf(
        robot_file(info.urdf),
        floating_base=False,
        package_dirs=[share_dir()],
        armature=dict(info.armature),
    )


def load_pinocchio(name: str) -> pin.Model:
    """Return the Pinocchio model of arm ``name`` (fixed base)."""
    return load_arm(name).model


def arm_spec(name: str, gripper: GripperParams | None = None, floor: bool = True) -> mujoco.MjSpec:
    """Return the MjSpec of arm ``name`` on a fixed base (plus a floor and a light).

    The end-effector frame becomes a site of the same name. The Z1 gets the same jaw
    primitives as on the B1.
    """
    info = arm_info(name)
    desc = load_arm(name)
    sites = (info.ee_frame,) + (("gripperMover",) if name == "z1" else ())
    spec = build_mjspec(desc, skip_geoms=info.skip_geoms, site_frames=sites)
    if name == "z1":
        model = desc.model
        stator = model.frames[model.getFrameId("gripperStator", pin.FrameType.BODY)]
        add_gripper_geoms(
            spec.body(desc.body_name(stator.parentJoint)),
            stator.placement.translation,
            spec.body("gripperMover"),
            gripper,
        )
    if floor:
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[3, 3, 0.1],
            pos=[0, 0, -0.001],
            contype=cv.WORLD_CONTYPE,
            conaffinity=cv.WORLD_CONAFFINITY,
            group=cv.GROUP_WORLD,
        )
        spec.worldbody.add_light(pos=[0, 0, 3], dir=[0, 0, -1])
    return spec


def load_mujoco(name: str) -> mujoco.MjModel:
    """Return the compiled MuJoCo model of arm ``name``."""
    return arm_spec(name).compile()


def ready_configuration(name: str) -> np.ndarray:
    """Return arm ``name``'s ready configuration as a Pinocchio ``q``."""
    return np.array(arm_info(name).ready, dtype=float)
