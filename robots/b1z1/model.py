"""Pinocchio and MuJoCo models of the B1 + Z1, both built from example-robot-data's URDF."""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from robots import conventions as cv
from robots.b1z1 import constants as c
from robots.b1z1.gripper import GripperParams, add_gripper_geoms
from robots.bridge import StateBridge
from robots.paths import robot_file, share_dir
from robots.urdf import RobotDescription, build_mjspec, load_urdf
from robots.validation import check_choice, check_finite, check_range, check_seed

#: URDF collision geometry replaced or dropped in MuJoCo: the gripper's 40k-triangle
#: meshes (replaced by primitives), the rotor cylinders that overlap the hips and thighs,
#: and the 1 mm IMU box.
_DROPPED_GEOMS = frozenset(
    ["gripperStator_0", "gripperMover_0", "imu_link_0"]
    + [f"{leg}_{part}_rotor_0" for leg in c.LEGS for part in ("hip", "thigh", "calf")]
)
_FOOT_FRICTION = (1.0, 0.005, 0.0001)


@functools.cache
def _description() -> RobotDescription:
    return load_urdf(
        robot_file(c.URDF), floating_base=True, package_dirs=[share_dir()], armature=c.ARMATURE
    )


def load_pinocchio() -> pin.Model:
    """Return a fresh Pinocchio model of the B1 + Z1 with a free-flyer root.

    The model carries the armature of :data:`constants.ARMATURE` (so its mass matrix
    matches MuJoCo's) and the URDF's joint damping/friction in ``model.damping`` and
    ``model.friction`` (not part of Pinocchio's dynamics).
    """
    return pin.Model(_description().model)


def load_description() -> RobotDescription:
    """Return the parsed URDF (Pinocchio model plus collision geometry); do not mutate."""
    return _description()


def stand_configuration(model: pin.Model | None = None, base_height: float | None = None):
    """Return the SRDF stand pose (``standing_with_arm_home``) as a Pinocchio ``q``.

    Args:
        model: the Pinocchio model (default: :func:`load_pinocchio`).
        base_height: base z in [m]; default puts the feet on the ground (z = 0).
    """
    model = model or load_pinocchio()
    q = pin.neutral(model)
    root = ET.parse(robot_file(c.SRDF)).getroot()
    state = next(s for s in root.iter("group_state") if s.get("name") == c.STAND_STATE)
    for joint in state.iter("joint"):
        values = [float(x) for x in joint.get("value").split()]
        jid = model.getJointId(joint.get("name"))
        idx = model.joints[jid].idx_q
        q[idx : idx + len(values)] = values
    q[2] = c.STAND_BASE_HEIGHT if base_height is None else base_height
    return q


def _look_at(direction, up=(0.0, 0.0, 1.0)) -> list[float]:
    """Quaternion (wxyz) of a MuJoCo camera frame looking along ``direction``."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    x = np.cross(d, up)
    x /= np.linalg.norm(x)
    z = -d
    y = np.cross(z, x)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, y, z]).ravel())
    return quat.tolist()


def _add_robot_extras(spec: mujoco.MjSpec, gripper: GripperParams | None) -> None:
    model = _description().model
    # Gripper primitives.
    stator = model.frames[model.getFrameId(c.GRIPPER_STATOR_FRAME, pin.FrameType.BODY)]
    add_gripper_geoms(
        spec.body(_description().body_name(stator.parentJoint)),
        stator.placement.translation,
        spec.body(c.EE_FRAME),
        gripper,
    )
    # Trunk and legs: out of both cameras' view, so out of the ray cast.
    for geom in spec.geoms:
        if geom.name == "trunk_0" or geom.name.split("_")[0] in c.LEGS:
            geom.group = cv.GROUP_ROBOT_BODY
    for leg in c.LEGS:
        foot = spec.geom(f"{leg}_foot_0")
        foot.friction = list(_FOOT_FRICTION)
        foot.priority = 1
        spec.site(f"{leg}_foot").size = [c.FOOT_RADIUS + 0.005, 0, 0]
    # Sensors: IMU and foot contact (touch sums normal forces inside the foot sites).
    spec.site(c.IMU_FRAME).group = cv.GROUP_VISUAL
    for name, kind in (
        (c.IMU_GYRO, mujoco.mjtSensor.mjSENS_GYRO),
        (c.IMU_ACC, mujoco.mjtSensor.mjSENS_ACCELEROMETER),
        (c.IMU_QUAT, mujoco.mjtSensor.mjSENS_FRAMEQUAT),
    ):
        s = spec.add_sensor(name=name, type=kind, objname=c.IMU_FRAME)
        s.objtype = mujoco.mjtObj.mjOBJ_SITE
    for leg, name in zip(c.LEGS, c.FOOT_TOUCH, strict=True):
        s = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_TOUCH, objname=f"{leg}_foot")
        s.objtype = mujoco.mjtObj.mjOBJ_SITE
    # Depth-camera sites, each with a MuJoCo camera at the same pose for RGB rendering.
    trunk = spec.body(c.BASE_BODY)
    wrist = spec.body(_description().body_name(stator.parentJoint))
    for body, name, pos, direction, fovy in (
        (trunk, c.FRONT_CAMERA, (0.33, 0.0, 0.05), (1.0, 0.0, -0.5), 70.0),
        (wrist, c.WRIST_CAMERA, (0.0, 0.0, 0.075), (1.0, 0.0, -0.45), 80.0),
    ):
        quat = _look_at(direction)
        body.add_site(name=name, pos=list(pos), quat=quat, group=cv.GROUP_VISUAL)
        body.add_camera(name=name, pos=list(pos), quat=quat, fovy=fovy)


def robot_spec(gripper: GripperParams | None = None, timestep: float = 0.002) -> mujoco.MjSpec:
    """Return the MjSpec of the robot alone (no terrain), before compilation."""
    desc = _description()
    damping = {j: c.LEG_DAMPING for j in c.LEG_JOINTS}
    friction = {j: c.LEG_FRICTIONLOSS for j in c.LEG_JOINTS}
    spec = build_mjspec(
        desc,
        skip_geoms=_DROPPED_GEOMS,
        site_frames=(c.BASE_FRAME, c.IMU_FRAME, c.EE_FRAME, c.GRIPPER_STATOR_FRAME) + c.FOOT_FRAMES,
        damping=damping,
        frictionloss=friction,
        timestep=timestep,
    )
    _add_robot_extras(spec, gripper)
    return spec


@dataclass
class Scene:
    """A compiled B1 + Z1 scene and what was put in it."""

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    bridge: StateBridge
    terrain: str
    table_height: float
    object_category: str | None
    seed: int
    info: object | None = None  # robots.scene.SceneInfo
    extras: dict = field(default_factory=dict)

    def make_data(self) -> mujoco.MjData:
        """Return an MjData reset to the stand keyframe."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, self.model.key(c.STAND_KEY).id)
        mujoco.mj_forward(self.model, data)
        return data


def check_scene_args(
    terrain: str,
    table_height: float,
    object_category: str | None,
    seed: int,
    terrain_amplitude: float,
    table_xy: tuple[float, float],
    timestep: float,
) -> tuple[float, int, tuple[float, float]]:
    """Validate :func:`build_scene`'s scene arguments; return (table_height, seed, table_xy)."""
    from robots import scene as scn

    check_choice("terrain", terrain, scn.TERRAINS)
    table_height = check_range("table_height", table_height, 0.0, 0.6)
    if object_category is not None:
        check_choice("object_category", object_category, scn.OBJECT_CATEGORIES)
    seed = check_seed("seed", seed)
    check_range("terrain_amplitude", terrain_amplitude, 0.0, 0.2)
    table_xy = tuple(check_finite("table_xy", table_xy).reshape(2).tolist())
    check_range("timestep", timestep, 1e-4, 0.02)
    return table_height, seed, table_xy


def add_scene_content(
    spec: mujoco.MjSpec,
    terrain: str,
    table_height: float,
    object_category: str | None,
    seed: int,
    terrain_amplitude: float,
    table_xy: tuple[float, float],
):
    """Add terrain, table and object drawn from ``seed`` to a robot spec; return the info.

    Every B1 + Z1 scene variant calls this with the same arguments in the same order, so
    one seed gives the same scene content in each.
    """
    from robots import scene as scn

    # Tighter convex-collision tolerance: with the default 1e-6 a flattened ellipsoid
    # could keep rocking on a table top.
    spec.option.ccd_tolerance = 1e-8
    return scn.add_scene(
        spec,
        terrain=terrain,
        table_height=table_height,
        object_category=object_category,
        rng=np.random.default_rng(seed),
        table_xy=table_xy,
        robot_xy=(0.0, 0.0),
        terrain_amplitude=terrain_amplitude,
    )


def build_scene(
    terrain: str = "plane",
    table_height: float = 0.3,
    object_category: str | None = "cuboidal",
    seed: int = 0,
    *,
    terrain_amplitude: float = 0.03,
    table_xy: tuple[float, float] = (1.0, 0.0),
    timestep: float = 0.002,
    gripper: GripperParams | None = None,
) -> Scene:
    """Build the B1 + Z1 in a scene: terrain, table, one object, a ``stand`` keyframe.

    Args:
        terrain: one of ``robots.scene.TERRAINS`` (plane, heightfield, trimesh).
        table_height: table-top height in [m], in [0, 0.6]; 0 puts the object on the
            ground without a table.
        object_category: one of ``robots.scene.OBJECT_CATEGORIES``, or None for no
            object.
        seed: seeds the terrain, object shape, mass, friction and pose.
        terrain_amplitude: peak-to-peak roughness of heightfield/trimesh terrain in [m].
        table_xy: table centre in [m], world frame (the robot starts at the origin,
            facing +x).
        timestep: physics step in [s].
        gripper: jaw-pad contact parameters.
    """
    table_height, seed, table_xy = check_scene_args(
        terrain, table_height, object_category, seed, terrain_amplitude, table_xy, timestep
    )
    spec = robot_spec(gripper, timestep)
    info = add_scene_content(
        spec, terrain, table_height, object_category, seed, terrain_amplitude, table_xy
    )
    model = spec.compile()
    bridge = StateBridge(_description().model, model)
    qpos, _ = bridge.to_mujoco(stand_configuration(), qpos=model.qpos0.copy())
    spec.add_key(name=c.STAND_KEY, qpos=qpos.tolist())
    model = spec.compile()
    return Scene(spec, model, bridge, terrain, table_height, object_category, seed, info)


def foot_geom_ids(model: mujoco.MjModel, required: bool = False) -> np.ndarray:
    """Return the ids of the feet's collision geoms (``<leg>_foot_0``, in ``LEGS`` order).

    A foot ``model`` lacks is -1, or, with ``required``, a ``ValueError`` naming it.
    """
    ids = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot_0") for leg in c.LEGS],
        dtype=int,
    )
    if required and ids.min() < 0:
        missing = [f"{leg}_foot_0" for leg, i in zip(c.LEGS, ids, strict=True) if i < 0]
        raise ValueError(f"the model has no foot geom {', '.join(missing)}")
    return ids


def load_mujoco(
    terrain: str = "plane",
    table_height: float = 0.3,
    object_category: str | None = "cuboidal",
    seed: int = 0,
    **kwargs,
) -> mujoco.MjModel:
    """Return the compiled MuJoCo model of :func:`build_scene` (same arguments)."""
    return build_scene(terrain, table_height, object_category, seed, **kwargs).model
