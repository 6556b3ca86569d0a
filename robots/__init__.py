"""Robot models and scenes: one URDF into Pinocchio and MuJoCo, terrains, objects, sensors."""

from robots.bridge import StateBridge
from robots.urdf import RobotDescription, build_mjspec, load_urdf

__all__ = ["RobotDescription", "StateBridge", "build_mjspec", "load_urdf"]
