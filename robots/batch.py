"""Many B1 + Z1 simulations at once, stepped on threads by ``mujoco.batch.Batch``.

:class:`SceneBatch` is a thin layer over MuJoCo 4's ``mujoco.batch.Batch``: it numbers
the simulations ``0 .. N-1``, resets them to the ``stand`` keyframe, writes controls,
steps them on ``nthread`` threads and sets per-simulation physical parameters.

**Groups.** A ``Batch`` runs many copies of *one* compiled model. Parameters that keep
the model's structure are made per-simulation with ``Batch.expand`` (then
``Batch.set_const`` recomputes what ``mj_setConst`` derives from them). A different
terrain, object category or object shape (the scene ``seed``) changes the model's
structure (mesh and height-field sizes, bounding-volume hierarchies, the object's
joint), and ``Batch.set_models`` refuses models whose meshes differ in size. So the
simulations are grouped by their structural key :attr:`SimConfig.key`, one
``robots.b1z1.Scene`` is compiled and one ``Batch`` is run per group, and the groups
are stepped one after another (each on all ``nthread`` threads). Many distinct keys
make many small batches (each with its own pool of ``nthread`` threads, idle while the
others step): draw object shapes from a small pool of seeds and vary the rest with the
setters below.

**Indexing.** ``SimGroup.ids`` holds the global indices of a group's simulations in
increasing order; the group's ``Batch`` numbers them ``0 .. len(ids)-1`` in that order.
The global views :attr:`SceneBatch.qpos`, :attr:`~SceneBatch.qvel`,
:attr:`~SceneBatch.ctrl`, :attr:`~SceneBatch.sensordata`, :attr:`~SceneBatch.time` and
:meth:`SceneBatch.get` return *fresh* ``(N, ...)`` copies assembled from the groups when
called (writing into them changes nothing; write with :meth:`SceneBatch.set`). They
raise ``ValueError`` if the groups' field sizes differ (a scene without an object has a
smaller ``nq``); then use the live per-group arrays ``group.batch.bind(name)``, indexed
locally. As with ``mj_step``, derived fields (sensordata, xpos, ...) describe the state
before the last substep; fields other than those named in ``outputs`` are registered on
first use and read zero until the next call.

**Per-simulation parameters** (always relative to the compiled scene's values, so a
setter called twice with the same value gives the same model):

- trunk mass ``m = scale * m0 + payload``; the trunk inertia is ``I0 * m / m0`` (the
  radius of gyration is kept) and its centre of mass is ``ipos0 + com_offset``
  (``body_mass``, ``body_inertia``, ``body_ipos`` of body ``base``);
- friction: the sliding friction of the terrain and table geoms, of the object geoms and
  of the four foot geoms is ``scale * mu0`` (``geom_friction[:, 0]``). The feet are
  included because they carry ``priority=1``: MuJoCo takes a contact's friction from the
  higher-priority geom, so scaling the terrain alone would not change the feet's grip.
  The gripper pads keep theirs (see ``GripperParams``);
- table height: the geoms of the ``table`` body move up by ``height -
  scene.table_height`` (``geom_pos``), except boxes that reach into the ground (the
  pedestal), which stretch so that their bottom stays put (``geom_size``, ``geom_pos``;
  ``set_const`` recomputes ``geom_rbound``, ``geom_aabb`` and the bounding-volume
  hierarchy); the object's ``stand`` keyframe height (``key_qpos``) moves with the table
  if the object starts on it;
- object mass: ``body_mass`` of the object body, inertia scaled with it.

Model changes act from the next step; call :meth:`SceneBatch.reset` to start the changed
simulations from the stand pose (with the object on the moved table).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
from mujoco.batch import Batch

from robots.b1z1 import Scene, foot_geom_ids
from robots.b1z1 import constants as c
from robots.validation import check_int, check_range, check_seed

#: Derived fields registered up front, so they are valid after the first reset.
DEFAULT_OUTPUTS = ("sensordata",)
#: Name of the table's body in ``robots.scene`` scenes.
TABLE_BODY = "table"
#: Allowed values of each parameter: (low, high, low excluded); None is unbounded.
_LIMITS = {
    "base_mass_scale": (0.0, None, True),
    "payload": (0.0, None, False),
    "com_offset": (None, None, False),
    "friction_scale": (0.0, None, True),
    "table_height": (0.0, 0.6, False),
    "object_mass": (0.0, None, True),
}


@dataclass(frozen=True)
class SimConfig:
    """The scene of one simulation, as the arguments of ``robots.b1z1.build_scene``."""

    terrain: str = "plane"
    """One of ``robots.scene.TERRAINS``."""
    table_height: float = 0.3
    """Table-top height in [m], in [0, 0.6]; 0 means no table (a structural change)."""
    object_category: str | None = "cuboidal"
    """One of ``robots.scene.OBJECT_CATEGORIES``, or None for no object."""
    seed: int = 0
    """Seeds the terrain and the object's shape: a structural change."""

    def __post_init__(self) -> None:
        check_range("table_height", self.table_height, 0.0, 0.6)
        check_seed("seed", self.seed)

    @property
    def key(self) -> tuple:
        """What needs a separately compiled model: (terrain, has table, object, seed)."""
        return (self.terrain, self.table_height > 0.0, self.object_category, self.seed)


@dataclass(frozen=True)
class RandomizationRanges:
    """Uniform ranges :meth:`SceneBatch.randomize` draws from; None keeps the nominal."""

    base_mass_scale: tuple[float, float] | None = (0.9, 1.1)
    """Factor on the trunk mass and inertia, > 0."""
    payload: tuple[float, float] | None = (0.0, 5.0)
    """Mass added to the trunk in [kg], >= 0."""
    com_offset: tuple[float, float] | None = (-0.03, 0.03)
    """Offset of the trunk's centre of mass in [m], drawn per axis (trunk frame)."""
    friction_scale: tuple[float, float] | None = (0.6, 1.4)
    """Factor on the sliding friction of terrain, table, object and feet, > 0."""
    table_height: tuple[float, float] | None = None
    """Table-top height in [m], within [0, 0.6]; simulations without a table keep none."""
    object_mass: tuple[float, float] | None = None
    """Object mass in [kg], > 0; simulations without an object keep none."""


class SimParams(NamedTuple):
    """Per-simulation parameters, one row per simulation (NaN where not applicable)."""

    base_mass_scale: np.ndarray  # (N,)
    payload: np.ndarray  # (N,) in [kg]
    com_offset: np.ndarray  # (N, 3) in [m]
    friction_scale: np.ndarray  # (N,)
    table_height: np.ndarray  # (N,) in [m], NaN without a table
    object_mass: np.ndarray  # (N,) in [kg], NaN without an object


class SimGroup(NamedTuple):
    """Simulations that share one compiled scene and one ``mujoco.batch.Batch``."""

    key: tuple
    scene: Scene
    batch: Batch
    ids: np.ndarray  # global indices, increasing; local index k is ids[k]


def actuator_joint_addresses(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Return the ``qpos`` and ``qvel`` addresses of each actuator's joint, (nu,) each."""
    if np.any(model.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT):
        raise ValueError("every actuator must drive a joint (mjTRN_JOINT)")
    joints = model.actuator_trnid[:, 0]
    return model.jnt_qposadr[joints].copy(), model.jnt_dofadr[joints].copy()


class _Layout:
    """What the parameter setters write in one compiled scene, and its nominal values."""

    def __init__(self, scene: Scene) -> None:
        m = self.model = scene.model
        self.key_id = _named(m, mujoco.mjtObj.mjOBJ_KEY, c.STAND_KEY, "keyframe")
        self.base = _named(m, mujoco.mjtObj.mjOBJ_BODY, c.BASE_BODY, "body")
        free = [
            b
            for b in range(1, m.nbody)
            if m.body_parentid[b] == 0
            and b != self.base
            and m.body_jntnum[b] > 0
            and m.jnt_type[m.body_jntadr[b]] == mujoco.mjtJoint.mjJNT_FREE
        ]
        if len(free) > 1:
            raise ValueError(f"the scene holds {len(free)} free bodies besides the robot")
        self.obj = free[0] if free else None
        # Table: its geoms move up by dz, but boxes reaching into the ground stretch.
        self.height0 = scene.table_height
        table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TABLE_BODY)
        self.has_table = self.height0 > 0.0 and table >= 0
        geoms = np.flatnonzero(m.geom_bodyid == table) if self.has_table else np.zeros(0, int)
        z0 = m.body_pos[table, 2] if self.has_table else 0.0
        bottom = z0 + m.geom_pos[geoms, 2] - m.geom_size[geoms, 2]
        grounded = (m.geom_type[geoms] == mujoco.mjtGeom.mjGEOM_BOX) & (bottom < 0.0)
        self.table_moved, self.table_stretched = geoms[~grounded], geoms[grounded]
        # Friction: static colliding geoms (terrain, table), the object's, the feet.
        colliding = (m.geom_contype | m.geom_conaffinity) != 0
        static = m.body_weldid[m.geom_bodyid] == 0
        on_obj = m.body_rootid[m.geom_bodyid] == (-1 if self.obj is None else self.obj)
        is_foot = np.isin(np.arange(m.ngeom), foot_geom_ids(m))
        self.friction_geoms = np.flatnonzero(colliding & (static | on_obj | is_foot))
        # The object's keyframe height moves with the table if it starts on it.
        self.obj_z = None
        if self.obj is not None and self.has_table:
            z = int(m.jnt_qposadr[m.body_jntadr[self.obj]]) + 2
            if m.key_qpos[self.key_id, z] >= self.height0 - 1e-3:
                self.obj_z = z

    def write(self, batch: Batch, local: np.ndarray, p: SimParams) -> None:
        """Write the parameter rows ``p`` into simulations ``local`` of ``batch``."""
        m = self.model
        mass0 = m.body_mass[self.base]
        mass = p.base_mass_scale * mass0 + p.payload
        self._set_mass(batch, local, self.base, mass)
        batch.expand("body_ipos")[local, self.base] = m.body_ipos[self.base] + p.com_offset
        mu = batch.expand("geom_friction")
        g = self.friction_geoms
        mu[local[:, None], g, 0] = p.friction_scale[:, None] * m.geom_friction[g, 0]
        if self.has_table:
            dz = (p.table_height - self.height0)[:, None]
            pos, size = batch.expand("geom_pos"), batch.expand("geom_size")
            g = self.table_moved
            pos[local[:, None], g, 2] = m.geom_pos[g, 2] + dz
            g = self.table_stretched
            half = m.geom_size[g, 2] + dz / 2
            if np.any(half <= 0.0):
                raise ValueError("height is too low for the table's grounded geoms")
            pos[local[:, None], g, 2] = m.geom_pos[g, 2] + dz / 2
            size[local[:, None], g, 2] = half
            if self.obj_z is not None:
                z0 = m.key_qpos[self.key_id, self.obj_z]
                batch.expand("key_qpos")[local, self.key_id, self.obj_z] = z0 + dz[:, 0]
        if self.obj is not None:
            self._set_mass(batch, local, self.obj, p.object_mass)
        batch.set_const(local)

    def _set_mass(self, batch: Batch, local: np.ndarray, body: int, mass: np.ndarray) -> None:
        """Set a body's mass in [kg], scaling its nominal inertia by the same ratio."""
        m = self.model
        batch.expand("body_mass")[local, body] = mass
        ratio = (mass / m.body_mass[body])[:, None]
        batch.expand("body_inertia")[local, body] = m.body_inertia[body] * ratio


def _named(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str, what: str) -> int:
    i = mujoco.mj_name2id(model, kind, name)
    if i < 0:
        raise ValueError(f"the scene has no {what} named {name!r}")
    return i


def _default_build(config: SimConfig) -> Scene:
    from robots.b1z1 import build_scene

    return build_scene(config.terrain, config.table_height, config.object_category, config.seed)


class SceneBatch:
    """N B1 + Z1 simulations, stepped in parallel; see the module docstring.

    Args:
        scenes: one compiled ``robots.b1z1.Scene`` run ``nsim`` times, or one
            :class:`SimConfig` per simulation (grouped by :attr:`SimConfig.key`).
        nsim: number of simulations (>= 1); required with a Scene, and with configs
            either None or ``len(scenes)``.
        nthread: threads each group's batch steps on (>= 1); default: all CPUs.
        build: compiles a config's scene (default ``robots.b1z1.build_scene``); a
            group's scene is built from its first config.
        persistent: keep one MjData per simulation (see ``mujoco.batch.Batch``).
        outputs: derived MjData fields to register up front.
    """

    def __init__(
        self,
        scenes: Scene | Sequence[SimConfig],
        nsim: int | None = None,
        nthread: int | None = None,
        *,
        build: Callable[[SimConfig], Scene] = _default_build,
        persistent: bool = False,
        outputs: Sequence[str] = DEFAULT_OUTPUTS,
    ) -> None:
        if nthread is None:
            nthread = os.cpu_count() or 1
        nthread = check_int("nthread", nthread, 1)
        if isinstance(scenes, Scene):
            if nsim is None:
                raise ValueError("nsim must be given with a Scene")
            nsim = check_int("nsim", nsim, 1)
            key = (scenes.terrain, scenes.table_height > 0.0, scenes.object_category, scenes.seed)
            plan = [(key, scenes, np.arange(nsim), np.full(nsim, scenes.table_height))]
        else:
            configs = list(scenes)
            if not all(isinstance(x, SimConfig) for x in configs):
                raise ValueError("scenes must be a Scene or a sequence of SimConfig")
            check_int("len(scenes)", len(configs), 1)
            if nsim is not None and check_int("nsim", nsim, 1) != len(configs):
                raise ValueError(f"nsim must be None or len(scenes) = {len(configs)}; got {nsim}")
            nsim = len(configs)
            heights = np.array([x.table_height for x in configs])
            plan = []
            for key in dict.fromkeys(x.key for x in configs):
                ids = np.array([i for i, x in enumerate(configs) if x.key == key])
                plan.append((key, build(configs[ids[0]]), ids, heights[ids]))
        self.nsim = nsim
        self.nthread = nthread
        groups, layouts = [], []
        for key, scene, ids, _ in plan:
            batch = Batch(scene.model, len(ids), nthread, persistent)
            for name in outputs:
                batch.bind(name)
            groups.append(SimGroup(key, scene, batch, ids))
            layouts.append(_Layout(scene))
        self.groups: tuple[SimGroup, ...] = tuple(groups)
        self._layouts = layouts
        self._views: dict[tuple[int, str], np.ndarray] = {}
        self._group_of = np.empty(nsim, int)
        self._local_of = np.empty(nsim, int)
        for g, group in enumerate(groups):
            self._group_of[group.ids] = g
            self._local_of[group.ids] = np.arange(len(group.ids))
        model0 = groups[0].scene.model
        self.nu = model0.nu
        #: qpos / qvel address of each actuator's joint (the robot's, alike in all groups).
        self.actuator_qposadr, self.actuator_dofadr = actuator_joint_addresses(model0)
        for group in groups[1:]:
            qadr, vadr = actuator_joint_addresses(group.scene.model)
            if not (
                np.array_equal(qadr, self.actuator_qposadr)
                and np.array_equal(vadr, self.actuator_dofadr)
            ):
                raise ValueError(f"group {group.key} orders the robot's joints differently")
        self._params = SimParams(
            base_mass_scale=np.ones(nsim),
            payload=np.zeros(nsim),
            com_offset=np.zeros((nsim, 3)),
            friction_scale=np.ones(nsim),
            table_height=np.full(nsim, np.nan),
            object_mass=np.full(nsim, np.nan),
        )
        for (_, _, ids, heights), lay in zip(plan, layouts, strict=True):
            if lay.has_table:
                self._params.table_height[ids] = heights
            if lay.obj is not None:
                self._params.object_mass[ids] = lay.model.body_mass[lay.obj]
        for (_, _, ids, heights), lay in zip(plan, layouts, strict=True):
            moved = ids[heights != lay.height0] if lay.has_table else ids[:0]
            if moved.size:
                self._apply(moved)
        self.reset()

    # ----------------------------------------------------------------- stepping
    def reset(self, ids: Sequence[int] | None = None) -> None:
        """Reset simulations (default all) to the ``stand`` keyframe and run mj_forward."""
        for group, lay, local in self._by_group(ids):
            group.batch.reset(local, keyframe=lay.key_id)

    def step(self, ctrl: np.ndarray | None = None, nstep: int = 1) -> None:
        """Write ``ctrl`` (N, nu) if given (held over the substeps), then step all sims.

        Args:
            ctrl: controls of every simulation, (N, nu); None keeps the current ones.
            nstep: number of ``mj_step`` calls, >= 1.
        """
        nstep = check_int("nstep", nstep, 1)
        if ctrl is not None:
            self.set("ctrl", ctrl)
        for group in self.groups:
            group.batch.step(nstep=nstep)

    # ----------------------------------------------------------------- state
    def get(self, name: str) -> np.ndarray:
        """Return a fresh (N, ...) copy of MjData field ``name`` (any ``Batch.bind`` field)."""
        parts = [self._view(g, name) for g in range(len(self.groups))]
        if len(parts) == 1:
            return parts[0].copy()
        shapes = {p.shape[1:] for p in parts}
        if len(shapes) > 1:
            raise ValueError(
                f"name={name!r} has shapes {sorted(shapes)} in different groups: use the "
                "per-group arrays group.batch.bind(name)"
            )
        out = np.empty((self.nsim, *parts[0].shape[1:]), parts[0].dtype)
        for group, part in zip(self.groups, parts, strict=True):
            out[group.ids] = part
        return out

    def set(self, name: str, value: np.ndarray, ids: Sequence[int] | None = None) -> None:
        """Write state field ``name`` (qpos, qvel, ctrl, xfrc_applied, ...) of sims ``ids``.

        ``value`` is broadcast to ``(len(ids), ...)`` (all sims by default); the write is
        the state of the next call, derived fields follow after it.
        """
        field = self._view(0, name)
        if not field.flags.writeable:
            raise ValueError(f"name={name!r} is a derived field and cannot be written")
        value = np.asarray(value, dtype=float)
        if ids is None and len(self.groups) == 1 and value.shape == field.shape:
            if not np.isfinite(value).all():  # the stepping path: one check, one copy
                raise ValueError(f"value for {name!r} must be finite")
            field[...] = value
            return
        sel = self._ids(ids)
        shape = (len(sel), *field.shape[1:])
        try:
            value = np.broadcast_to(value, shape)
        except ValueError:
            raise ValueError(
                f"value for {name!r} must broadcast to {shape}; got {value.shape}"
            ) from None
        if not np.all(np.isfinite(value)):
            raise ValueError(f"value for {name!r} must be finite")
        for g, (group, _, local) in enumerate(self._by_group(sel, all_groups=True)):
            if local.size:
                self._view(g, name)[local] = value[self._position(sel, group.ids[local])]

    qpos = property(lambda self: self.get("qpos"), doc="(N, nq) joint positions, a copy.")
    qvel = property(lambda self: self.get("qvel"), doc="(N, nv) joint velocities, a copy.")
    ctrl = property(lambda self: self.get("ctrl"), doc="(N, nu) controls, a copy.")
    sensordata = property(lambda self: self.get("sensordata"), doc="(N, nsensordata), a copy.")
    time = property(lambda self: self.get("time"), doc="(N,) simulation time in [s], a copy.")

    def get_model(self, i: int) -> mujoco.MjModel:
        """Return simulation ``i``'s model, with its per-simulation values."""
        g, k = self._split(i)
        return self.groups[g].batch.get_model(k)

    def get_data(self, i: int, model: mujoco.MjModel | None = None) -> mujoco.MjData:
        """Return simulation ``i``'s MjData at its current state, after mj_forward.

        Args:
            i: the simulation.
            model: ``get_model(i)``, if the caller has it (saves a copy).
        """
        g, k = self._split(i)
        data = self.groups[g].batch.get_data(k)
        mujoco.mj_forward(self.get_model(i) if model is None else model, data)
        return data

    # ----------------------------------------------------------------- parameters
    @property
    def params(self) -> SimParams:
        """The per-simulation parameters now in force (copies)."""
        return SimParams(*(a.copy() for a in self._params))

    def set_base_mass(
        self,
        scale: float | np.ndarray = 1.0,
        payload: float | np.ndarray = 0.0,
        com_offset: np.ndarray = (0.0, 0.0, 0.0),
        ids: Sequence[int] | None = None,
    ) -> None:
        """Set the trunk's mass ``scale * m0 + payload`` in [kg] and CoM offset in [m].

        Args:
            scale: factor on the trunk's nominal mass and inertia, > 0; scalar or (n,).
            payload: added mass in [kg], >= 0; scalar or (n,).
            com_offset: centre-of-mass offset in [m] in the trunk frame, (3,) or (n, 3).
            ids: the simulations (default all).
        """
        sel = self._ids(ids)
        scale = self._values("scale", scale, (len(sel),), low=0.0, strict=True)
        payload = self._values("payload", payload, (len(sel),), low=0.0)
        com_offset = self._values("com_offset", com_offset, (len(sel), 3))
        self._params.base_mass_scale[sel] = scale
        self._params.payload[sel] = payload
        self._params.com_offset[sel] = com_offset
        self._apply(sel)

    def set_friction(self, scale: float | np.ndarray, ids: Sequence[int] | None = None) -> None:
        """Scale the sliding friction of terrain, table, object and feet (> 0; scalar or (n,))."""
        sel = self._ids(ids)
        self._params.friction_scale[sel] = self._values(
            "scale", scale, (len(sel),), low=0.0, strict=True
        )
        self._apply(sel)

    def set_table_height(
        self, height: float | np.ndarray, ids: Sequence[int] | None = None
    ) -> None:
        """Set the table-top height in [m] (in [0, 0.6]; scalar or (n,)); needs a table."""
        sel = self._ids(ids)
        height = self._values("height", height, (len(sel),), low=0.0, high=0.6)
        missing = sel[np.isnan(self._params.table_height[sel])]
        if missing.size:
            raise ValueError(f"ids: simulations {missing.tolist()} have no table")
        self._params.table_height[sel] = height
        self._apply(sel)

    def set_object_mass(self, mass: float | np.ndarray, ids: Sequence[int] | None = None) -> None:
        """Set the object's mass in [kg] (> 0; scalar or (n,)); its inertia scales along."""
        sel = self._ids(ids)
        mass = self._values("mass", mass, (len(sel),), low=0.0, strict=True)
        missing = sel[np.isnan(self._params.object_mass[sel])]
        if missing.size:
            raise ValueError(f"ids: simulations {missing.tolist()} have no object")
        self._params.object_mass[sel] = mass
        self._apply(sel)

    def randomize(
        self,
        rng: np.random.Generator | int,
        ranges: RandomizationRanges = RandomizationRanges(),  # noqa: B008 (frozen)
        ids: Sequence[int] | None = None,
    ) -> SimParams:
        """Draw parameters for simulations ``ids`` (default all) uniformly from ``ranges``.

        The same seed (or generator state), ranges and ids give the same parameters.

        Returns:
            :attr:`params` after the draw (all simulations).
        """
        if not isinstance(rng, np.random.Generator):
            rng = np.random.default_rng(check_seed("rng", rng))
        sel = self._ids(ids)
        for name, (low, high, strict) in _LIMITS.items():
            bounds = getattr(ranges, name)
            if bounds is None:
                continue
            lo, hi = self._values(f"ranges.{name}", bounds, (2,), low, high, strict)
            if lo > hi:
                raise ValueError(f"ranges.{name} must be (low, high) with low <= high")
            drawn = rng.uniform(lo, hi, (len(sel), 3) if name == "com_offset" else len(sel))
            arr = getattr(self._params, name)
            keep = np.isfinite(arr[sel]) if arr.ndim == 1 else np.ones(len(sel), bool)
            arr[sel[keep]] = drawn[keep]
        self._apply(sel)
        return self.params

    # ----------------------------------------------------------------- internals
    def _apply(self, sel: np.ndarray) -> None:
        """Write the model fields of simulations ``sel`` from ``self._params``."""
        for group, lay, local in self._by_group(sel):
            rows = group.ids[local]
            lay.write(group.batch, local, SimParams(*(a[rows] for a in self._params)))

    def _by_group(self, ids: Sequence[int] | np.ndarray | None, all_groups: bool = False):
        """Yield (group, layout, sorted local indices) for the groups ``ids`` touch.

        With ``all_groups``, every group is yielded, untouched ones with no indices.
        """
        sel = self._ids(ids)
        for g, (group, lay) in enumerate(zip(self.groups, self._layouts, strict=True)):
            local = np.sort(self._local_of[sel[self._group_of[sel] == g]])
            if local.size or all_groups:
                yield group, lay, local

    def _view(self, g: int, name: str) -> np.ndarray:
        """Return group ``g``'s live ``Batch.bind(name)`` array, cached."""
        key = (g, name)
        if key not in self._views:
            self._views[key] = self.groups[g].batch.bind(name)
        return self._views[key]

    def _ids(self, ids: Sequence[int] | np.ndarray | None) -> np.ndarray:
        """Return ``ids`` as unique global indices (all by default), else raise."""
        if ids is None:
            return np.arange(self.nsim)
        arr = np.asarray(ids)
        if arr.ndim != 1 or arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"ids must be a non-empty 1-D sequence of integers; got {ids!r}")
        if arr.min() < 0 or arr.max() >= self.nsim:
            raise ValueError(f"ids must be in [0, {self.nsim}); got {arr.tolist()}")
        if np.unique(arr).size != arr.size:
            raise ValueError(f"ids must be unique; got {arr.tolist()}")
        return arr.astype(int)

    @staticmethod
    def _position(sel: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Return the indices into ``sel`` of each of ``targets`` (all present in ``sel``)."""
        order = np.argsort(sel)
        return order[np.searchsorted(sel[order], targets)]

    def _split(self, i: int) -> tuple[int, int]:
        i = check_int("i", i, 0, self.nsim - 1)
        return int(self._group_of[i]), int(self._local_of[i])

    @staticmethod
    def _values(
        name: str,
        value,
        shape: tuple[int, ...],
        low: float | None = None,
        high: float | None = None,
        strict: bool = False,
    ) -> np.ndarray:
        arr = np.asarray(value, dtype=float)
        try:
            arr = np.broadcast_to(arr, shape)
        except ValueError:
            raise ValueError(f"{name} must broadcast to {shape}; got {arr.shape}") from None
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
        if low is not None and (np.any(arr < low) or (strict and np.any(arr == low))):
            raise ValueError(f"{name} must be {'>' if strict else '>='} {low}")
        if high is not None and np.any(arr > high):
            raise ValueError(f"{name} must be <= {high}")
        return arr
