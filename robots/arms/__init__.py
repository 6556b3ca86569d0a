"""Fixed-base arms from example-robot-data, for ``wbc_qp`` used standalone.

Each arm loads into Pinocchio and MuJoCo from one URDF through :mod:`robots.urdf`, with
the same :class:`robots.bridge.StateBridge`. Any other URDF loads the same way with
:func:`robots.urdf.load_urdf` and :func:`robots.urdf.build_mjspec`.
"""

from robots.arms.registry import (
    ARMS,
    ArmInfo,
    arm_info,
    arm_spec,
    load_arm,
    load_mujoco,
    load_pinocchio,
    ready_configuration,
)

__all__ = [
    "ARMS",
    "ArmInfo",
    "arm_info",
    "arm_spec",
    "load_arm",
    "load_mujoco",
    "load_pinocchio",
    "ready_configuration",
]
