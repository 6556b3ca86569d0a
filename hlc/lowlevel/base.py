"""The low-level interface every backend implements: command, status and read-outs.

The high level talks to a low level only through :class:`LowLevel`: it builds the
backend's own MuJoCo scene, binds to it, resets the robot, steps it with a
:class:`LowLevelCommand` and reads the robot's state back from ``mujoco.MjData``. So the
environment and the training code are identical across backends.

Read-outs are computed from ``data`` alone (joint order
:data:`robots.b1z1.constants.ACTUATED_JOINTS`) and are valid after :meth:`LowLevel.reset`
and :meth:`LowLevel.step`, which leave ``data`` forwarded (``mj_forward``).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import ClassVar

import mujoco
import numpy as np

from robots.b1z1 import constants as c
from robots.b1z1 import gripper as gp
from robots.b1z1.model import Scene

#: Command ranges: forward velocity in [m/s], yaw rate in [rad/s].
V_X_RANGE = (-0.6, 0.6)
YAW_RATE_RANGE = (-1.0, 1.0)
#: Frame whose pose :meth:`LowLevel.ee_pose` reports and the EE command moves: the
#: gripper's fixed part (the upper jaw's motion does not move it).
EE_SITE = c.GRIPPER_STATOR_FRAME
#: Arm joint angles [rad] both backends reset to: the EE 0.57 m ahead of the base and
#: 0.88 m above the ground, fingers pitched ~33 deg down, every joint away from its
#: limits (the SRDF home pose folds the arm into a singular corner on two joint limits,
#: out of which a differential IK cannot unfold it).
ARM_READY = (0.0, 1.2, -0.6, 0.0, 0.0, 0.0)
#: Point between the jaw pads in the :data:`EE_SITE` frame, [m]: halfway along the pads
#: (palm front to tips) and halfway up the design gap (see robots.b1z1.gripper).
GRASP_POINT = (
    0.5 * (gp.PALM_FRONT_X + gp.TIP_X),
    0.0,
    gp.LOWER_PAD_Z + 0.5 * gp.GripperParams().parallel_gap,
)
#: Fall rule: base origin below this height in [m] above the terrain under it, or base
#: z axis tilted more than this angle in [rad] from the world's vertical.
FALL_HEIGHT = 0.22
FALL_TILT = 1.0


def _finite_scalar(name: str, value: float) -> float:
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite; got {value!r}")
    return x


@dataclass(frozen=True, eq=False)
class LowLevelCommand:
    """One high-level 9-D command (EE pose delta, v_x, yaw rate, gripper), validated on creation.

    Attributes:
        ee_delta: (6,) translation in [m] and rotation vector in [rad], in the command
            (heading) frame; accumulated into the end-effector target.
        v_x: forward velocity in [m/s], clipped to :data:`V_X_RANGE`.
        yaw_rate: yaw rate in [rad/s], clipped to :data:`YAW_RATE_RANGE`.
        gripper: in [0, 1] (clipped); >= 0.5 closes the gripper.

    Non-finite values raise ``ValueError`` naming the field. Compare commands with
    :meth:`as_array` (the array field makes field-wise ``==`` ambiguous).
    """

    ee_delta: np.ndarray = field(default_factory=lambda: np.zeros(6))
    v_x: float = 0.0
    yaw_rate: float = 0.0
    gripper: float = 0.0

    def __post_init__(self) -> None:
        d = np.array(self.ee_delta, dtype=float).reshape(-1)
        if d.shape != (6,):
            raise ValueError(f"ee_delta must have shape (6,); got {np.shape(self.ee_delta)}")
        if not np.isfinite(d).all():
            raise ValueError(f"ee_delta must be finite; got {d.tolist()}")
        d.flags.writeable = False
        object.__setattr__(self, "ee_delta", d)
        v_x = _finite_scalar("v_x", self.v_x)
        yaw_rate = _finite_scalar("yaw_rate", self.yaw_rate)
        gripper = _finite_scalar("gripper", self.gripper)
        object.__setattr__(self, "v_x", min(max(v_x, V_X_RANGE[0]), V_X_RANGE[1]))
        object.__setattr__(
            self, "yaw_rate", min(max(yaw_rate, YAW_RATE_RANGE[0]), YAW_RATE_RANGE[1])
        )
        object.__setattr__(self, "gripper", min(max(gripper, 0.0), 1.0))

    @property
    def close_gripper(self) -> bool:
        """Whether the command closes the gripper (``gripper >= 0.5``)."""
        return self.gripper >= 0.5

    @property
    def moving(self) -> bool:
        """Whether the base is told to move (``|v_x|`` or ``|yaw_rate|`` above 0.02)."""
        return abs(self.v_x) > 0.02 or abs(self.yaw_rate) > 0.02

    def as_array(self) -> np.ndarray:
        """Return the 9-vector ``[ee_delta (6), v_x, yaw_rate, gripper]`` (clipped values)."""
        return np.concatenate((self.ee_delta, [self.v_x, self.yaw_rate, self.gripper]))

    @classmethod
    def from_array(cls, action: np.ndarray) -> LowLevelCommand:
        """Build from a 9-vector ``[ee_delta (6), v_x, yaw_rate, gripper]``."""
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (9,):
            raise ValueError(f"action must have shape (9,); got {np.shape(action)}")
        return cls(a[:6], a[6], a[7], a[8])


@dataclass
class LowLevelStatus:
    """What one :meth:`LowLevel.step` reports.

    Attributes:
        ok: True when the backend tracked the command as designed.
        status: ``"ok"``, ``"qp_failed"`` (a QP failed at least once; the backend used
            its safe fallback), ``"ik_failed"`` (kinematic backend: the IK QP failed, the
            posture was held) or ``"fallen"``.
        info: backend diagnostics: failure counts, ``body_contact`` (the trunk or a leg
            touches something at the step's end, see :meth:`LowLevel.body_contact`).
    """

    ok: bool
    status: str
    info: dict = field(default_factory=dict)


class LowLevel(ABC):
    """A low-level controller of the B1 + Z1 in its own MuJoCo scene variant.

    Subclasses set :attr:`name` and :attr:`physics_dt` and implement :meth:`build_scene`,
    :meth:`bind`, :meth:`reset`, :meth:`step` and :meth:`ee_target`. Read-outs are shared
    and need :meth:`_bind_readouts` to have been called (from :meth:`bind`).
    """

    name: ClassVar[str]
    physics_dt: float
    """Physics step in [s]."""

    # ------------------------------------------------------------------ contract
    @abstractmethod
    def build_scene(
        self, terrain: str, table_height: float, object_category: str | None, seed: int
    ) -> Scene:
        """Return this backend's MuJoCo scene (same terrain/table/object as ``build_scene``)."""

    @abstractmethod
    def bind(self, scene: Scene) -> None:
        """(Re)bind to a compiled scene's model; set-up is cached per model."""

    @abstractmethod
    def reset(
        self,
        data: mujoco.MjData,
        base_xy_yaw: tuple[float, float, float],
        non_full_body: bool = False,
    ) -> None:
        """Stand the robot at planar pose ``(x [m], y [m], yaw [rad])`` on the terrain.

        Zero velocity, command frame at that pose, end-effector target at the current
        end-effector pose; ``data`` is forwarded afterwards.
        """

    @abstractmethod
    def step(
        self, data: mujoco.MjData, command: LowLevelCommand, duration: float
    ) -> LowLevelStatus:
        """Advance ``round(duration / physics_dt)`` physics steps tracking ``command``."""

    @abstractmethod
    def ee_target(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the accumulated end-effector target: position (3,) [m], rotation (3, 3)."""

    # ------------------------------------------------------------------ actions
    #: Size of the high level's normalized action; the phased backends take the
    #: 9-D command. A backend with another action space (the non-phased ablation)
    #: overrides :attr:`action_dim`, :meth:`command_from_action` and :meth:`hold_command`.
    action_dim: ClassVar[int] = 9
    #: Scale from a normalized action component in [-1, 1] to the 9-D command: EE deltas
    #: +-2 cm and +-0.06 rad per step, v_x +-0.6 m/s, yaw rate +-1 rad/s, gripper.
    ACTION_SCALE: ClassVar[np.ndarray] = np.array(
        [0.02, 0.02, 0.02, 0.06, 0.06, 0.06, 0.6, 1.0, 1.0]
    )

    def command_from_action(self, action: np.ndarray):
        """Return the command of a normalized action (clipped to [-1, 1]).

        Phased backends: ``LowLevelCommand`` with the EE delta, v_x and yaw rate scaled by
        :attr:`ACTION_SCALE`; the gripper closes when the last component is > 0.
        """
        # np.minimum/np.maximum: np.clip's values, ~5 us cheaper
        x = np.minimum(np.maximum(np.asarray(action, dtype=float), -1.0), 1.0) * self.ACTION_SCALE
        return LowLevelCommand(
            ee_delta=x[:6], v_x=float(x[6]), yaw_rate=float(x[7]), gripper=float(x[8] > 0.0)
        )

    def hold_command(self, command):
        """Return ``command`` with its one-shot parts (the EE delta) removed.

        Used when one high-level step is run as several low-level slices (rendering):
        the delta must count once.
        """
        return LowLevelCommand(np.zeros(6), command.v_x, command.yaw_rate, command.gripper)

    # ------------------------------------------------------------------ helpers
    def n_steps(self, duration: float) -> int:
        """Return ``round(duration / physics_dt)``, checking ``duration`` is finite, >= 0."""
        duration = float(duration)
        if not (math.isfinite(duration) and duration >= 0):
            raise ValueError(f"duration must be finite and >= 0; got {duration}")
        return round(duration / self.physics_dt)

    def _begin_step(
        self, command, duration: float, ready: bool, kind: type = LowLevelCommand
    ) -> int:
        """Check a :meth:`step` call; return its number of physics steps.

        Raises ``TypeError`` unless ``command`` is a ``kind``, ``RuntimeError`` unless the
        backend is ``ready`` (bound and reset), ``ValueError`` for a bad ``duration``.
        """
        if not isinstance(command, kind):
            raise TypeError(f"command must be a {kind.__name__}; got {type(command).__name__}")
        if not ready:
            raise RuntimeError("call bind() and reset() before step()")
        return self.n_steps(duration)

    def _end_step(self, data: mujoco.MjData, info: dict, failure: str = "") -> LowLevelStatus:
        """Return a step's status: ``fallen`` first, then ``failure`` if set, else ``ok``.

        Adds ``body_contact`` (:meth:`body_contact`) to ``info``.
        """
        info["body_contact"] = self.body_contact(data)
        if self.fallen(data):
            return LowLevelStatus(False, "fallen", info)
        if failure:
            return LowLevelStatus(False, failure, info)
        return LowLevelStatus(True, "ok", info)

    def _check_timestep(self, model: mujoco.MjModel) -> None:
        """Raise ``ValueError`` unless ``model``'s timestep is :attr:`physics_dt`."""
        if abs(model.opt.timestep - self.physics_dt) > 1e-12:
            raise ValueError(
                f"scene timestep {model.opt.timestep} differs from physics_dt {self.physics_dt}"
            )

    @staticmethod
    def _planar_pose(base_xy_yaw: tuple[float, float, float]) -> tuple[float, float, float]:
        """Return ``(x, y, yaw)`` as floats, raising ``ValueError`` unless all finite."""
        x, y, yaw = (float(v) for v in base_xy_yaw)
        if not np.isfinite([x, y, yaw]).all():
            raise ValueError(f"base_xy_yaw must be finite; got {base_xy_yaw}")
        return x, y, yaw

    def _bind_readouts(self, scene: Scene) -> None:
        """Cache the MuJoCo addresses the read-outs use (joint, body and site ids)."""
        m = scene.model
        joints = [m.joint(j) for j in c.ACTUATED_JOINTS]
        self._qadr = np.array([int(j.qposadr[0]) for j in joints])
        self._vadr = np.array([int(j.dofadr[0]) for j in joints])
        self._gripper_qadr = int(m.joint(c.GRIPPER_JOINT).qposadr[0])
        self._base_body = m.body(c.BASE_BODY).id
        self._ee_site = m.site(EE_SITE).id
        self._height_at = scene.info.terrain.height_at if scene.info is not None else None
        self._vel6 = np.zeros(6)
        # trunk, leg and foot geoms touching anything but the terrain: "body contacts"
        names = [m.geom(i).name for i in range(m.ngeom)]
        self._body_geom = np.array(
            [n == "trunk_0" or n.split("_")[0] in c.LEGS for n in names] + [False]
        )
        terrain = set(scene.info.terrain.geom_names) if scene.info is not None else set()
        self._terrain_geom = np.array([n in terrain for n in names] + [False])
        # body_contact's rule as a table over geom kinds (body + 2 * terrain): a pair hits
        # when one geom is a body geom and the other neither a body nor a terrain geom
        self._geom_kind = self._body_geom + 2 * self._terrain_geom.astype(int)
        body, terrain = np.array([0, 1, 0, 1], bool), np.array([0, 0, 1, 1], bool)
        b0, b1, t0, t1 = body[:, None], body[None, :], terrain[:, None], terrain[None, :]
        self._body_hit = (b0 & ~t1 & ~b1) | (b1 & ~t0 & ~b0)

    # ------------------------------------------------------------------ read-outs
    def joint_state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Return joint positions (19,) [rad] and velocities (19,) [rad/s]."""
        return data.qpos[self._qadr].copy(), data.qvel[self._vadr].copy()

    def base_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Return the base position (3,) [m] and quaternion (4,) ``wxyz``, world frame."""
        b = self._base_body
        return data.xpos[b].copy(), data.xquat[b].copy()

    def base_velocity(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Return the base linear (3,) [m/s] and angular (3,) [rad/s] velocity, base frame."""
        mujoco.mj_objectVelocity(
            data.model,
            data,
            mujoco.mjtObj.mjOBJ_XBODY,  # the body frame (mjOBJ_BODY: inertial frame)
            self._base_body,
            self._vel6,
            1,
        )
        return self._vel6[3:].copy(), self._vel6[:3].copy()

    def ee_pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Return the end-effector (:data:`EE_SITE`) position (3,) [m] and rotation (3, 3)."""
        s = self._ee_site
        return data.site_xpos[s].copy(), data.site_xmat[s].reshape(3, 3).copy()

    def grasp_point(self, data: mujoco.MjData) -> np.ndarray:
        """Return the world position (3,) [m] of :data:`GRASP_POINT`, between the jaws."""
        s = self._ee_site
        return data.site_xpos[s] + data.site_xmat[s].reshape(3, 3) @ np.asarray(GRASP_POINT)

    def gripper_opening(self, data: mujoco.MjData) -> float:
        """Return the gripper opening in [0, 1]: 0 closed, 1 at ``constants.GRIPPER_OPEN``."""
        q = float(data.qpos[self._gripper_qadr])
        return min(max((q - c.GRIPPER_CLOSED) / (c.GRIPPER_OPEN - c.GRIPPER_CLOSED), 0.0), 1.0)

    def body_contact(self, data: mujoco.MjData) -> bool:
        """Return whether the trunk, a leg or a foot touches anything but the terrain.

        For example the robot walked into the table or pushes the object with a leg.
        """
        if data.ncon == 0:
            return False
        g = data.contact.geom  # (ncon, 2); -1 for flex contacts, hence the padded last row
        kind = self._geom_kind[g]
        return bool(self._body_hit[kind[:, 0], kind[:, 1]].any())

    def fallen(self, data: mujoco.MjData) -> bool:
        """Return whether the robot has fallen.

        Rule: the base origin is less than :data:`FALL_HEIGHT` above the terrain under it,
        or the base z axis is tilted more than :data:`FALL_TILT` from the vertical.
        """
        b = self._base_body
        x, y, z = data.xpos[b]
        ground = float(self._height_at(x, y)) if self._height_at is not None else 0.0
        tilt_cos = float(data.xmat[b][8])  # world z component of the base z axis
        return bool(z - ground < FALL_HEIGHT or tilt_cos < math.cos(FALL_TILT))
