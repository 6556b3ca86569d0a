"""Rough terrain as a MuJoCo height field: smoothed noise, flat where asked."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.ndimage import gaussian_filter

from robots.scene.flat_patches import MIN_SINK, distance_to_pads

#: Grid spacing in [m] and correlation length of the noise in [m].
HFIELD_SPACING = 0.04
HFIELD_CORRELATION = 0.15
#: Width in [m] over which the relief fades in around a flat patch.
PATCH_BLEND = 0.3
#: Depth in [m] of the height field's solid base below its lowest point.
HFIELD_BASE = 0.1


@dataclass(frozen=True, eq=False)
class HeightfieldSurface:
    """Heights of a MuJoCo height field, interpolated on its triangles as MuJoCo does.

    Each grid cell (r, c) is split along its (r, c)-(r+1, c+1) diagonal; row r is at
    ``y = -half + r * spacing``, column c at ``x = -half + c * spacing``.
    """

    heights: np.ndarray
    """Heights (nrow, ncol) in [m] at the grid vertices, in the world frame."""
    half: float
    """Half side in [m] of the square height field, centred at the origin."""

    def __call__(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Return the height in [m] at (x, y) in [m]; points outside are clamped to the edge."""
        nrow, ncol = self.heights.shape
        fx = np.clip((np.asarray(x, float) + self.half) / (2 * self.half), 0, 1) * (ncol - 1)
        fy = np.clip((np.asarray(y, float) + self.half) / (2 * self.half), 0, 1) * (nrow - 1)
        c = np.minimum(fx.astype(int), ncol - 2)
        r = np.minimum(fy.astype(int), nrow - 2)
        u, w = fx - c, fy - r
        h = self.heights
        z00, z01, z10, z11 = h[r, c], h[r, c + 1], h[r + 1, c], h[r + 1, c + 1]
        lower = z00 + u * (z01 - z00) + w * (z11 - z01)
        upper = z00 + w * (z10 - z00) + u * (z11 - z10)
        z = np.where(u >= w, lower, upper)
        return float(z) if z.ndim == 0 else z


def add_heightfield(
    spec: mujoco.MjSpec,
    rng: np.random.Generator,
    amplitude: float,
    size: float,
    pads: np.ndarray,
    geom_kwargs: dict,
) -> tuple[HeightfieldSurface, list[str]]:
    """Add a square height field of side ``size`` in [m] centred at the origin.

    The relief is Gaussian-smoothed white noise scaled to a peak-to-peak ``amplitude`` in
    [m] around z = 0. Under the ``pads`` (m, 4) it is sunk to its lowest level (at least
    ``MIN_SINK`` below 0) and it rises back over ``PATCH_BLEND``. Returns the surface
    (without the pads) and the geom names.
    """
    n = int(round(size / HFIELD_SPACING)) + 1
    half = size / 2
    noise = gaussian_filter(rng.normal(size=(n, n)), HFIELD_CORRELATION / HFIELD_SPACING)
    spread = float(np.ptp(noise))
    relief = (noise - noise.mean()) * (amplitude / spread if spread > 0 else 0.0)
    grid = np.linspace(-half, half, n)
    xx, yy = np.meshgrid(grid, grid)  # rows follow y, columns follow x
    sink = min(float(relief.min()), -MIN_SINK)
    cell = 2 * half / (n - 1) * np.sqrt(2.0)  # whole triangles next to a pad stay sunk
    t = np.clip((distance_to_pads(xx, yy, pads) - cell) / PATCH_BLEND, 0.0, 1.0)
    weight = t * t * (3.0 - 2.0 * t)
    relief = weight * relief + (1.0 - weight) * sink
    low, high = float(relief.min()), float(relief.max())
    elevation = high - low if high - low > 1e-9 else 1e-3
    data = ((relief - low) / elevation).astype(np.float32)  # MuJoCo stores float32 in [0, 1]
    spec.add_hfield(
        name="terrain_hfield",
        size=[half, half, elevation, HFIELD_BASE],
        nrow=n,
        ncol=n,
        userdata=data.ravel().tolist(),
    )
    spec.worldbody.add_geom(
        name="terrain_hfield",
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname="terrain_hfield",
        pos=[0.0, 0.0, low],
        **geom_kwargs,
    )
    heights = low + data.astype(float) * elevation
    return HeightfieldSurface(heights, half), ["terrain_hfield"]
