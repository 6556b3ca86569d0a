"""LoneJoint: one hinge joint of a model with its body and servo, simulated on its own.

The kinematic low level skips MuJoCo's physics for a servo interval where nothing can
touch the robot (:mod:`hlc.lowlevel.contact_free`): its stiff, gravity-compensated joint
servos then reach their ramp's end. The gripper's servo is not ideal (torque-capped,
soft, with the URDF's joint damping and friction loss), so while it moves its path is
its own physics. This class simulates that one joint in a one-body MuJoCo model built
from the scene's numbers: the moving body's inertia about the joint, the joint's
damping, armature, friction loss, limit and their solver parameters, and the actuator
(dynamics, gain, bias, ranges), at the scene's timestep and integrator. What it leaves
out is the inertial coupling to the rest of the robot (the arm's accelerations on the
jaw): with the arm on stiff servos and the jaw at 0.28 kg, the jaw's path stayed within
1e-3 rad of the whole physics' while it closed in free space
(``tests/hlc/test_contact_free.py``). The kinematic low level uses it with
``KinematicConfig.lone_gripper`` (off by default; its docstring says why).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: the model fields a LoneJoint is built from (and its cache keyed by), by what they index
_FIELDS = {
    "joint": ("jnt_pos", "jnt_axis", "jnt_range", "jnt_solref", "jnt_solimp", "jnt_margin",
              "jnt_stiffness", "jnt_limited"),
    "qpos": ("qpos_spring",),
    "dof": ("dof_damping", "dof_armature", "dof_frictionloss", "dof_solref", "dof_solimp"),
    "body": ("body_mass", "body_inertia", "body_ipos", "body_iquat"),
    "actuator": ("actuator_dyntype", "actuator_dynprm", "actuator_gaintype", "actuator_gainprm",
                 "actuator_biastype", "actuator_biasprm", "actuator_actrange",
                 "actuator_forcerange", "actuator_ctrlrange", "actuator_gear", "actuator_actearly",
                 "actuator_actlimited", "actuator_forcelimited", "actuator_ctrllimited"),
}  # fmt: skip

_CACHE: dict[bytes, mujoco.MjModel] = {}


class LoneJoint:
    """Hinge joint ``joint`` of ``model`` driven by actuator ``actuator``, alone.

    Args:
        model: the full model (read once; later changes to it are not followed).
        joint: name of a hinge joint whose body has no child bodies.
        actuator: name of the joint's actuator (one activation).

    The body's gravity must be compensated (``gravcomp = 1``): the lone model has no
    gravity. Models with the same numbers share one compiled lone model.
    """

    def __init__(self, model: mujoco.MjModel, joint: str, actuator: str) -> None:
        j = model.joint(joint).id
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise ValueError(f"joint {joint!r} must be a hinge")
        b = int(model.jnt_bodyid[j])
        if (model.body_parentid == b).any() or model.body_jntnum[b] != 1:
            raise ValueError(f"joint {joint!r}: its body must have no children and one joint")
        if model.body_gravcomp[b] != 1.0:
            raise ValueError(f"joint {joint!r}: its body must be gravity-compensated")
        a = model.actuator(actuator).id
        if model.actuator_trnid[a, 0] != j or model.actuator_actnum[a] != 1:
            raise ValueError(f"actuator {actuator!r} must drive {joint!r} with one activation")
        index = {"joint": j, "qpos": int(model.jnt_qposadr[j]), "dof": int(model.jnt_dofadr[j]),
                 "body": b, "actuator": a}  # fmt: skip
        values = {
            name: getattr(model, name)[index[kind]]
            for kind, names in _FIELDS.items()
            for name in names
        }
        opt = model.opt
        options = np.array([opt.timestep, opt.integrator, opt.solver, opt.iterations,
                            opt.tolerance, opt.ls_iterations, opt.ls_tolerance])  # fmt: skip
        key = b"".join(np.ascontiguousarray(v, float).tobytes() for v in values.values())
        key += options.tobytes()
        lone = _CACHE.get(key)
        if lone is None:
            lone = _CACHE[key] = _build(values, opt)
        self.model = lone
        self.data = mujoco.MjData(lone)

    def step(
        self, q: float, v: float, act: float, ctrl: float, n: int
    ) -> tuple[float, float, float]:
        """Run ``n`` physics steps from joint ``q``, velocity ``v`` and activation ``act``.

        ``ctrl`` is held over the steps. Returns the joint position, velocity and the
        activation at the end. Each call starts cold (no warm start from the last), so the
        answer depends on its arguments alone.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[0], d.qvel[0], d.act[0], d.ctrl[0] = q, v, act, ctrl
        mujoco.mj_step(m, d, n)
        return float(d.qpos[0]), float(d.qvel[0]), float(d.act[0])


def _limited(flag) -> mujoco.mjtLimited:
    return mujoco.mjtLimited.mjLIMITED_TRUE if flag else mujoco.mjtLimited.mjLIMITED_FALSE


def _build(v: dict[str, np.ndarray], opt) -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # ranges in [rad], as the compiled model holds them
    o = spec.option
    o.timestep, o.integrator, o.solver = opt.timestep, opt.integrator, opt.solver
    o.iterations, o.tolerance = opt.iterations, opt.tolerance
    o.ls_iterations, o.ls_tolerance = opt.ls_iterations, opt.ls_tolerance
    o.gravity = [0.0, 0.0, 0.0]
    body = spec.worldbody.add_body(name="lone")
    body.explicitinertial = True
    body.mass = float(v["body_mass"])
    body.inertia = v["body_inertia"].tolist()
    body.ipos = v["body_ipos"].tolist()
    body.iquat = v["body_iquat"].tolist()
    j = body.add_joint(name="lone", type=mujoco.mjtJoint.mjJNT_HINGE)
    j.pos, j.axis = v["jnt_pos"].tolist(), v["jnt_axis"].tolist()
    j.limited = _limited(v["jnt_limited"])
    j.range = v["jnt_range"].tolist()
    j.solref_limit, j.solimp_limit = v["jnt_solref"].tolist(), v["jnt_solimp"].tolist()
    j.margin = float(v["jnt_margin"])
    j.stiffness = [float(v["jnt_stiffness"]), 0.0, 0.0]
    j.springref = float(v["qpos_spring"])
    j.damping = [float(v["dof_damping"]), 0.0, 0.0]
    j.armature = float(v["dof_armature"])
    j.frictionloss = float(v["dof_frictionloss"])
    j.solref_friction, j.solimp_friction = v["dof_solref"].tolist(), v["dof_solimp"].tolist()
    a = spec.add_actuator(name="lone", target="lone", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.dyntype = mujoco.mjtDyn(int(v["actuator_dyntype"]))
    a.gaintype = mujoco.mjtGain(int(v["actuator_gaintype"]))
    a.biastype = mujoco.mjtBias(int(v["actuator_biastype"]))
    a.dynprm, a.gainprm, a.biasprm = (
        v["actuator_dynprm"].tolist(),
        v["actuator_gainprm"].tolist(),
        v["actuator_biasprm"].tolist(),
    )
    for name in ("actlimited", "forcelimited", "ctrllimited"):
        setattr(a, name, _limited(v[f"actuator_{name}"]))
    a.actrange, a.forcerange = v["actuator_actrange"].tolist(), v["actuator_forcerange"].tolist()
    a.ctrlrange, a.gear = v["actuator_ctrlrange"].tolist(), v["actuator_gear"].tolist()
    a.actearly = bool(v["actuator_actearly"])
    return spec.compile()
