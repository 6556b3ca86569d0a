"""Names and numbers of the Unitree B1 quadruped with the Z1 arm (example-robot-data 6)."""

from __future__ import annotations

URDF = "b1_description/urdf/b1-z1.urdf"
SRDF = "b1_description/srdf/b1-z1.srdf"

ROOT_JOINT = "root_joint"
#: The base frame (its origin is the free flyer's; ``base`` is the massless URDF root).
BASE_FRAME = "trunk"
BASE_BODY = "base"  # MuJoCo body moved by the free joint
IMU_FRAME = "imu_link"
LEGS = ("FL", "FR", "RL", "RR")
FOOT_FRAMES = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
FOOT_RADIUS = 0.04  # [m] the URDF foot spheres
#: End-effector frame: after ``jointGripper``, so it moves with the jaw.
EE_FRAME = "gripperMover"
#: Frame fixed to the last arm link; use it for arm tasks that must not see the jaw move.
GRIPPER_STATOR_FRAME = "gripperStator"

LEG_JOINTS = tuple(f"{leg}_{part}_joint" for leg in LEGS for part in ("hip", "thigh", "calf"))
ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
GRIPPER_JOINT = "jointGripper"
GRIPPER_JOINTS = (GRIPPER_JOINT,)
ACTUATED_JOINTS = LEG_JOINTS + ARM_JOINTS + GRIPPER_JOINTS  # 19

#: Gripper joint positions in [rad]: 0 is closed (jaws touch), -1.5707 fully open.
GRIPPER_CLOSED = 0.0
GRIPPER_OPEN = -1.2

#: SRDF group state used as the ready configuration.
STAND_STATE = "standing_with_arm_home"
#: Base height in [m] at the stand pose with the foot spheres on the ground (z = 0).
STAND_BASE_HEIGHT = 0.5277

#: Reflected rotor inertia in [kg m^2] added to both engines' mass matrices. The URDF
#: models the B1 rotors as rigid links on the parent (their own spin, not the geared
#: reflected inertia); these are estimates that also keep a 2 ms step well conditioned.
ARMATURE = {**{j: 0.02 for j in LEG_JOINTS}, **{j: 0.01 for j in ARM_JOINTS}, GRIPPER_JOINT: 0.005}
#: Viscous damping in [N m s/rad] and dry friction in [N m] simulated by MuJoCo. The legs
#: take none (the URDF's zeros); the arm keeps the URDF's ``<dynamics>`` (damping 1-2,
#: friction 1-2 N m), which Pinocchio's rigid-body terms do not include: controllers read
#: them from ``model.damping`` / ``model.friction`` if they compensate them.
LEG_DAMPING = 0.0
LEG_FRICTIONLOSS = 0.0

# Depth-camera sites (MuJoCo camera convention: looks along the site's -z, +y up).
FRONT_CAMERA = "front_camera"
WRIST_CAMERA = "wrist_camera"
CAMERAS = (FRONT_CAMERA, WRIST_CAMERA)

# Sensors.
IMU_GYRO = "imu_gyro"
IMU_ACC = "imu_acc"
IMU_QUAT = "imu_quat"
FOOT_TOUCH = tuple(f"{leg}_touch" for leg in LEGS)

STAND_KEY = "stand"
