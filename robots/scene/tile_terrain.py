"""Uneven terrain as a grid of convex mesh tiles: gentle steps and tilted slabs.

MuJoCo collides a mesh as its convex hull, so the terrain is many convex prisms (each
tile's footprint a square, its top a plane), never one non-convex mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from robots.scene.flat_patches import MIN_SINK

#: Nominal tile side in [m]; the terrain's side is split into a whole number of tiles.
TILE_SIZE = 0.4
#: Depth in [m] of the tiles' bottom below the lowest possible top.
TILE_DEPTH = 0.1
#: Probability that a (non-flat) tile is tilted rather than a level step.
TILT_PROBABILITY = 0.5


@dataclass(frozen=True, eq=False)
class TileSurface:
    """Exact heights of the tile grid: each tile's top is ``h0 + gx dx + gy dy``."""

    h0: np.ndarray
    """Height in [m] of each tile's top at its centre, indexed (ix, iy)."""
    gx: np.ndarray
    """Slope (dimensionless) of each tile's top along x."""
    gy: np.ndarray
    """Slope (dimensionless) of each tile's top along y."""
    half: float
    """Half side in [m] of the square terrain, centred at the origin."""

    @property
    def tile(self) -> float:
        """Tile side in [m]."""
        return 2 * self.half / self.h0.shape[0]

    def __call__(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Return the height in [m] at (x, y) in [m]; points outside are clamped to the edge."""
        n = self.h0.shape[0]
        x = np.clip(np.asarray(x, float), -self.half, self.half)
        y = np.clip(np.asarray(y, float), -self.half, self.half)
        ix = np.clip(np.floor((x + self.half) / self.tile).astype(int), 0, n - 1)
        iy = np.clip(np.floor((y + self.half) / self.tile).astype(int), 0, n - 1)
        dx = x - (-self.half + (ix + 0.5) * self.tile)
        dy = y - (-self.half + (iy + 0.5) * self.tile)
        z = self.h0[ix, iy] + self.gx[ix, iy] * dx + self.gy[ix, iy] * dy
        return float(z) if z.ndim == 0 else z


def _touches_pad(centre: tuple[float, float], half: float, pads: np.ndarray) -> bool:
    """Return True if the square tile (centre, half side in [m]) meets a pad."""
    gap = 1e-9
    for xmin, xmax, ymin, ymax in pads:
        if (
            centre[0] - half < xmax + gap
            and centre[0] + half > xmin - gap
            and centre[1] - half < ymax + gap
            and centre[1] + half > ymin - gap
        ):
            return True
    return False


def _draw_tile(
    rng: np.random.Generator,
    amplitude: float,
    tile: float,
    h0: np.ndarray,
    gx: np.ndarray,
    gy: np.ndarray,
    index: tuple[int, int],
) -> None:
    """Draw one tile: a level step or a tilted slab, its top within +-amplitude/2."""
    if rng.uniform() < TILT_PROBABILITY:
        h0[index] = rng.uniform(-amplitude / 4, amplitude / 4)
        gx[index], gy[index] = rng.uniform(-1, 1, size=2) * amplitude / (4 * tile)
    else:
        h0[index] = rng.uniform(-amplitude / 2, amplitude / 2)


def add_tiles(
    spec: mujoco.MjSpec,
    rng: np.random.Generator,
    amplitude: float,
    size: float,
    pads: np.ndarray,
    geom_kwargs: dict,
) -> tuple[TileSurface, list[str]]:
    """Add a square grid of tiles of side ``size`` in [m] centred at the origin.

    Tops lie within +-``amplitude``/2 in [m]: level steps (uniform height) or tilted
    slabs (height within +-amplitude/4 plus a slope of at most amplitude/4 at the
    corners). Tiles that meet one of the ``pads`` (m, 4) are level at the lowest level
    (at least ``MIN_SINK`` below 0), under the pad. Returns the surface (without the
    pads) and the geom names.
    """
    n = max(1, int(round(size / TILE_SIZE)))
    half, tile = size / 2, size / n
    h0, gx, gy = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    sink = -max(amplitude / 2, MIN_SINK)
    bottom = sink - TILE_DEPTH
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=float) * tile / 2
    names = []
    for ix in range(n):
        for iy in range(n):
            centre = (-half + (ix + 0.5) * tile, -half + (iy + 0.5) * tile)
            if _touches_pad(centre, tile / 2, pads):
                h0[ix, iy] = sink
            else:
                _draw_tile(rng, amplitude, tile, h0, gx, gy, (ix, iy))
            top = h0[ix, iy] + corners @ np.array([gx[ix, iy], gy[ix, iy]])
            verts = np.vstack(
                [np.column_stack([corners, top]), np.column_stack([corners, np.full(4, bottom)])]
            )
            name = f"terrain_tile_{ix}_{iy}"
            spec.add_mesh(name=name, uservert=verts.ravel().tolist())
            spec.worldbody.add_geom(
                name=name,
                type=mujoco.mjtGeom.mjGEOM_MESH,
                meshname=name,
                pos=[centre[0], centre[1], 0.0],
                **geom_kwargs,
            )
            names.append(name)
    return TileSurface(h0, gx, gy, half), names
