"""The B1 + Z1 as a kinematically driven robot: base on six joints, stiff joint servos.

The scene variant of the ``kinematic`` low level (``hlc.lowlevel.kinematic``): the same
terrain, table and object as :func:`robots.b1z1.model.build_scene` with the same
arguments, but

- the base's free joint is replaced by six joints on the ``base`` body, in this order:
  slides along world x, y, z, then hinges yaw (z), pitch (y), roll (x), so the base
  rotation is ``Rz(yaw) Ry(pitch) Rx(roll)`` (:data:`BASE_JOINTS`);
- every base, leg and arm joint has a stiff, force-limited *ramp servo*: a MuJoCo
  integrator actuator whose activation is the position target and ``ctrl`` its
  velocity [rad/s] or [m/s] (``force = kp (act - q) - kv qdot``); a controller that sets
  ``act`` at the start of an interval and ``ctrl`` to the interval's target velocity
  gets linearly interpolated targets inside ``mj_step(model, data, n)``. Gains put
  every joint at the natural frequency ``omega = servo_bandwidth / timestep``
  (critically damped) on the diagonal of the mass matrix at the stand pose; forces are
  capped at the URDF effort limits (legs, arm) and :data:`BASE_FORCE_LIMITS`;
- every robot body is gravity-compensated (``gravcomp = 1``): no sag under the servos;
- the gripper keeps a torque-capped servo (cap :data:`robots.b1z1.gripper.SQUEEZE_TORQUE`)
  whose target ramps at :data:`GRIPPER_SPEED` between open and closed (``ctrl`` is
  +-speed, the activation clamped to ``[GRIPPER_OPEN, GRIPPER_CLOSED]``), as on the
  grasp bench (``tests/robots/test_gripper_grasp.py``);
- leg and arm joint damping and friction are removed (ideal joints; the gripper keeps
  the URDF's), and so are their limit constraints (the IK keeps them in range; the
  ranges stay in the model);
- the trunk and legs collide with the table and the object but not with the terrain
  (the feet are placed kinematically); the arm and gripper collide with everything.

Gripper-object contact stays physically simulated.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from robots import conventions as cv
from robots.b1z1 import constants as c
from robots.b1z1.gripper import SQUEEZE_TORQUE, GripperParams
from robots.b1z1.model import (
    Scene,
    add_scene_content,
    check_scene_args,
    load_pinocchio,
    robot_spec,
    stand_configuration,
)
from robots.bridge import StateBridge
from robots.paths import robot_file, share_dir
from robots.urdf import load_urdf
from robots.validation import check_finite, check_range

#: Base joints (name, type, axis) in kinematic order: x, y, z slides, yaw, pitch, roll.
BASE_JOINTS = (
    ("base_x", mujoco.mjtJoint.mjJNT_SLIDE, (1.0, 0.0, 0.0)),
    ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 1.0, 0.0)),
    ("base_z", mujoco.mjtJoint.mjJNT_SLIDE, (0.0, 0.0, 1.0)),
    ("base_yaw", mujoco.mjtJoint.mjJNT_HINGE, (0.0, 0.0, 1.0)),
    ("base_pitch", mujoco.mjtJoint.mjJNT_HINGE, (0.0, 1.0, 0.0)),
    ("base_roll", mujoco.mjtJoint.mjJNT_HINGE, (1.0, 0.0, 0.0)),
)
BASE_JOINT_NAMES = tuple(j[0] for j in BASE_JOINTS)
#: Joints with a ramp servo, in actuator order: base, legs, arm.
SERVO_JOINTS = BASE_JOINT_NAMES + c.LEG_JOINTS + c.ARM_JOINTS
#: Gripper target speed in [rad/s] (the grasp bench's closing speed).
GRIPPER_SPEED = 3.0
#: Gripper servo stiffness [N m/rad] and damping [N m s/rad] (torque capped).
GRIPPER_KP, GRIPPER_KV = 20.0, 0.5
#: Default physics step in [s] of the kinematic scene.
TIMESTEP = 0.005
#: Force limits of the base servos, [N] (x, y, z) and [N m] (yaw, pitch, roll): about
#: what the B1's feet could push with, so a table or an object stops the base rather
#: than being driven through. Leg and arm servos are capped at the URDF effort limits.
BASE_FORCE_LIMITS = (400.0, 400.0, 1000.0, 200.0, 200.0, 200.0)


@functools.cache
def _fixed_base_pinocchio():
    """Pinocchio model of the limbs only (the scene's bridge: no free flyer here)."""
    return load_urdf(
        robot_file(c.URDF),
        floating_base=False,
        package_dirs=[share_dir()],
        load_collision=False,
        armature=c.ARMATURE,
    ).model


def _ramp_servo(act: mujoco.MjsActuator, joint: str) -> None:
    act.name = joint
    act.target = joint
    act.trntype = mujoco.mjtTrn.mjTRN_JOINT
    act.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
    act.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _set_gains(act: mujoco.MjsActuator, kp: float, kv: float) -> None:
    gain = np.zeros(10)
    gain[0] = kp
    bias = np.zeros(10)
    bias[1], bias[2] = -kp, -kv
    act.gainprm = gain.tolist()
    act.biasprm = bias.tolist()


def _kinematic_robot(spec: mujoco.MjSpec, base_force_limits: tuple[float, ...]) -> None:
    """Turn the free-base torque-driven robot in ``spec`` into the servo-driven one."""
    base = spec.body(c.BASE_BODY)
    spec.delete(base.first_joint())  # the free joint
    for name, jtype, axis in BASE_JOINTS:
        j = base.add_joint(name=name, type=jtype, axis=list(axis))
        j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
        j.armature = 0.0
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for j in spec.joints:
        if j.name in c.LEG_JOINTS or j.name in c.ARM_JOINTS:
            j.damping = [0.0, 0.0, 0.0]
            j.frictionloss = 0.0
            # the IK keeps the joints inside their ranges; a limit constraint resting
            # active (the arm's home pose sits on two) would cost a solver pass per step
            j.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    # Actuators: the motors become ramp servos; the base gets its own.
    motors = {a.name: a for a in spec.actuators}
    limits = dict(zip(BASE_JOINT_NAMES, base_force_limits, strict=True))
    for name in SERVO_JOINTS:
        act = motors.pop(name, None)
        if act is not None:
            limits[name] = float(act.ctrlrange[1])  # the motor's effort limit
        else:
            act = spec.add_actuator()
        _ramp_servo(act, name)
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-limits[name], limits[name]]
    grip = motors.pop(c.GRIPPER_JOINT)
    _ramp_servo(grip, c.GRIPPER_JOINT)
    grip.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
    grip.actrange = [c.GRIPPER_OPEN, c.GRIPPER_CLOSED]
    grip.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    grip.forcerange = [-SQUEEZE_TORQUE, SQUEEZE_TORQUE]
    _set_gains(grip, GRIPPER_KP, GRIPPER_KV)
    if motors:
        raise ValueError(f"unexpected actuators in the robot spec: {sorted(motors)}")
    # Trunk and legs: no contact with the terrain (the terrain is re-flagged below).
    for geom in spec.geoms:
        if geom.contype == cv.ROBOT_CONTYPE and (
            geom.name == "trunk_0" or geom.name.split("_")[0] in c.LEGS
        ):
            geom.conaffinity = 0


def stand_qpos(model: mujoco.MjModel, base_xyz_ypr=(0.0, 0.0, c.STAND_BASE_HEIGHT, 0, 0, 0)):
    """Return ``qpos`` of the kinematic model at the stand pose and base pose given.

    Args:
        model: a kinematic scene's model.
        base_xyz_ypr: base position [m] and yaw, pitch, roll [rad].
    """
    qpos = model.qpos0.copy()
    pin_model = load_pinocchio()
    q = stand_configuration(pin_model)
    for name, value in zip(BASE_JOINT_NAMES, base_xyz_ypr, strict=True):
        qpos[model.joint(name).qposadr[0]] = value
    for name in c.ACTUATED_JOINTS:
        qpos[model.joint(name).qposadr[0]] = q[pin_model.joints[pin_model.getJointId(name)].idx_q]
    return qpos


def build_kinematic_scene(
    terrain: str = "plane",
    table_height: float = 0.3,
    object_category: str | None = "cuboidal",
    seed: int = 0,
    *,
    terrain_amplitude: float = 0.03,
    table_xy: tuple[float, float] = (1.0, 0.0),
    timestep: float = TIMESTEP,
    gripper: GripperParams | None = None,
    servo_bandwidth: float = 0.4,
    base_force_limits: tuple[float, ...] = BASE_FORCE_LIMITS,
) -> Scene:
    """Build the kinematic B1 + Z1 scene (arguments as :func:`robots.b1z1.build_scene`).

    Args:
        terrain: one of ``robots.scene.TERRAINS``.
        table_height: table-top height in [m], in [0, 0.6] (0: object on the ground).
        object_category: one of ``robots.scene.OBJECT_CATEGORIES``, or None.
        seed: seeds the scene content (the same as ``build_scene``'s for one seed).
        terrain_amplitude: peak-to-peak roughness of rough terrain in [m].
        table_xy: table centre in [m], world frame.
        timestep: physics step in [s].
        gripper: jaw-pad contact parameters.
        servo_bandwidth: servo natural frequency times the timestep (stable below ~1).
        base_force_limits: force limits of the six base servos, [N] and [N m].

    Returns:
        The scene; ``scene.bridge`` maps the limbs only (a fixed-base Pinocchio model),
        ``scene.extras["servo_joints"]`` names the joints with a ramp servo (each
        actuator is named after its joint).
    """
    table_height, seed, table_xy = check_scene_args(
        terrain, table_height, object_category, seed, terrain_amplitude, table_xy, timestep
    )
    check_range("servo_bandwidth", servo_bandwidth, 0.01, 1.0)
    base_force_limits = tuple(check_finite("base_force_limits", base_force_limits).reshape(6))
    if min(base_force_limits) <= 0:
        raise ValueError(f"base_force_limits must be > 0; got {base_force_limits}")

    spec = robot_spec(gripper, timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    _kinematic_robot(spec, base_force_limits)
    # The same content as build_scene for the same seed.
    info = add_scene_content(
        spec, terrain, table_height, object_category, seed, terrain_amplitude, table_xy
    )
    for name in info.terrain.geom_names:
        spec.geom(name).conaffinity = cv.WORLD_CONTYPE  # objects only, not the robot
    # Gains from the mass-matrix diagonal at the stand pose.
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = stand_qpos(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    omega = servo_bandwidth / timestep
    acts = {a.name: a for a in spec.actuators}
    for name in SERVO_JOINTS:
        dof = int(model.joint(name).dofadr[0])
        inertia = float(M[dof, dof])
        _set_gains(acts[name], inertia * omega**2, 2.0 * inertia * omega)
    qpos = data.qpos.copy()
    act = np.zeros(model.na)
    for name in SERVO_JOINTS + (c.GRIPPER_JOINT,):
        a = model.actuator(name)
        act[model.actuator_actadr[a.id]] = qpos[model.joint(name).qposadr[0]]
    spec.add_key(name=c.STAND_KEY, qpos=qpos.tolist(), act=act.tolist())
    model = spec.compile()
    bridge = StateBridge(_fixed_base_pinocchio(), model)
    return Scene(
        spec,
        model,
        bridge,
        terrain,
        table_height,
        object_category,
        seed,
        info,
        extras={"servo_joints": SERVO_JOINTS, "kinematic": True},
    )
