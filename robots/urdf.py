"""Load any URDF into Pinocchio and build the matching MuJoCo model from it.

The URDF is parsed once, by Pinocchio. The MuJoCo model is then written from that
Pinocchio model with MjSpec - one MuJoCo body per Pinocchio joint, placed at the joint's
placement, carrying the joint and the inertia Pinocchio computed for it (links on fixed
joints are merged by Pinocchio, so rotor links, IMU links and massless base links need no
special care). Kinematics and dynamics of both engines therefore agree by construction,
and tests check it to 1e-9 m and 1e-4 relative.

Collision geometry comes from the URDF's ``<collision>`` elements (via Pinocchio's
geometry model): boxes, cylinders, spheres and capsules become the same MuJoCo
primitives; meshes become MuJoCo meshes of their convex-hull vertices (MuJoCo collides a
mesh as its convex hull anyway, and the hull keeps ray casting cheap).
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from robots import conventions as cv
from robots.validation import check_finite

_REVOLUTE_AXES = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
_CONTINUOUS_AXES = {
    "JointModelRUBX": (1, 0, 0),
    "JointModelRUBY": (0, 1, 0),
    "JointModelRUBZ": (0, 0, 1),
}
_PRISMATIC_AXES = {"JointModelPX": (1, 0, 0), "JointModelPY": (0, 1, 0), "JointModelPZ": (0, 0, 1)}
_UNBOUNDED = 1e300  # Pinocchio writes 1.79e308 for "no limit"


@dataclass(frozen=True)
class RobotDescription:
    """A robot parsed from a URDF.

    Attributes:
        name: robot name (the URDF's ``<robot name>``).
        urdf_path: the file it came from.
        model: the Pinocchio model (free-flyer root when ``floating_base``).
        collision: Pinocchio's collision geometry model, or None if not loaded.
        floating_base: whether the root is a free flyer.
    """

    name: str
    urdf_path: Path
    model: pin.Model
    collision: pin.GeometryModel | None
    floating_base: bool

    def body_name(self, joint_id: int) -> str:
        """Return the name of the link moved by Pinocchio joint ``joint_id``."""
        for frame in self.model.frames:
            if frame.parentJoint == joint_id and frame.type == pin.FrameType.BODY:
                return frame.name
        return self.model.names[joint_id]


def load_urdf(
    urdf_path: str | Path,
    *,
    floating_base: bool,
    package_dirs: Collection[str | Path] = (),
    load_collision: bool = True,
    armature: Mapping[str, float] | None = None,
) -> RobotDescription:
    """Parse a URDF into a Pinocchio model (and its collision geometry).

    Args:
        urdf_path: the URDF file.
        floating_base: add a free-flyer root joint (legged robots, mobile bases).
        package_dirs: folders that resolve ``package://`` mesh paths.
        load_collision: also load the ``<collision>`` geometry (meshes included).
        armature: reflected rotor inertia in [kg m^2] per joint name, written into the
            Pinocchio model (``model.armature``) and later into MuJoCo, so both engines
            carry the same mass matrix.

    Returns:
        The robot description.
    """
    path = Path(urdf_path)
    if not path.is_file():
        raise ValueError(f"urdf_path must be an existing URDF file; got {str(path)!r}")
    if floating_base:
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    else:
        model = pin.buildModelFromUrdf(str(path))
    for name, value in (armature or {}).items():
        if not model.existJointName(name):
            raise ValueError(f"armature names unknown joint {name!r}")
        check_finite(f"armature[{name!r}]", value)
        joint = model.joints[model.getJointId(name)]
        model.armature[joint.idx_v : joint.idx_v + joint.nv] = value
    collision = None
    if load_collision:
        collision = pin.buildGeomFromUrdf(
            model,
            str(path),
            pin.GeometryType.COLLISION,
            package_dirs=[str(p) for p in package_dirs],
        )
    return RobotDescription(model.name, path, model, collision, floating_base)


def _quat_wxyz(rotation: np.ndarray) -> list[float]:
    q = pin.Quaternion(rotation)
    return [q.w, q.x, q.y, q.z]


def _add_collision_geom(body: mujoco.MjsBody, spec: mujoco.MjSpec, obj: pin.GeometryObject) -> None:
    geo = obj.geometry
    kind = type(geo).__name__
    pos = obj.placement.translation.tolist()
    quat = _quat_wxyz(obj.placement.rotation)
    scale = np.asarray(obj.meshScale, dtype=float)
    geom_kw = dict(
        name=obj.name,
        pos=pos,
        quat=quat,
        contype=cv.ROBOT_CONTYPE,
        conaffinity=cv.ROBOT_CONAFFINITY,
        group=cv.GROUP_ROBOT,
        density=0.0,
    )
    if kind == "Box":
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=list(geo.halfSide), **geom_kw)
    elif kind == "Sphere":
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[geo.radius, 0, 0], **geom_kw)
    elif kind == "Cylinder":
        size = [geo.radius, geo.halfLength, 0]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=size, **geom_kw)
    elif kind == "Capsule":
        size = [geo.radius, geo.halfLength, 0]
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=size, **geom_kw)
    elif kind.startswith("BVHModel") or kind == "Convex":
        from scipy.spatial import ConvexHull

        verts = np.asarray(geo.vertices(), dtype=float) * scale
        hull = verts[ConvexHull(verts).vertices]
        mesh_name = f"{obj.name}_hull"
        spec.add_mesh(name=mesh_name, uservert=hull.ravel().tolist())
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name, **geom_kw)
    else:
        raise ValueError(f"collision geometry {obj.name!r} has unsupported type {kind}")


def build_mjspec(
    desc: RobotDescription,
    *,
    collision: bool = True,
    skip_geoms: Collection[str] = (),
    site_frames: Collection[str] = (),
    damping: Mapping[str, float] | None = None,
    frictionloss: Mapping[str, float] | None = None,
    torque_actuators: bool = True,
    timestep: float = 0.002,
) -> mujoco.MjSpec:
    """Write a MuJoCo MjSpec from a Pinocchio robot description.

    Args:
        desc: the robot, from :func:`load_urdf`.
        collision: add the URDF collision geometry (minus ``skip_geoms``).
        skip_geoms: names of Pinocchio geometry objects to leave out (e.g. meshes that a
            caller replaces with primitives).
        site_frames: Pinocchio frame names to add as MuJoCo sites of the same name (feet,
            end effector, ...), placed exactly where Pinocchio has them.
        damping: viscous joint damping in [N m s/rad] per joint name; missing joints
            take the URDF's ``<dynamics damping>``.
        frictionloss: dry joint friction in [N m] per joint name; missing joints take
            the URDF's ``<dynamics friction>``.
        torque_actuators: add one ``motor`` actuator per actuated joint, named after the
            joint, control clipped to the URDF effort limit.
        timestep: physics step in [s].

    Returns:
        The spec; callers add terrain, objects and sensors before compiling.
    """
    model = desc.model
    spec = mujoco.MjSpec()
    spec.modelname = desc.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.option.timestep = timestep
    spec.option.gravity = cv.GRAVITY.tolist()
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    damping = dict(damping or {})
    frictionloss = dict(frictionloss or {})

    geoms_by_joint: dict[int, list[pin.GeometryObject]] = {}
    if collision and desc.collision is not None:
        for obj in desc.collision.geometryObjects:
            if obj.name not in skip_geoms:
                geoms_by_joint.setdefault(obj.parentJoint, []).append(obj)
    for obj in geoms_by_joint.get(0, []):  # geometry fixed to the world (fixed-base arms)
        _add_collision_geom(spec.worldbody, spec, obj)

    bodies: dict[int, mujoco.MjsBody] = {0: spec.worldbody}
    for jid in range(1, model.njoints):
        jmodel = model.joints[jid]
        kind = jmodel.shortname()
        parent = bodies[model.parents[jid]]
        placement = model.jointPlacements[jid]
        body = parent.add_body(
            name=desc.body_name(jid),
            pos=placement.translation.tolist(),
            quat=_quat_wxyz(placement.rotation),
        )
        inertia = model.inertias[jid]
        body.explicitinertial = True
        body.mass = max(float(inertia.mass), 1e-9)
        body.ipos = inertia.lever.tolist()
        ic = inertia.inertia
        body.fullinertia = [ic[0, 0], ic[1, 1], ic[2, 2], ic[0, 1], ic[0, 2], ic[1, 2]]
        bodies[jid] = body
        name = model.names[jid]
        if kind == "JointModelFreeFlyer":
            if model.parents[jid] != 0:
                raise ValueError(f"free-flyer joint {name!r} must be the root joint")
            body.pos = [0.0, 0.0, 0.0]
            body.quat = [1.0, 0.0, 0.0, 0.0]
            body.add_freejoint(name=name)
        else:
            idx_q, idx_v = jmodel.idx_q, jmodel.idx_v
            if kind in _REVOLUTE_AXES or kind == "JointModelRevoluteUnaligned":
                jtype, axis = mujoco.mjtJoint.mjJNT_HINGE, _REVOLUTE_AXES.get(kind)
            elif kind in _CONTINUOUS_AXES or kind == "JointModelRevoluteUnboundedUnaligned":
                jtype, axis = mujoco.mjtJoint.mjJNT_HINGE, _CONTINUOUS_AXES.get(kind)
            elif kind in _PRISMATIC_AXES or kind == "JointModelPrismaticUnaligned":
                jtype, axis = mujoco.mjtJoint.mjJNT_SLIDE, _PRISMATIC_AXES.get(kind)
            else:
                raise ValueError(f"joint {name!r} has unsupported Pinocchio type {kind}")
            if axis is None:
                axis = tuple(np.asarray(jmodel.extract().axis).tolist())
            joint = body.add_joint(
                name=name,
                type=jtype,
                axis=list(axis),
                armature=float(model.armature[idx_v]),
                damping=float(damping.get(name, model.damping[idx_v])),
                frictionloss=float(frictionloss.get(name, model.friction[idx_v])),
            )
            lo, hi = model.lowerPositionLimit[idx_q], model.upperPositionLimit[idx_q]
            bounded = jmodel.nq == 1 and abs(lo) < _UNBOUNDED and abs(hi) < _UNBOUNDED
            if bounded and hi > lo:
                joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                joint.range = [float(lo), float(hi)]
            else:
                joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
            if torque_actuators:
                effort = float(model.effortLimit[idx_v])
                act = spec.add_actuator(name=name, target=name)
                act.trntype = mujoco.mjtTrn.mjTRN_JOINT
                act.set_to_motor()
                if 0 < effort < _UNBOUNDED:
                    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
                    act.ctrlrange = [-effort, effort]
        for obj in geoms_by_joint.get(jid, []):
            _add_collision_geom(body, spec, obj)

    for frame_name in site_frames:
        matches = [f for f in model.frames if f.name == frame_name]
        if not matches:
            raise ValueError(f"site_frames names unknown frame {frame_name!r}")
        bodies_only = [f for f in matches if f.type == pin.FrameType.BODY]
        frame = (bodies_only or matches)[0]
        bodies[frame.parentJoint].add_site(
            name=frame_name,
            pos=frame.placement.translation.tolist(),
            quat=_quat_wxyz(frame.placement.rotation),
            group=cv.GROUP_VISUAL,
        )
    return spec
