"""ScenePool: compiled scenes (terrain x object) that episodes draw from.

Compiling a scene costs 20-500 ms, so the environment builds ``pool_size`` of them once,
through the low-level backend (each backend has its own MuJoCo model variant), and every
episode copies one (``copy.copy`` of an ``MjModel`` costs ~1 ms) before randomizing the
copy's physical parameters (:mod:`hlc.env.randomization`).

The table is made movable: its body becomes a mocap body (so moving it needs no
recompilation; changing static geoms' positions would leave MuJoCo's precomputed
bounding-volume hierarchy behind, and objects would fall through) and its pedestal is
deepened so that the top can go down to the ground while the pedestal still reaches
below it. :func:`set_table_height` places it per episode, in ``MjData``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from hlc.lowlevel import LowLevel
from robots.b1z1.model import Scene
from robots.scene.table import TABLE_HEIGHT_RANGE

#: Table heights in [m] below this remove the table: the object lies on the ground.
NO_TABLE = 0.02
#: Where a removed table goes: this far in [m] below the ground (out of every view).
TABLE_AWAY = 5.0


def movable_table(scene: Scene) -> Scene:
    """Return ``scene`` recompiled with its table on a mocap body and a deeper pedestal."""
    table = scene.info.table
    if not table.present:
        raise ValueError("the scene has no table to make movable")
    spec = scene.spec
    body = spec.body(table.body_name)
    body.mocap = True
    pedestal = spec.geom(table.geom_names[1])
    top_of_pedestal = pedestal.pos[2] + pedestal.size[2]
    bottom = pedestal.pos[2] - pedestal.size[2] - TABLE_HEIGHT_RANGE[1]
    pedestal.size = [pedestal.size[0], pedestal.size[1], (top_of_pedestal - bottom) / 2]
    pedestal.pos = [pedestal.pos[0], pedestal.pos[1], (top_of_pedestal + bottom) / 2]
    return dataclasses.replace(scene, model=spec.compile())


def set_table_height(
    model: mujoco.MjModel, data: mujoco.MjData, scene: Scene, height: float
) -> float:
    """Put the (movable) table's top at ``height`` in [m] above the ground; return the support.

    Below :data:`NO_TABLE` the table goes :data:`TABLE_AWAY` under the ground and the
    support is the ground under the table's centre.
    """
    table = scene.info.table
    body = model.body(table.body_name)
    if body.mocapid[0] < 0:
        raise ValueError("the table is not movable (see movable_table)")
    ground = float(scene.info.terrain.height_at(*table.center))
    pos = data.mocap_pos[body.mocapid[0]]
    pos[:2] = model.body_pos[body.id, :2]
    if height < NO_TABLE:
        pos[2] = model.body_pos[body.id, 2] - TABLE_AWAY
        return ground
    pos[2] = model.body_pos[body.id, 2] + ground + height - table.top_z
    return ground + height


@dataclass(frozen=True)
class PoolEntry:
    """One compiled scene and what it was built from."""

    scene: Scene
    terrain: str
    category: str
    seed: int

    @property
    def key(self) -> tuple[str, int]:
        """Identifies the object's shape (category, build seed)."""
        return (self.category, self.seed)


#: Table height in [m] the pooled scenes are built with (each episode moves it).
POOL_TABLE_HEIGHT = 0.3


class ScenePool:
    """Scenes covering every (terrain, category) pair, each with its own object instance.

    Args:
        backend: the low level whose model variant is built.
        terrains: terrain types.
        categories: object categories.
        size: number of scenes; the (terrain, category) pairs are cycled through, so
            every pair appears when ``size >= len(terrains) * len(categories)``.
        seed: seeds the scenes' build seeds (object shape, size, mass, terrain relief).
        held_out: draw the build seeds from [2^31, 2^32) instead of [0, 2^31): object
            instances (and terrain reliefs) no pool built with ``held_out=False`` has,
            whatever its seed, for evaluating on objects the training never saw.
    """

    def __init__(
        self,
        backend: LowLevel,
        terrains: tuple[str, ...],
        categories: tuple[str, ...],
        size: int,
        seed: int,
        held_out: bool = False,
    ) -> None:
        rng = np.random.default_rng([seed, 1] if held_out else seed)
        low = 2**31 if held_out else 0
        pairs = [(t, k) for k in categories for t in terrains]
        self.entries: list[PoolEntry] = []
        for i in range(size):
            terrain, category = pairs[i % len(pairs)]
            scene_seed = low + int(rng.integers(0, 2**31 - 1))
            scene = movable_table(
                backend.build_scene(terrain, POOL_TABLE_HEIGHT, category, scene_seed)
            )
            self.entries.append(PoolEntry(scene, terrain, category, scene_seed))

    def __len__(self) -> int:
        return len(self.entries)

    def __getitem__(self, i: int) -> PoolEntry:
        return self.entries[i]

    def matching(
        self,
        terrain: str | None = None,
        category: str | None = None,
    ) -> list[int]:
        """Return the indices of the entries with that terrain and/or category."""
        return [
            i
            for i, e in enumerate(self.entries)
            if (terrain is None or e.terrain == terrain)
            and (category is None or e.category == category)
        ]
