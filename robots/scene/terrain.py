"""Terrains: a plane, a rough height field, or a grid of convex mesh tiles."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.conventions import GROUP_WORLD, WORLD_CONAFFINITY, WORLD_CONTYPE
from robots.scene.checks import check_rng
from robots.scene.flat_patches import PaddedSurface, add_pads, check_flat_patches, pad_rectangles
from robots.scene.heightfield_terrain import add_heightfield
from robots.scene.tile_terrain import add_tiles
from robots.validation import check_choice, check_positive, check_range

TERRAINS = ("plane", "heightfield", "trimesh")

#: Largest terrain amplitude (peak to peak) in [m] and the terrain side range in [m].
MAX_AMPLITUDE = 0.2
SIZE_RANGE = (1.0, 100.0)
#: Torsional and rolling friction in [m] of world geoms.
WORLD_SPIN_FRICTION = 0.005
WORLD_ROLL_FRICTION = 1e-4
TERRAIN_RGBA = (0.45, 0.5, 0.42, 1.0)


def _flat(x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
    """Height in [m] of the plane: 0 everywhere."""
    z = np.zeros(np.broadcast(np.asarray(x, float), np.asarray(y, float)).shape)
    return float(z) if z.ndim == 0 else z


@dataclass(frozen=True, eq=False)
class TerrainInfo:
    """What a spawner needs to know about the terrain that was built."""

    name: str
    """One of ``TERRAINS``."""
    size: float
    """Side in [m] of the square terrain, centred at the world origin."""
    amplitude: float
    """Requested peak-to-peak relief in [m] (0 for the plane)."""
    flat_patches: tuple[tuple[float, float, float], ...]
    """Discs (x, y, radius) in [m] where the terrain is flat at z = 0."""
    pads: tuple[tuple[float, float, float, float], ...]
    """Rectangles (xmin, xmax, ymin, ymax) in [m] of flat box pads (top at z = 0) that
    cover the flat patches on rough terrain; empty for the plane."""
    geom_names: tuple[str, ...]
    """Names of the terrain's geoms."""
    surface: Callable[[float | np.ndarray, float | np.ndarray], float | np.ndarray]
    """Height function (x, y) -> z in [m], vectorised."""

    def height_at(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Return the terrain height in [m] at (x, y) in [m].

        Exact for the plane and the tiles (plane of the tile that holds the point) and
        interpolated on MuJoCo's triangles for the height field. Outside the terrain's
        square the nearest edge point is used.
        """
        return self.surface(x, y)


def world_geom_kwargs(friction: float, rgba: Sequence[float]) -> dict:
    """Return the MjsGeom attributes every world geom (terrain, table) gets."""
    return {
        "group": GROUP_WORLD,
        "contype": WORLD_CONTYPE,
        "conaffinity": WORLD_CONAFFINITY,
        "friction": [friction, WORLD_SPIN_FRICTION, WORLD_ROLL_FRICTION],
        "rgba": list(rgba),
    }


def check_terrain_args(
    terrain: object,
    rng: object,
    amplitude: object,
    size: object,
    flat_patches: Sequence[Sequence[float]],
    friction: object,
) -> tuple[str, float, float, np.ndarray, float]:
    """Validate ``add_terrain``'s arguments; return them converted."""
    name = check_choice("terrain", terrain, TERRAINS)
    check_rng(rng)
    amp = check_range("amplitude", amplitude, 0.0, MAX_AMPLITUDE)
    side = check_range("size", size, *SIZE_RANGE)
    patches = check_flat_patches(flat_patches)
    mu = check_positive("friction", friction)
    return name, amp, side, patches, mu


def add_terrain(
    spec: mujoco.MjSpec,
    terrain: str,
    rng: np.random.Generator,
    amplitude: float = 0.03,
    size: float = 8.0,
    flat_patches: Sequence[tuple[float, float, float]] = (),
    friction: float = 1.0,
) -> TerrainInfo:
    """Add a terrain to ``spec``'s world body and return what was built.

    Args:
        spec: the model being built.
        terrain: one of ``TERRAINS``: ``plane`` (flat, infinite), ``heightfield``
            (smoothed random relief) or ``trimesh`` (a grid of convex mesh tiles).
        rng: source of randomness; the same seed gives the same terrain.
        amplitude: peak-to-peak relief in [m], in [0, ``MAX_AMPLITUDE``].
        size: side in [m] of the square terrain centred at the origin.
        flat_patches: discs (x, y, radius) in [m] in which the terrain is flat at z = 0.
            On rough terrain each is covered by a box pad (see ``flat_patches.py``).
        friction: sliding friction coefficient of the terrain.
    """
    name, amp, side, patches, mu = check_terrain_args(
        terrain, rng, amplitude, size, flat_patches, friction
    )
    kwargs = world_geom_kwargs(mu, TERRAIN_RGBA)
    if name == "plane":
        spec.worldbody.add_geom(
            name="terrain_plane",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[side / 2, side / 2, 0.05],
            **kwargs,
        )
        surface, geoms, amp, pads = _flat, ["terrain_plane"], 0.0, np.zeros((0, 4))
    else:
        pads = pad_rectangles(patches, side / 2)
        builder = add_heightfield if name == "heightfield" else add_tiles
        relief, geoms = builder(spec, rng, amp, side, pads, kwargs)
        geoms = geoms + add_pads(spec, pads, kwargs)
        surface = PaddedSurface(relief, pads)
    return TerrainInfo(
        name=name,
        size=side,
        amplitude=amp,
        flat_patches=tuple(tuple(float(v) for v in p) for p in patches),
        pads=tuple(tuple(float(v) for v in r) for r in pads),
        geom_names=tuple(geoms),
        surface=surface,
    )
