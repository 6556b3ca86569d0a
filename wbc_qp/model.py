"""RobotModel: a Pinocchio model with the quantities whole-body QPs need, updated per tick."""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from wbc_qp import _compiled, _kernels
from wbc_qp.exceptions import ConfigurationError

_BIG = 1e300
#: frames asked for their Jacobian (drift) from which one kernel computes them all per
#: update, instead of one Pinocchio call per frame (~1.4 us, ~2.1 us): a drift batch also
#: needs the joint Jacobians' rates (one ~4.5 us pass), so it starts at more frames
_BATCH_JACOBIANS = 2
_BATCH_DRIFTS = 3
_FLOAT = np.dtype(np.float64)


#: both frame batches filled (``RobotModel._batched``)
_BOTH = (True, True)


class RobotModel:
    """Wrap a Pinocchio model, fixed or floating base.

    Args:
        model: a ``pinocchio.Model``, or a URDF path (then ``floating_base`` decides the
            root joint).
        floating_base: only with a URDF path: add a free-flyer root.
        actuated_joints: names of the actuated joints (default: every joint but the free
            flyer). Limits are read from the model (i.e. from the URDF).

    After :meth:`update`, ``M``, ``nle`` (``C(q, v) v + g(q)``), the CoM, frame
    placements and Jacobians are current for ``(q, v)``. ``M`` and ``nle`` are
    Pinocchio's buffers, overwritten by the next update (copy them to keep them).
    """

    def __init__(
        self,
        model: pin.Model | str | Path,
        floating_base: bool = False,
        actuated_joints: Sequence[str] | None = None,
    ) -> None:
        if isinstance(model, (str, Path)):
            path = Path(model)
            if not path.is_file():
                raise ConfigurationError(
                    f"model must be a pinocchio.Model or a URDF path; {str(path)!r} is not a file"
                )
            root = pin.JointModelFreeFlyer() if floating_base else None
            model = (
                pin.buildModelFromUrdf(str(path), root)
                if root
                else pin.buildModelFromUrdf(str(path))
            )
        if not isinstance(model, pin.Model):
            raise ConfigurationError(
                f"model must be a pinocchio.Model or a URDF path; got {type(model).__name__}"
            )
        self.model = model
        self.data = model.createData()
        self.floating_base = (
            model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"
        )
        self.nq, self.nv = model.nq, model.nv
        self.n_base = 6 if self.floating_base else 0
        names = list(model.names)[1 + (1 if self.floating_base else 0) :]
        if actuated_joints is None:
            actuated_joints = names
        unknown = [j for j in actuated_joints if j not in names]
        if unknown:
            raise ConfigurationError(
                f"actuated_joints names unknown joints {unknown}; known: {names}"
            )
        self.actuated_joints = tuple(actuated_joints)
        idx = []
        for j in self.actuated_joints:
            joint = model.joints[model.getJointId(j)]
            idx.extend(range(joint.idx_v, joint.idx_v + joint.nv))
        #: velocity indices of the actuated dofs
        self.actuated_v = np.array(idx, dtype=int)
        self.na = len(idx)
        #: the same as a slice when the actuated dofs are contiguous (cheaper to index)
        self.actuated_index: slice | np.ndarray = self.actuated_v
        if idx and idx == list(range(idx[0], idx[-1] + 1)):
            self.actuated_index = slice(idx[0], idx[-1] + 1)
        #: joint-space limits over the velocity coordinates (nv); +-inf where none
        self.tau_max = self._clean(model.effortLimit.copy())
        self.v_max = self._clean(model.velocityLimit.copy())
        self.q_lower, self.q_upper = self._tangent_limits()
        self._a0 = np.zeros(self.nv)
        self.q = pin.neutral(model)
        self.v = np.zeros(self.nv)
        # 1-dof joints with one configuration entry: q index per velocity index
        pairs = [
            (model.joints[j].idx_v, model.joints[j].idx_q)
            for j in range(1, model.njoints)
            if model.joints[j].nq == 1 and model.joints[j].nv == 1
        ]
        self._scalar_v = np.array([p[0] for p in pairs], dtype=int)
        self._scalar_q = np.array([p[1] for p in pairs], dtype=int)
        #: counts calls to :meth:`update`; tasks use it to cache per-tick values
        self.tick = 0
        #: this update's frame Jacobians and drifts: the batches' own dicts (read only)
        #: or the ``_extra`` ones, which cache what Pinocchio computes outside a batch
        self._jac_extra: dict[int, np.ndarray] = {}
        self._drift_extra: dict[int, np.ndarray] = {}
        self._jac: dict[int, np.ndarray] = self._jac_extra
        self._frame_ids: dict[str, int] = {}
        self._drift: dict[int, np.ndarray] = self._drift_extra
        self._com_drift: np.ndarray | None = None
        self._masks: dict[int, np.ndarray] = {}
        self._dJ_tick = -1
        self._q_shape, self._v_shape = (self.nq,), (self.nv,)
        self._v_zero = np.zeros(self.nv)
        self._kinematics_only = False
        #: every frame's world placement as one (nframes, 12) array, see :meth:`frame_poses`:
        #: a view of Pinocchio's storage, else an array of our own refreshed per update
        view = _pose_view(self.data)
        self._poses_copied = view is None
        self._poses = np.zeros((model.nframes, 12)) if view is None else view
        # Frames asked for their Jacobian (drift) get it computed with every other such
        # frame's in one kernel at each update: their ids, supports and the buffers
        self._batch_jac = _FrameBatch(self.nv, model.nframes, jacobians=True)
        self._batch_drift = _FrameBatch(self.nv, model.nframes, jacobians=False)
        #: whether the last update filled the batches (Jacobians, drifts)
        self._batched = (False, False)
        #: the deferred frame batches' packed table (:meth:`_batches_table`), and the views
        #: of Pinocchio's joint Jacobians and their rates it points to
        self._batch_table: tuple[tuple | None, np.ndarray | None] = (None, None)
        self._joint_views: tuple[np.ndarray, np.ndarray] | None = None
        self._dynamics_views = (self.data.M, self.data.nle)
        #: batch sizes from which the batches are computed (a fused kernel lowers them to 1)
        self._batch_min = (_BATCH_JACOBIANS, _BATCH_DRIFTS)

    def __reduce_ex__(self, protocol: object) -> object:
        """Refuse to be copied or pickled (``copy.copy``, ``copy.deepcopy``, ``pickle``).

        A robot model and everything built on it (tasks, formulations, solvers,
        controllers) keep views of Pinocchio's storage and tables of array addresses for
        the compiled kernels; a copy would hold views of the original's memory and its
        kernels would read and write the original's arrays. Build a new model (and
        controller) instead: construction is cheap.
        """
        raise TypeError(
            "RobotModel cannot be copied or pickled (it holds views of Pinocchio's "
            "storage); build a new RobotModel and controller instead"
        )

    @classmethod
    def from_urdf(
        cls,
        path: str | Path,
        floating_base: bool = False,
        actuated_joints: Sequence[str] | None = None,
    ) -> RobotModel:
        """Build from a URDF file (a free-flyer root when ``floating_base``)."""
        return cls(path, floating_base=floating_base, actuated_joints=actuated_joints)

    @staticmethod
    def _clean(x: np.ndarray) -> np.ndarray:
        x[np.abs(x) >= _BIG] = np.inf
        x[x <= 0] = np.inf  # "0 = no limit" in some URDFs
        return x

    def _tangent_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Position limits per velocity coordinate (1-dof joints with nq == 1 only)."""
        lo = np.full(self.nv, -np.inf)
        hi = np.full(self.nv, np.inf)
        for jid in range(1, self.model.njoints):
            joint = self.model.joints[jid]
            if joint.nq == 1 and joint.nv == 1:
                a, b = (
                    self.model.lowerPositionLimit[joint.idx_q],
                    self.model.upperPositionLimit[joint.idx_q],
                )
                if abs(a) < _BIG and abs(b) < _BIG and b > a:
                    lo[joint.idx_v], hi[joint.idx_v] = a, b
        return lo, hi

    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """Return q as one value per velocity coordinate (NaN for base/multi-q joints)."""
        out = np.full(self.nv, np.nan)
        out[self._scalar_v] = q[self._scalar_q]
        return out

    def check_state(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return (q, v) as float arrays, raising if sizes or values are wrong."""
        if (
            _compiled.ENABLED
            and type(q) is np.ndarray
            and type(v) is np.ndarray
            and q.dtype == _FLOAT
            and v.dtype == _FLOAT
            and q.shape == self._q_shape
            and v.shape == self._v_shape
            and _kernels.all_finite2(q, v)
        ):
            return q, v  # the common case, checked in one kernel
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,):
            raise ConfigurationError(f"q must have shape ({self.nq},); got {q.shape}")
        if v.shape != (self.nv,):
            raise ConfigurationError(f"v must have shape ({self.nv},); got {v.shape}")
        if not (np.isfinite(q).all() and np.isfinite(v).all()):
            raise ConfigurationError("q and v must be finite")
        return q, v

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute kinematics, Jacobians, ``M``, ``nle`` and the CoM at ``(q, v)``.

        One ``computeAllTerms`` pass (joint Jacobians, ``M``, ``nle``, CoM position,
        velocity and Jacobian, joint accelerations at ``a = 0``) and the frame
        placements. Frame accelerations read afterwards are therefore at zero joint
        acceleration: the Jacobian drift terms ``dJ/dt v`` the tasks need.
        """
        self._update(q, v, False)

    def _update(self, q: np.ndarray, v: np.ndarray, defer: bool) -> np.ndarray | None:
        """:meth:`update`; with ``defer``, maybe all of it but the frame batches' kernel.

        Deferred (``defer`` and both batches run as one ``frame_batches`` call whose
        arguments pack): returns that call's packed table (``_kernels.FRAME_BATCHES_SPEC``,
        the velocity left out) for a caller's kernel to run first thing, or for
        :meth:`_fill_batches`; until then the batched Jacobians and drifts are stale.
        Otherwise the update is complete and the result None.
        """
        q, v = self.check_state(q, v)
        self.q, self.v = q, v
        m, d = self.model, self.data
        pin.computeAllTerms(m, d, q, v)
        pin.updateFramePlacements(m, d)
        # views of Pinocchio's storage, written in place by every pass (~1.4 us a fetch)
        self.M, self.nle = self._dynamics_views
        self.tick += 1
        self._com_drift = None
        self._dJ_tick = -1
        self._kinematics_only = False
        if self._poses_copied:
            self._copy_poses()
        return self._batch(drifts=True, defer=defer)

    def _fill_batches(self, table: np.ndarray) -> None:
        """Run the frame batches' kernel that :meth:`_update` deferred as ``table``."""
        _kernels.frame_batches_packed(table, self.v)

    def update_kinematics(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Compute frame placements and Jacobians only, at ``q`` (for differential IK).

        One ``computeJointJacobians`` pass and the frame placements, ~3x cheaper than
        :meth:`update`; ``M``, ``nle``, the CoM and the frame drifts are *not* updated
        (they keep the last :meth:`update`'s values). ``v`` (zeros if None) is stored.
        """
        if v is None:
            v = self._v_zero
        q, v = self.check_state(q, v)
        self.q, self.v = q, v
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)  # also the forward kinematics
        pin.updateFramePlacements(m, d)
        self.tick += 1
        self._com_drift = None
        self._kinematics_only = True
        if self._poses_copied:
            self._copy_poses()
        self._batch(drifts=False)

    def _copy_poses(self) -> None:
        """Fill :meth:`frame_poses`' own array from ``data.oMf`` (no view possible)."""
        for fid, placement in enumerate(self.data.oMf):
            row = self._poses[fid]
            row[:9] = placement.rotation.ravel(order="F")
            row[9:] = placement.translation

    def _batch(self, drifts: bool, defer: bool = False) -> np.ndarray | None:
        """Reset the per-tick caches; compute the batched frames' Jacobians (and drifts).

        Compiled only: one kernel (for both) from Pinocchio's joint Jacobians (and their time
        derivative) for every frame asked for before, instead of one Pinocchio call per
        frame and tick; a frame asked for the first time is computed by Pinocchio and
        joins the batch from the next update on. ``defer``: see :meth:`_update`.
        """
        jac, drift = self._batch_jac, self._batch_drift
        self._jac_extra.clear()
        self._drift_extra.clear()
        if not _compiled.ENABLED:
            self._jac, self._drift = self._jac_extra, self._drift_extra
            self._batched = (False, False)
            return None
        if jac.pending:
            jac.grow(self)
        if drifts and drift.pending:
            drift.grow(self)
        # a batch pays for itself from a few frames on: below, one Pinocchio call each
        least = self._batch_min
        jac_ok = jac.fids.shape[0] >= least[0]
        # (the joint Jacobians' rates are one more pass)
        drift_ok = drifts and drift.fids.shape[0] >= least[1]
        self._jac = jac.views if jac_ok else self._jac_extra
        self._drift = drift.views if drift_ok else self._drift_extra
        if jac_ok and drift_ok:  # one kernel for both
            self._batched = _BOTH
            if defer:
                deferred = self._batches_table()
                if deferred is not None:
                    return deferred
            _kernels.frame_batches(
                self.data.J,
                self.joint_jacobian_rates(),
                self._poses,
                jac.fids,
                jac.masks,
                jac.values,
                drift.fids,
                drift.masks,
                self.v,
                drift.values,
            )
            return None
        self._batched = (jac_ok, drift_ok)
        if jac_ok:
            _kernels.frame_jacobians(self.data.J, self._poses, jac.fids, jac.masks, jac.values)
        elif drift_ok:
            _kernels.frame_drifts(
                self.data.J,
                self.joint_jacobian_rates(),
                self._poses,
                drift.fids,
                drift.masks,
                self.v,
                drift.values,
            )
        return None

    def _batches_table(self) -> np.ndarray | None:
        """``frame_batches_packed``'s table for this update (None: it does not pack)."""
        if not _kernels._PACKABLE:
            return None
        # into data.dJ, which the kernel reads (joint_jacobian_rates less its return)
        pin.computeJointJacobiansTimeVariation(self.model, self.data, self.q, self.v)
        self._dJ_tick = self.tick
        epoch, table = self._batch_table
        if epoch is not None and epoch == (self._batch_jac.epoch, self._batch_drift.epoch):
            return table  # (the usual case: _batches_pack's table, kept)
        return self._batches_pack()

    def _batches_pack(self) -> np.ndarray | None:
        """Return the frame batches' packed table (``frame_batches_packed``), or None."""
        views = self._joint_views
        if views is None:
            # Pinocchio's joint Jacobians and their rates as views kept (its storage is
            # written in place by every pass, never moved): the table holds across ticks
            d = self.data
            views = (d.J, d.dJ)
            if _address(views[0]) != _address(d.J) or _address(views[1]) != _address(d.dJ):
                return None  # pragma: no cover - not views on this Pinocchio build
            self._joint_views = views
        jac, drift = self._batch_jac, self._batch_drift
        # the batches' arrays change with their epochs only; the views and poses never
        epoch = (jac.epoch, drift.epoch)
        if self._batch_table[0] != epoch:
            table = _kernels.pack(
                _kernels.FRAME_BATCHES_SPEC,
                (*views, self._poses, jac.fids, jac.masks, jac.values, drift.fids,
                 drift.masks, drift.values),
            )  # fmt: skip
            self._batch_table = (epoch, table)
        return self._batch_table[1]

    def _frame_batches(self) -> tuple | None:
        """Return this update's batched Jacobians and drifts for a fused kernel, or None.

        ``(J values (k, 6, nv), row per frame id, drift values (k, 6), row per frame id,
        epoch)``: a frame's row is -1 when it is not in the batch; ``epoch`` changes
        whenever a batch does. None when the last update did not fill both batches.
        """
        if not (self._batched[0] and self._batched[1]):
            return None
        jac, drift = self._batch_jac, self._batch_drift
        return jac.values, jac.rows, drift.values, drift.rows, (jac.epoch, drift.epoch)

    def _want_batches(self) -> None:
        """Batch every asked-for frame from the next update on, however few there are.

        For a fused kernel that reads only the batches: below the default sizes one
        Pinocchio call per frame is cheaper, but the kernel then cannot run at all.
        """
        self._batch_min = (1, 1)

    def joint_jacobian_rates(self) -> np.ndarray:
        """Time derivative of the joint Jacobians (6 x nv), world frame, at ``(q, v)``.

        Pinocchio's ``data.dJ``: with ``data.J`` (the joint Jacobians, world frame) a
        point ``p`` on a body moving the support's columns accelerates at
        ``dJ_lin v + (dJ_ang v) x p + w x p_dot`` when the joints do not. Computed on the
        first call after each :meth:`update` (one ``computeJointJacobiansTimeVariation``
        pass, ~2 us; it leaves the update's other quantities as they are).
        """
        if self._dJ_tick != self.tick:
            pin.computeJointJacobiansTimeVariation(self.model, self.data, self.q, self.v)
            self._dJ_tick = self.tick
        return self.data.dJ

    def com(self) -> np.ndarray:
        """Centre-of-mass position (3,) in [m], world frame (after :meth:`update`)."""
        return self.data.com[0]

    def com_velocity(self) -> np.ndarray:
        """Centre-of-mass velocity (3,) in [m/s], world frame."""
        return self.data.vcom[0]

    def com_jacobian(self) -> np.ndarray:
        """Centre-of-mass Jacobian (3 x nv), world axes."""
        return self.data.Jcom

    def com_drift(self) -> np.ndarray:
        """Centre-of-mass acceleration at zero joint acceleration (3,), world axes.

        Computed from the update's joint accelerations (no second kinematics pass) and
        cached until the next :meth:`update`.
        """
        if self._com_drift is None:
            if self._kinematics_only:
                raise ConfigurationError(
                    "com_drift needs update(q, v): the last update was update_kinematics"
                )
            pin.centerOfMass(self.model, self.data, pin.KinematicLevel.ACCELERATION, False)
            self._com_drift = self.data.acom[0].copy()
        return self._com_drift

    def frame_id(self, name: str) -> int:
        """Return the id of frame ``name`` (body frames first), or raise."""
        fid = self._frame_ids.get(name)
        if fid is None:
            fid = self._frame_ids[name] = self._find_frame(name)
        return fid

    def _find_frame(self, name: str) -> int:
        for ftype in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, None):
            if ftype is None:
                break
            if self.model.existFrame(name, ftype):
                return self.model.getFrameId(name, ftype)
        if not self.model.existFrame(name):
            raise ConfigurationError(f"frame {name!r} is not in the model")
        return self.model.getFrameId(name)

    def support_mask(self, fid: int) -> np.ndarray:
        """0/1 mask (nv,) of the velocity coordinates that move frame ``fid``."""
        mask = self._masks.get(fid)
        if mask is None:
            mask = np.zeros(self.nv)
            for jid in self.model.supports[self.model.frames[fid].parentJoint]:
                if jid > 0:
                    joint = self.model.joints[jid]
                    mask[joint.idx_v : joint.idx_v + joint.nv] = 1.0
            self._masks[fid] = mask
        return mask

    def frame_placement(self, fid: int) -> pin.SE3:
        """World placement of frame ``fid`` (after :meth:`update`)."""
        return self.data.oMf[fid]

    def frame_poses(self) -> np.ndarray:
        """Every frame's world placement as one (nframes, 12) array, current after an update.

        Row ``fid`` holds the rotation column by column (``R[r, c]`` at ``3 c + r``), then
        the translation (at 9..11); do not modify it. It is a read-only view of
        Pinocchio's own ``data.oMf`` (no copy) where that storage is one contiguous run
        of 12 doubles per frame, else an array filled from it at every update: the
        compiled kernels read placements from it instead of one ``data.oMf[fid]`` lookup
        (~2 us) each.
        """
        return self._poses

    def frame_jacobian(self, fid: int) -> np.ndarray:
        """6 x nv Jacobian of frame ``fid``, LOCAL_WORLD_ALIGNED (world-axes velocity).

        Cached until the next :meth:`update`; do not modify the returned array.
        """
        J = self._jac.get(fid)
        if J is None:
            J = self._jac_extra.get(fid)
            if J is None:
                J = pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)
                self._jac_extra[fid] = J
                if fid not in self._batch_jac.views:
                    self._batch_jac.pending.add(fid)
        return J

    def frame_drift(self, fid: int) -> np.ndarray:
        """Classical acceleration of frame ``fid`` at zero joint acceleration (6,), world axes.

        Cached until the next :meth:`update`; do not modify the returned array.
        """
        a = self._drift.get(fid)
        if a is None:
            a = self._drift_extra.get(fid)
        if a is None:
            if self._kinematics_only:
                raise ConfigurationError(
                    "frame_drift needs update(q, v): the last update was update_kinematics"
                )
            a = pin.getFrameClassicalAcceleration(
                self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED
            ).vector
            self._drift_extra[fid] = a
            if fid not in self._batch_drift.views:
                self._batch_drift.pending.add(fid)
        return a

    def frame_velocity(self, fid: int) -> np.ndarray:
        """Spatial velocity (linear, angular) of frame ``fid`` in world axes (6,)."""
        return pin.getFrameVelocity(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED).vector


class _FrameBatch:
    """Frames whose per-tick Jacobian (or drift) one kernel computes, and its buffers.

    ``values`` is (k, 6, nv) for Jacobians, (k, 6) for drifts; ``views`` maps each frame
    id to its row of ``values`` (the arrays :meth:`RobotModel.frame_jacobian` returns,
    overwritten by the next update). ``pending`` holds frames to add at the next update.
    """

    def __init__(self, nv: int, nframes: int, jacobians: bool) -> None:
        self.nv, self.jacobians = nv, jacobians
        #: each frame's row of ``values`` (-1: not in the batch), for the fused kernels
        self.rows = np.full(nframes, -1, dtype=np.int64)
        #: counts the changes of the batch (a caller's row lookups hold until it moves)
        self.epoch = 0
        self.fids = np.zeros(0, dtype=np.int64)
        self.masks = np.zeros((0, nv))
        self.values = np.zeros((0, 6, nv) if jacobians else (0, 6))
        self.views: dict[int, np.ndarray] = {}
        self.pending: set[int] = set()

    @property
    def size(self) -> int:
        """Number of frames in the batch."""
        return self.fids.shape[0]

    def grow(self, robot: RobotModel) -> None:
        """Add the pending frames (new buffers: arrays handed out before stay valid)."""
        new = sorted(self.pending - set(self.fids.tolist()))
        self.pending.clear()
        if not new:
            return
        fids = [*self.fids.tolist(), *new]
        self.fids = np.array(fids, dtype=np.int64)
        self.masks = np.array([robot.support_mask(f) for f in fids]).reshape(len(fids), self.nv)
        shape = (len(fids), 6, self.nv) if self.jacobians else (len(fids), 6)
        self.values = np.zeros(shape)
        self.views = {f: self.values[i] for i, f in enumerate(fids)}
        self.rows[:] = -1
        self.rows[self.fids] = np.arange(len(fids))
        self.epoch += 1


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


def _pose_view(data: pin.Data) -> np.ndarray | None:
    """Return a read-only (nframes, 12) view of ``data.oMf`` (frame placements), or None.

    Pinocchio keeps ``data.oMf`` as one array of ``SE3`` values: a column-major 3x3
    rotation then the translation, 12 doubles, back to back. The view is checked against
    every element's own rotation and translation arrays (their addresses and strides);
    any other layout gives ``None``. The view keeps ``data`` alive.
    """
    placements = data.oMf
    n = len(placements)
    if n == 0:
        return None
    base = _address(placements[0].rotation)
    for i in range(n):
        el = placements[i]
        R, t = el.rotation, el.translation
        if (
            _address(R) != base + 96 * i
            or _address(t) != base + 96 * i + 72
            or R.strides != (8, 24)
            or t.strides != (8,)
        ):
            return None
    buffer = (ctypes.c_double * (12 * n)).from_address(base)
    buffer.owner = data  # the memory is data's: the view must not outlive it
    view = np.frombuffer(buffer, dtype=float)
    view = view.reshape(n, 12)
    view.flags.writeable = False
    for i in range(n):
        el = placements[i]
        if not (
            np.array_equal(view[i, :9].reshape(3, 3, order="F"), el.rotation)
            and np.array_equal(view[i, 9:], el.translation)
        ):
            return None
    return view
