"""Unitree B1 quadruped with the Z1 arm: constants, Pinocchio and MuJoCo models."""

from robots.b1z1 import constants
from robots.b1z1.constants import (
    ACTUATED_JOINTS,
    ARM_JOINTS,
    BASE_FRAME,
    CAMERAS,
    EE_FRAME,
    FOOT_FRAMES,
    GRIPPER_JOINTS,
    LEG_JOINTS,
)
from robots.b1z1.gripper import GripperParams
from robots.b1z1.model import (
    Scene,
    build_scene,
    foot_geom_ids,
    load_description,
    load_mujoco,
    load_pinocchio,
    robot_spec,
    stand_configuration,
)

__all__ = [
    "ACTUATED_JOINTS",
    "ARM_JOINTS",
    "BASE_FRAME",
    "CAMERAS",
    "EE_FRAME",
    "FOOT_FRAMES",
    "GRIPPER_JOINTS",
    "GripperParams",
    "LEG_JOINTS",
    "Scene",
    "build_scene",
    "constants",
    "foot_geom_ids",
    "load_description",
    "load_mujoco",
    "load_pinocchio",
    "robot_spec",
    "stand_configuration",
]
