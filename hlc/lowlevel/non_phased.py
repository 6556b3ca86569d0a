"""NonPhasedLowLevel: the non-phased ablation's thin low level (joint PD + arm IK).

The non-phased ablation: one end-to-end policy emits the 12 leg joint targets
plus the gripper pose target; there is no locomotion controller, so the policy must
walk by itself. This backend only tracks what the policy asks for:

- **Scene.** The free-base scene of :func:`robots.b1z1.model.build_scene` (2 ms
  physics, semi-implicit Euler), its torque motors turned into MuJoCo position-PD
  actuators (``force = kp (ctrl - q) - kd qdot``, clipped at the URDF effort limits,
  the same as the motors' torque range). MuJoCo evaluates the PD every physics step,
  so a whole control interval is one ``mj_step(model, data, k)`` call.
- **Legs.** Joint PD to :attr:`NonPhasedCommand.leg_targets`, held constant over a
  :meth:`~NonPhasedLowLevel.step` (no interpolation, no feed-forward: the policy must
  compensate the sag under gravity). ``kp_leg`` is :class:`robots.b1z1.stand.StandPD`'s
  300 N m/rad; ``kd_leg`` is 15 N m s/rad (with StandPD's 8 the trunk still rocks at
  0.013 rad/s RMS 3-4 s after a reset, against 0.002). With the stand targets the
  base sags 4.5 cm (to 0.482 m).
- **Arm.** The EE target (frame :data:`~hlc.lowlevel.base.EE_SITE`) is stored in the
  **heading frame** of the measured base: origin on the terrain under the base, the
  base's yaw, no pitch or roll. It therefore walks and turns with the robot and does
  not bob with the trunk; :attr:`NonPhasedCommand.ee_delta` (heading-frame translation
  [m] and rotation vector [rad]) accumulates into it once per :meth:`step`, and it is
  clipped to the qp backend's full-body reach set around the shoulder (the policy's
  legs may squat and pitch the trunk). Every ``ik_dt`` (50 Hz) a differential IK
  (:class:`wbc_qp.DifferentialIKQP`) on a fixed-base arm model whose root is the trunk
  (Pinocchio's model with the base, legs and gripper locked) moves the arm joint
  targets toward the target expressed in the measured trunk frame (full error
  correction per tick, a weak posture task toward :data:`~hlc.lowlevel.base.ARM_READY`
  against singularities, joint limits as bounds). The IK state is the joint targets
  (open loop, kept within :data:`ARM_LEAD` of the measured joints so a blocked arm
  does not wind them up); the arm PD tracks them with MuJoCo's bias force (gravity and Coriolis,
  ``qfrc_bias``) fed forward, refreshed with the IK (``kp_arm`` 400, ``kd_arm`` 6:
  stiff enough that the joints' 1-2 N m dry friction costs < 5 mrad).
- **Gripper.** PD to a target that ramps at :data:`robots.b1z1.kinematic.GRIPPER_SPEED`
  toward open or closed, force-capped at :data:`robots.b1z1.gripper.SQUEEZE_TORQUE`
  (the kinematic backend's squeeze).

Actions (:meth:`NonPhasedLowLevel.command_from_action`, 19 components in [-1, 1]): legs
``stand + 0.5 rad * a[:12]`` clipped to the URDF joint limits, EE delta
``a[12:18] * (0.02 m, 0.02 m, 0.02 m, 0.06 rad, 0.06 rad, 0.06 rad)``, gripper closed
when ``a[18] > 0``. ``non_full_body`` in :meth:`NonPhasedLowLevel.reset` is accepted
and ignored (the ablations are separate; the legs belong to the policy here).

Cost per 0.1 s step (CPU, this shared 2-core machine, robot standing, object on the
table): 3.1-3.6 ms, of which ~1.8 ms MuJoCo physics (50 steps) and ~0.35 ms per IK tick
(five per step); ~5 ms once a flailing policy has the robot lying on the ground (more
contacts). Tracking (``tests/hlc/test_non_phased.py``, numbers in its comments): EE
within 0.6 mm of its target standing; a 2 cm + 2 cm + 0.06 rad delta realized within
1.6-3.4 mm and 5 mrad; leg targets 0.1 rad away realized within 0.05 rad in 0.3 s.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from hlc.lowlevel.base import ARM_READY, EE_SITE, LowLevel, LowLevelStatus
from hlc.lowlevel.command_frame import ReachSet, clip_to_reach, rz
from hlc.lowlevel.registry import register
from robots.b1z1 import constants as c
from robots.b1z1.gripper import SQUEEZE_TORQUE
from robots.b1z1.kinematic import GRIPPER_SPEED
from robots.b1z1.model import Scene, build_scene, load_pinocchio, stand_configuration
from robots.bridge import StateBridge
from wbc_qp import DifferentialIKQP, FrameTask, PostureTask, ProxQPSolver, RobotModel
from wbc_qp.controllers import b1z1_config

#: Leg action scale in [rad] per unit of normalized action around the stand pose.
LEG_ACTION_SCALE = 0.5
#: Largest lead in [rad] of an arm joint target over the measured joint angle.
ARM_LEAD = 0.2
#: EE delta scale per unit of normalized action: [m] x3, [rad] x3 (the phased backends').
EE_ACTION_SCALE = np.array([0.02, 0.02, 0.02, 0.06, 0.06, 0.06])


@functools.cache
def _leg_data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the stand pose (12,) and URDF lower/upper limits (12,) of the legs, [rad]."""
    model = load_pinocchio()
    q = stand_configuration(model)
    idx = [model.joints[model.getJointId(j)].idx_q for j in c.LEG_JOINTS]
    out = tuple(
        np.array(x[idx], dtype=float)
        for x in (q, model.lowerPositionLimit, model.upperPositionLimit)
    )
    for x in out:
        x.flags.writeable = False
    return out  # type: ignore[return-value]


def leg_stand() -> np.ndarray:
    """Return the legs' stand pose (12,) [rad], order ``constants.LEG_JOINTS`` (read-only)."""
    return _leg_data()[0]


def leg_limits() -> tuple[np.ndarray, np.ndarray]:
    """Return the legs' URDF position limits: lower (12,), upper (12,) in [rad] (read-only)."""
    return _leg_data()[1], _leg_data()[2]


@dataclass(frozen=True, eq=False)
class NonPhasedCommand:
    """One command of the non-phased policy, validated and clipped on creation.

    Attributes:
        leg_targets: (12,) leg joint position targets in [rad], order
            ``constants.LEG_JOINTS``; clipped to the URDF joint limits.
        ee_delta: (6,) translation in [m] and rotation vector in [rad] in the base's
            heading frame; accumulated into the end-effector target.
        gripper: in [0, 1] (clipped); >= 0.5 closes the gripper.

    Non-finite values raise ``ValueError`` naming the field. Compare with
    :meth:`as_array`.
    """

    leg_targets: np.ndarray = field(default_factory=lambda: leg_stand().copy())
    ee_delta: np.ndarray = field(default_factory=lambda: np.zeros(6))
    gripper: float = 0.0

    def __post_init__(self) -> None:
        for name, n in (("leg_targets", 12), ("ee_delta", 6)):
            x = np.array(getattr(self, name), dtype=float).reshape(-1)
            if x.shape != (n,):
                raise ValueError(
                    f"{name} must have shape ({n},); got {np.shape(getattr(self, name))}"
                )
            if not np.isfinite(x).all():
                raise ValueError(f"{name} must be finite; got {x.tolist()}")
            if name == "leg_targets":
                x = np.clip(x, *leg_limits())
            x.flags.writeable = False
            object.__setattr__(self, name, x)
        g = float(self.gripper)
        if not np.isfinite(g):
            raise ValueError(f"gripper must be finite; got {self.gripper!r}")
        object.__setattr__(self, "gripper", min(max(g, 0.0), 1.0))

    @property
    def close_gripper(self) -> bool:
        """Whether the command closes the gripper (``gripper >= 0.5``)."""
        return self.gripper >= 0.5

    def as_array(self) -> np.ndarray:
        """Return the 19-vector ``[leg_targets (12), ee_delta (6), gripper]``."""
        return np.concatenate((self.leg_targets, self.ee_delta, [self.gripper]))


def _arm_model() -> RobotModel:
    """Return the fixed-base arm model: root the trunk, base, legs and gripper locked."""
    full = load_pinocchio()
    q = stand_configuration(full)
    q[:3] = 0.0  # root at identity: the reduced model's world is the trunk frame
    locked = [full.getJointId(j) for j in (c.ROOT_JOINT, *c.LEG_JOINTS, c.GRIPPER_JOINT)]
    arm = pin.buildReducedModel(full, locked, q)
    return RobotModel(arm, actuated_joints=c.ARM_JOINTS)


@register
class NonPhasedLowLevel(LowLevel):
    """Leg joint PD plus arm IK on the free-base scene (the non-phased ablation).

    Args:
        physics_dt: physics step in [s].
        ik_dt: arm IK period in [s], a multiple of ``physics_dt``.
        kp_leg, kd_leg: leg PD gains in [N m/rad] and [N m s/rad].
        kp_arm, kd_arm: arm PD gains.
        kp_gripper, kd_gripper: gripper PD gains (force capped at ``SQUEEZE_TORQUE``).
    """

    name = "non_phased"
    action_dim = 19

    def __init__(
        self,
        physics_dt: float = 0.002,
        ik_dt: float = 0.02,
        kp_leg: float = 300.0,
        kd_leg: float = 15.0,
        kp_arm: float = 400.0,
        kd_arm: float = 6.0,
        kp_gripper: float = 30.0,
        kd_gripper: float = 0.5,
    ) -> None:
        if not (np.isfinite(physics_dt) and 0 < physics_dt <= 0.005):
            raise ValueError(f"physics_dt must be in (0, 0.005]; got {physics_dt}")
        k = ik_dt / physics_dt
        if not (np.isfinite(k) and abs(k - round(k)) < 1e-6 and round(k) >= 1):
            raise ValueError(f"ik_dt must be a multiple of physics_dt ({physics_dt}); got {ik_dt}")
        gains = {
            "kp_leg": kp_leg,
            "kd_leg": kd_leg,
            "kp_arm": kp_arm,
            "kd_arm": kd_arm,
            "kp_gripper": kp_gripper,
            "kd_gripper": kd_gripper,
        }
        for name, value in gains.items():
            if not (np.isfinite(value) and value >= 0) or (name.startswith("kp") and value == 0):
                raise ValueError(f"{name} must be finite and > 0 (kd: >= 0); got {value}")
        self.physics_dt = float(physics_dt)
        self.ik_dt = float(ik_dt)
        self._k = round(k)
        self.gains = {n: float(v) for n, v in gains.items()}
        self.arm = _arm_model()
        arm = self.arm
        self.q_arm = np.array(ARM_READY, dtype=float)
        arm.update(self.q_arm, np.zeros(arm.nv))
        self.ee = FrameTask(arm, EE_SITE, 30.0, 3.0, ik_gain=1.0 / self.ik_dt)
        self.posture = PostureTask(arm, 0.02, ik_gain=2.0)
        self.posture.set_target(self.q_arm)
        self.ik = DifferentialIKQP(arm, [self.ee, self.posture], dt=self.ik_dt)
        self.solver = ProxQPSolver()
        # shoulder (link01) in the heading frame at the stand pose: the reach-set centre
        shoulder = arm.frame_placement(arm.frame_id("link01")).translation.copy()
        shoulder[2] += c.STAND_BASE_HEIGHT
        cfg = b1z1_config()
        self.reach = ReachSet(cfg.reach_radius, cfg.reach_height)
        self._shoulder = shoulder
        self.ee_rel = pin.SE3.Identity()  # EE target in the heading frame
        self._heading = pin.SE3.Identity()
        self._grip_target = c.GRIPPER_OPEN
        self._model: mujoco.MjModel | None = None
        #: peak-to-peak relief in [m] of the heightfield/trimesh terrains it builds
        self.terrain_amplitude = 0.03

    # ------------------------------------------------------------------ read-only state
    @property
    def mj_model(self) -> mujoco.MjModel | None:
        """The bound MuJoCo model, or ``None`` before :meth:`bind`."""
        return self._model

    @property
    def base_body(self) -> int:
        """MuJoCo body id of the base (trunk); after :meth:`bind`."""
        return self._base_body

    @property
    def shoulder(self) -> np.ndarray:
        """The reach set's centre (the shoulder) in the heading frame, (3,) [m] (a copy)."""
        return self._shoulder.copy()

    @property
    def steps_per_tick(self) -> int:
        """Physics steps per IK (or policy) tick: ``ik_dt / physics_dt``."""
        return self._k

    # ------------------------------------------------------------------ actions
    def command_from_action(self, action: np.ndarray) -> NonPhasedCommand:
        """Return the command of a normalized action (19,) (clipped to [-1, 1]).

        Legs ``stand + LEG_ACTION_SCALE * a[:12]`` [rad] (clipped to the URDF limits),
        EE delta ``a[12:18] * EE_ACTION_SCALE``, gripper closed when ``a[18] > 0``.
        """
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.action_dim,):
            raise ValueError(f"action must have shape ({self.action_dim},); got {np.shape(action)}")
        a = np.clip(a, -1.0, 1.0)  # NaN stays NaN: the command names the field
        return NonPhasedCommand(
            leg_stand() + LEG_ACTION_SCALE * a[:12],
            a[12:18] * EE_ACTION_SCALE,
            float(a[18] > 0.0),
        )

    def hold_command(self, command: NonPhasedCommand) -> NonPhasedCommand:
        """Return ``command`` without its EE delta (legs and gripper kept)."""
        return NonPhasedCommand(command.leg_targets, np.zeros(6), command.gripper)

    # ------------------------------------------------------------------ scene
    def build_scene(
        self, terrain: str, table_height: float, object_category: str | None, seed: int
    ) -> Scene:
        """Return the free-base scene with position-PD actuators (see the module doc).

        Terrain relief is :attr:`terrain_amplitude` (``build_scene``'s default unless set).
        """
        scene = build_scene(
            terrain,
            table_height,
            object_category,
            seed,
            timestep=self.physics_dt,
            terrain_amplitude=self.terrain_amplitude,
        )
        g = self.gains
        for act in scene.spec.actuators:
            name = act.name
            if name in c.LEG_JOINTS:
                kp, kd = g["kp_leg"], g["kd_leg"]
            elif name in c.ARM_JOINTS:
                kp, kd = g["kp_arm"], g["kd_arm"]
            elif name == c.GRIPPER_JOINT:
                kp, kd = g["kp_gripper"], g["kd_gripper"]
            else:
                continue
            limit = float(np.max(np.abs(act.ctrlrange)))
            if name == c.GRIPPER_JOINT:
                limit = SQUEEZE_TORQUE
            gain, bias = np.zeros(10), np.zeros(10)
            gain[0], bias[1], bias[2] = kp, -kp, -kd
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.gainprm, act.biasprm = gain.tolist(), bias.tolist()
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-limit, limit]
        model = scene.spec.compile()
        bridge = StateBridge(scene.bridge.pin_model, model)
        return dataclasses.replace(
            scene, model=model, bridge=bridge, extras={**scene.extras, "non_phased": True}
        )

    def bind(self, scene: Scene) -> None:
        """Bind to ``scene``'s model (a scene from :meth:`build_scene`)."""
        m = scene.model
        if not scene.extras.get("non_phased"):
            raise ValueError("NonPhasedLowLevel needs a scene from its build_scene")
        self._check_timestep(m)
        self._model = m
        self._bind_readouts(scene)
        self._free_q = int(scene.bridge.free_q)
        self._base_v = int(scene.bridge.free_v)
        act = [m.actuator(j).id for j in c.ACTUATED_JOINTS]
        self._act_leg = np.array(act[:12])
        self._act_arm = np.array(act[12:18])
        self._act_grip = act[18]
        self._arm_vadr = self._vadr[12:18]
        self._arm_kp = m.actuator_gainprm[self._act_arm, 0].copy()

    # ------------------------------------------------------------------ helpers
    def _trunk(self, data: mujoco.MjData) -> pin.SE3:
        """Return the measured base (trunk) placement in the world."""
        a = self._free_q
        w, x, y, z = data.qpos[a + 3 : a + 7]
        rot = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
        return pin.SE3(rot, data.qpos[a : a + 3].copy())

    def _heading_of(self, trunk: pin.SE3) -> pin.SE3:
        """Return the heading frame of ``trunk``: terrain under it, its yaw, level."""
        r, p = trunk.rotation, trunk.translation
        yaw = float(np.arctan2(r[1, 0], r[0, 0]))
        ground = float(self._height_at(p[0], p[1])) if self._height_at is not None else 0.0
        return pin.SE3(rz(yaw), np.array([p[0], p[1], ground]))

    def _ik_tick(self, data: mujoco.MjData) -> bool:
        """Move the arm targets one IK period toward the EE target; set the arm ctrl."""
        trunk = self._trunk(data)
        self._heading = self._heading_of(trunk)
        arm = self.arm
        # the targets stay within ARM_LEAD of the measured joints (a blocked arm, e.g.
        # pressing on the table, does not wind them up)
        q = data.qpos[self._qadr[12:18]]
        self.q_arm = q + np.clip(self.q_arm - q, -ARM_LEAD, ARM_LEAD)
        arm.update(self.q_arm, np.zeros(arm.nv))
        self.ee.target = trunk.actInv(self._heading * self.ee_rel)
        problem = self.ik.build()
        v = np.linalg.solve(problem.H, -problem.g)
        ok = True
        if not ((v >= problem.lb).all() and (v <= problem.ub).all()):
            sol = self.solver.solve(problem)
            ok = sol.ok
            v = sol.x if ok else np.zeros(arm.nv)
        self.q_arm = self.q_arm + v * self.ik_dt
        self._arm_ctrl(data)
        return ok

    def _arm_ctrl(self, data: mujoco.MjData) -> None:
        """Set the arm ctrl: the PD targets plus feed-forward torques as a ctrl offset.

        Feed-forward: MuJoCo's bias force (gravity, Coriolis) at the current state.
        """
        tau = data.qfrc_bias[self._arm_vadr]
        data.ctrl[self._act_arm] = self.q_arm + tau / self._arm_kp

    # ------------------------------------------------------------------ contract
    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand at ``(x, y, yaw)`` on the terrain, arm ready, gripper open, EE target here.

        ``non_full_body`` is accepted for the interface and ignored.
        """
        if self._model is None:
            raise RuntimeError("call bind() before reset()")
        x, y, yaw = self._planar_pose(base_xy_yaw)
        ground = float(self._height_at(x, y)) if self._height_at is not None else 0.0
        m = self._model
        qpos = data.qpos
        qpos[self._qadr[:12]] = leg_stand()
        qpos[self._qadr[12:18]] = ARM_READY
        qpos[self._gripper_qadr] = c.GRIPPER_OPEN
        a = self._free_q
        qpos[a : a + 3] = x, y, ground + c.STAND_BASE_HEIGHT
        qpos[a + 3 : a + 7] = np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw)
        data.qvel[self._vadr] = 0.0
        data.qvel[self._base_v : self._base_v + 6] = 0.0
        data.ctrl[:] = 0.0
        data.ctrl[self._act_leg] = leg_stand()
        data.ctrl[self._act_grip] = c.GRIPPER_OPEN
        self._grip_target = c.GRIPPER_OPEN
        self.q_arm = np.array(ARM_READY, dtype=float)
        mujoco.mj_forward(m, data)
        trunk = self._trunk(data)
        self._heading = self._heading_of(trunk)
        self.ee_rel = self._heading.actInv(pin.SE3(*self.ee_pose(data)[::-1]))
        self._arm_ctrl(data)
        self.solver.reset()  # no warm start carried over: episodes replay exactly
        self._ik_failures = 0

    def step(
        self, data: mujoco.MjData, command: NonPhasedCommand, duration: float
    ) -> LowLevelStatus:
        """Track ``command`` for ``duration`` [s]: arm IK every ``ik_dt``, PD in MuJoCo."""
        n = self._begin_step(command, duration, self._model is not None, NonPhasedCommand)
        m = self._model
        self.move_ee_target(command.ee_delta)
        data.ctrl[self._act_leg] = command.leg_targets
        goal = c.GRIPPER_CLOSED if command.close_gripper else c.GRIPPER_OPEN
        failures = 0
        done = 0
        while done < n:
            k = min(self._k, n - done)
            if not self._ik_tick(data):
                failures += 1
            self.ramp_gripper(data, goal, k)
            mujoco.mj_step(m, data, k)
            done += k
        mujoco.mj_forward(m, data)
        self._heading = self._heading_of(self._trunk(data))
        self._ik_failures += failures
        return self._end_step(data, {"ik_failures": failures}, "ik_failed" if failures else "")

    def move_ee_target(self, ee_delta: np.ndarray) -> None:
        """Add an EE delta (heading frame) to the target, kept in the reach set."""
        rel, d = self.ee_rel, np.asarray(ee_delta, dtype=float)
        p = clip_to_reach(rel.translation + d[:3], self._shoulder, self.reach)
        self.ee_rel = pin.SE3(pin.exp3(d[3:]) @ rel.rotation, p)

    def ramp_gripper(self, data: mujoco.MjData, goal: float, k: int) -> None:
        """Move the gripper target toward ``goal`` for ``k`` physics steps."""
        step = GRIPPER_SPEED * k * self.physics_dt
        self._grip_target += float(np.clip(goal - self._grip_target, -step, step))
        data.ctrl[self._act_grip] = self._grip_target

    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the EE target in the world (heading frame at the last step's end).

        Position (3,) [m] and rotation (3, 3).
        """
        t = self._heading * self.ee_rel
        return t.translation.copy(), t.rotation.copy()
