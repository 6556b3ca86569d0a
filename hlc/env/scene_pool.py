"""ScenePool: compiled scenes (terrain x object) that episodes draw from.

Compiling a scene costs 20-500 ms, so the environment builds ``pool_size`` of them once,
through the low-level backend (each backend has its own MuJoCo model variant), and every
episode copies one (``copy.copy`` of an ``MjModel`` costs ~1 ms) before randomizing the
copy's physical parameters and its table height (:mod:`hlc.env.randomization`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hlc.lowlevel import LowLevel
from robots.b1z1.model import Scene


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
    """

    def __init__(
        self,
        backend: LowLevel,
        terrains: tuple[str, ...],
        categories: tuple[str, ...],
        size: int,
        seed: int,
    ) -> None:
        rng = np.random.default_rng(seed)
        pairs = [(t, k) for k in categories for t in terrains]
        self.entries: list[PoolEntry] = []
        for i in range(size):
            terrain, category = pairs[i % len(pairs)]
            scene_seed = int(rng.integers(0, 2**31 - 1))
            scene = backend.build_scene(terrain, POOL_TABLE_HEIGHT, category, scene_seed)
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
