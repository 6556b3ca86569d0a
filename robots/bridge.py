"""State bridge between MuJoCo ``(qpos, qvel)`` and Pinocchio ``(q, v)``.

Joints are matched by name, never by index (the two engines may order them
differently). The free-flyer root needs two conversions:

- orientation: MuJoCo stores the quaternion as ``wxyz``, Pinocchio as ``xyzw``;
- velocity: MuJoCo's free-joint linear velocity is expressed in the *world* frame and its
  angular velocity in the *body* frame; Pinocchio expresses both in the body (local)
  frame. So ``v_lin_local = R^T v_lin_world`` with ``R`` the base orientation.

Continuous joints (Pinocchio ``nq = 2``: ``cos, sin``) map to one MuJoCo hinge angle.
The MuJoCo model may hold more than the robot (objects with their own free joints): the
bridge only reads and writes the robot's entries.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin

from wbc_qp import _compiled


@_compiled.njit
def _mujoco_to_pinocchio(qpos, qvel, index, q, v):
    """:meth:`StateBridge.to_pinocchio` into ``q``, ``v``.

    ``index`` (int64): the free joint's qpos and dof addresses (-1: none), the counts of
    plain, continuous and velocity maps, then the maps (Pinocchio index, MuJoCo index)
    one after the other (:meth:`StateBridge._make_index`).
    """
    free_q, free_v = index[0], index[1]
    n_q, n_c, n_v = index[2], index[3], index[4]
    o = 5
    q_pin, q_mj = index[o : o + n_q], index[o + n_q : o + 2 * n_q]
    o += 2 * n_q
    c_pin, c_mj = index[o : o + n_c], index[o + n_c : o + 2 * n_c]
    o += 2 * n_c
    v_pin, v_mj = index[o : o + n_v], index[o + n_v : o + 2 * n_v]
    if free_q >= 0:
        a, b = free_q, free_v
        w, x, y, z = qpos[a + 3], qpos[a + 4], qpos[a + 5], qpos[a + 6]
        q[0], q[1], q[2] = qpos[a], qpos[a + 1], qpos[a + 2]
        q[3], q[4], q[5], q[6] = x, y, z, w
        # R^T (R as mju_quat2Mat forms it from wxyz) applied to the world velocity
        ww, xx, yy, zz = w * w, x * x, y * y, z * z
        r00, r01, r02 = ww + xx - yy - zz, 2 * (x * y - w * z), 2 * (x * z + w * y)
        r10, r11, r12 = 2 * (x * y + w * z), ww - xx + yy - zz, 2 * (y * z - w * x)
        r20, r21, r22 = 2 * (x * z - w * y), 2 * (y * z + w * x), ww - xx - yy + zz
        u0, u1, u2 = qvel[b], qvel[b + 1], qvel[b + 2]
        v[0] = r00 * u0 + r10 * u1 + r20 * u2
        v[1] = r01 * u0 + r11 * u1 + r21 * u2
        v[2] = r02 * u0 + r12 * u1 + r22 * u2
        v[3], v[4], v[5] = qvel[b + 3], qvel[b + 4], qvel[b + 5]
    for i in range(n_q):
        q[q_pin[i]] = qpos[q_mj[i]]
    for i in range(n_c):
        angle = qpos[c_mj[i]]
        q[c_pin[i]] = math.cos(angle)
        q[c_pin[i] + 1] = math.sin(angle)
    for i in range(n_v):
        v[v_pin[i]] = qvel[v_mj[i]]


class StateBridge:
    """Convert robot states between a Pinocchio model and a MuJoCo model.

    Args:
        pin_model: the Pinocchio model.
        mj_model: a MuJoCo model holding a joint of the same name for every Pinocchio
            joint (the scene may hold more).
    """

    def __init__(self, pin_model: pin.Model, mj_model: mujoco.MjModel) -> None:
        self.pin_model = pin_model
        self.mj_model = mj_model
        self.nq_mj = mj_model.nq
        self.nv_mj = mj_model.nv
        self.free_q: int | None = None  # MuJoCo qpos address of the free joint
        self.free_v: int | None = None
        q_pin, q_mj, v_pin, v_mj, cont_pin, cont_mj = [], [], [], [], [], []
        for jid in range(1, pin_model.njoints):
            name = pin_model.names[jid]
            joint = pin_model.joints[jid]
            mj_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise ValueError(f"MuJoCo model has no joint named {name!r} (Pinocchio joint)")
            qadr, vadr = int(mj_model.jnt_qposadr[mj_id]), int(mj_model.jnt_dofadr[mj_id])
            jtype = mj_model.jnt_type[mj_id]
            if joint.shortname() == "JointModelFreeFlyer":
                if jtype != mujoco.mjtJoint.mjJNT_FREE:
                    raise ValueError(f"joint {name!r} is a free flyer in Pinocchio only")
                if joint.idx_q != 0:
                    raise ValueError("the free-flyer joint must be Pinocchio's root joint")
                self.free_q, self.free_v = qadr, vadr
                continue
            if joint.nv != 1:
                raise ValueError(f"joint {name!r}: only 1-dof joints besides the root")
            if joint.nq == 2:
                cont_pin.append(joint.idx_q)
                cont_mj.append(qadr)
            else:
                q_pin.append(joint.idx_q)
                q_mj.append(qadr)
            v_pin.append(joint.idx_v)
            v_mj.append(vadr)
        self._q_pin, self._q_mj = np.array(q_pin, int), np.array(q_mj, int)
        self._c_pin, self._c_mj = np.array(cont_pin, int), np.array(cont_mj, int)
        self._v_pin, self._v_mj = np.array(v_pin, int), np.array(v_mj, int)
        #: MuJoCo dof index of every Pinocchio velocity coordinate, in Pinocchio order.
        self.mj_dof_of_pin_v = np.empty(pin_model.nv, dtype=int)
        self.mj_dof_of_pin_v[self._v_pin] = self._v_mj
        if self.free_v is not None:
            self.mj_dof_of_pin_v[:6] = np.arange(self.free_v, self.free_v + 6)
        self._index = self._make_index()
        self._shapes = ((self.nq_mj,), (self.nv_mj,))
        #: Pinocchio velocity index driven by each MuJoCo joint actuator (-1: none).
        pin_v_of_mj_dof = {int(d): i for i, d in enumerate(self.mj_dof_of_pin_v)}
        self.actuator_pin_v = np.full(mj_model.nu, -1, dtype=int)
        for a in range(mj_model.nu):
            if mj_model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                dof = int(mj_model.jnt_dofadr[mj_model.actuator_trnid[a, 0]])
                self.actuator_pin_v[a] = pin_v_of_mj_dof.get(dof, -1)
        self._ctrl_a = np.flatnonzero(self.actuator_pin_v >= 0)  # actuators on robot joints
        self._ctrl_v = self.actuator_pin_v[self._ctrl_a]

    def _make_index(self) -> np.ndarray:
        """``_mujoco_to_pinocchio``'s index array (see there)."""
        head = [
            -1 if self.free_q is None else self.free_q,
            -1 if self.free_v is None else self.free_v,
            self._q_pin.size,
            self._c_pin.size,
            self._v_pin.size,
        ]
        maps = (self._q_pin, self._q_mj, self._c_pin, self._c_mj, self._v_pin, self._v_mj)
        return np.concatenate([np.array(head), *maps]).astype(np.int64)

    def _check(self, name: str, arr: np.ndarray, size: int) -> np.ndarray:
        arr = np.asarray(arr, dtype=float)
        if arr.shape != (size,):
            raise ValueError(f"{name} must have shape ({size},); got {arr.shape}")
        return arr

    def base_rotation(self, qpos: np.ndarray) -> np.ndarray:
        """Return the base rotation matrix (world from body) read from MuJoCo ``qpos``."""
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, qpos[self.free_q + 3 : self.free_q + 7])
        return mat.reshape(3, 3)

    def q_from_mujoco(self, qpos: np.ndarray) -> np.ndarray:
        """Return the Pinocchio configuration for MuJoCo ``qpos``."""
        qpos = self._check("qpos", qpos, self.nq_mj)
        q = np.zeros(self.pin_model.nq)
        if self.free_q is not None:
            a = self.free_q
            q[0:3] = qpos[a : a + 3]
            q[3:6] = qpos[a + 4 : a + 7]
            q[6] = qpos[a + 3]
        q[self._q_pin] = qpos[self._q_mj]
        q[self._c_pin] = np.cos(qpos[self._c_mj])
        q[self._c_pin + 1] = np.sin(qpos[self._c_mj])
        return q

    def v_from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Return the Pinocchio velocity for MuJoCo ``(qpos, qvel)``."""
        qvel = self._check("qvel", qvel, self.nv_mj)
        v = np.zeros(self.pin_model.nv)
        if self.free_v is not None:
            rot = self.base_rotation(self._check("qpos", qpos, self.nq_mj))
            a = self.free_v
            v[0:3] = rot.T @ qvel[a : a + 3]
            v[3:6] = qvel[a + 3 : a + 6]
        v[self._v_pin] = qvel[self._v_mj]
        return v

    def to_pinocchio(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return Pinocchio ``(q, v)`` for MuJoCo ``(qpos, qvel)`` (new arrays)."""
        if (
            _compiled.ENABLED
            and type(qpos) is np.ndarray
            and type(qvel) is np.ndarray
            and (qpos.shape, qvel.shape) == self._shapes
            and qpos.dtype == np.float64
            and qvel.dtype == np.float64
        ):  # the common case in one kernel; anything else takes the checked numpy path
            # (every entry of q and v is written: each Pinocchio joint has its map)
            q, v = np.empty(self.pin_model.nq), np.empty(self.pin_model.nv)
            _mujoco_to_pinocchio(qpos, qvel, self._index, q, v)
            return q, v
        return self.q_from_mujoco(qpos), self.v_from_mujoco(qpos, qvel)

    def to_mujoco(
        self,
        q: np.ndarray,
        v: np.ndarray | None = None,
        qpos: np.ndarray | None = None,
        qvel: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Write Pinocchio ``(q, v)`` into MuJoCo ``qpos``/``qvel`` (robot entries only).

        Args:
            q: Pinocchio configuration (its base quaternion is normalized on the way).
            v: Pinocchio velocity; zero if None.
            qpos: array to write into (e.g. ``data.qpos``); a new one from the model's
                ``qpos0`` if None. Entries of other bodies are left as they are.
            qvel: array to write into (e.g. ``data.qvel``); zeros if None.

        Returns:
            The ``(qpos, qvel)`` arrays written.
        """
        q = self._check("q", q, self.pin_model.nq)
        v = np.zeros(self.pin_model.nv) if v is None else self._check("v", v, self.pin_model.nv)
        if qpos is None:
            qpos = self.mj_model.qpos0.copy()
        if qvel is None:
            qvel = np.zeros(self.nv_mj)
        self._check("qpos", qpos, self.nq_mj)
        self._check("qvel", qvel, self.nv_mj)
        if self.free_q is not None:
            a = self.free_q
            quat = np.array([q[6], q[3], q[4], q[5]])
            norm = np.linalg.norm(quat)
            if not np.isfinite(norm) or norm < 1e-9:
                raise ValueError("q holds a zero or non-finite base quaternion")
            qpos[a : a + 3] = q[0:3]
            qpos[a + 3 : a + 7] = quat / norm
            rot = self.base_rotation(qpos)
            b = self.free_v
            qvel[b : b + 3] = rot @ v[0:3]
            qvel[b + 3 : b + 6] = v[3:6]
        qpos[self._q_mj] = q[self._q_pin]
        qpos[self._c_mj] = np.arctan2(q[self._c_pin + 1], q[self._c_pin])
        qvel[self._v_mj] = v[self._v_pin]
        return qpos, qvel

    def ctrl_from_tau(self, tau: np.ndarray, ctrl: np.ndarray | None = None) -> np.ndarray:
        """Map generalized forces ``tau`` (Pinocchio nv, in [N m] / [N]) to MuJoCo ``ctrl``.

        Each joint motor takes the entry of its joint (gear 1); actuators not on a robot
        joint are left as they are (zero in a new array).
        """
        if type(tau) is not np.ndarray or tau.shape != (self.pin_model.nv,):
            tau = self._check("tau", tau, self.pin_model.nv)
        ctrl = np.zeros(self.mj_model.nu) if ctrl is None else ctrl
        ctrl[self._ctrl_a] = tau[self._ctrl_v]
        return ctrl

    def actuated_ctrl_map(
        self, actuated_v: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Index arrays to write torques on the coordinates ``actuated_v`` into ``ctrl``.

        ``(ctrl_idx, tau_idx, zero_idx)``: ``ctrl[ctrl_idx] = tau[tau_idx]`` and
        ``ctrl[zero_idx] = 0`` do what :meth:`ctrl_from_tau` does with the full vector
        that holds ``tau`` (na,) at ``actuated_v`` and zeros elsewhere, in one step.
        """
        pos = {int(i): k for k, i in enumerate(np.asarray(actuated_v).reshape(-1))}
        joints = list(zip(self._ctrl_a.tolist(), self._ctrl_v.tolist(), strict=True))
        pairs = [(a, pos[i]) for a, i in joints if i in pos]
        zero = [a for a, i in joints if i not in pos]
        ctrl_idx = np.array([a for a, _ in pairs], dtype=np.int64)
        tau_idx = np.array([k for _, k in pairs], dtype=np.int64)
        return ctrl_idx, tau_idx, np.array(zero, dtype=np.int64)

    def velocity_map(self, qpos: np.ndarray) -> np.ndarray:
        """Return ``T`` (MuJoCo nv x Pinocchio nv) with ``qvel_robot = T @ v``.

        Useful to compare dynamics: ``M_pin = T.T @ M_mj @ T`` on the robot's dofs.
        """
        T = np.zeros((self.nv_mj, self.pin_model.nv))
        T[self.mj_dof_of_pin_v, np.arange(self.pin_model.nv)] = 1.0
        if self.free_v is not None:
            a = self.free_v
            T[a : a + 3, 0:3] = self.base_rotation(self._check("qpos", qpos, self.nq_mj))
        return T
