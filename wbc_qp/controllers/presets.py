"""Ready configurations for robots we test on (names only: no robot package imported)."""

from __future__ import annotations

from wbc_qp.controllers.legged_config import LeggedManipulatorConfig


def b1z1_config(**overrides) -> LeggedManipulatorConfig:
    """Return the Unitree B1 + Z1 configuration (example-robot-data's ``b1-z1.urdf``).

    Gains and weights follow a trot prototype that walked this robot in MuJoCo at
    500 Hz (trot period 0.5 s, duty 0.6, swing apex 0.08 m); keyword arguments override any field.
    """
    legs = ("FL", "FR", "RL", "RR")
    cfg = dict(
        base_frame="trunk",
        feet={leg: f"{leg}_foot" for leg in legs},
        ee_frame="gripperStator",
        arm_joints=("joint1", "joint2", "joint3", "joint4", "joint5", "joint6"),
        gripper_joints=("jointGripper",),
        arm_posture=(0.0, 1.2, -1.2, 0.0, 0.0, 0.0),
        gripper_open=(-1.2,),
        gripper_closed=(0.0,),
        trot_pairs=(("FL", "RR"), ("FR", "RL")),
        knee_frames=tuple(f"{leg}_calf" for leg in legs),
        hip_frames=tuple(f"{leg}_thigh" for leg in legs),
        arm_base_frame="link01",
        foot_radius=0.04,
        base_height=0.50,
    )
    cfg.update(overrides)
    return LeggedManipulatorConfig(**cfg)
