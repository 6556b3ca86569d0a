"""Flat areas in rough terrain, where the robot starts and the table or object stands.

Each requested disc (x, y, radius) is covered by a square box "pad" whose top is the
plane z = 0; overlapping or nearly touching squares merge into their bounding rectangle.
The relief under a pad is sunk below it, so whatever stands there touches one clean box
face and never the seams of the height field's prisms or of the tiles: MuJoCo's convex
collision at such a seam can return sideways normals that make a resting ball roll.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.validation import check_finite

#: Thickness in [m] of a pad, smallest depth in [m] the relief is sunk to under a pad, and
#: the gap in [m] below which two pads merge (no narrow trench between them).
PAD_THICKNESS = 0.05
MIN_SINK = 0.005
PAD_MERGE_GAP = 0.2


def check_flat_patches(flat_patches: Sequence[Sequence[float]]) -> np.ndarray:
    """Return ``flat_patches`` as a (k, 3) array of (x, y, radius) in [m], radius > 0."""
    arr = check_finite("flat_patches", flat_patches if len(flat_patches) else np.zeros((0, 3)))
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(
            f"flat_patches must be a sequence of (x, y, radius) triples; got shape {arr.shape}"
        )
    if np.any(arr[:, 2] <= 0.0):
        raise ValueError(f"flat_patches radii must be > 0; got {arr[:, 2].tolist()}")
    return arr


def _gap(a: np.ndarray, b: np.ndarray) -> float:
    dx = max(a[0] - b[1], b[0] - a[1], 0.0)
    dy = max(a[2] - b[3], b[2] - a[3], 0.0)
    return float(np.hypot(dx, dy))


def pad_rectangles(patches: np.ndarray, half: float) -> np.ndarray:
    """Return the pads (m, 4) as (xmin, xmax, ymin, ymax) in [m] covering the discs.

    Squares around the discs, merged while two are closer than ``PAD_MERGE_GAP``, then
    clipped to the terrain's square of half side ``half`` in [m].
    """
    rects = [np.array([x - r, x + r, y - r, y + r]) for x, y, r in patches]
    merged = True
    while merged:
        merged = False
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                if _gap(rects[i], rects[j]) < PAD_MERGE_GAP:
                    a, b = rects[i], rects.pop(j)
                    rects[i] = np.array(
                        [min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3])]
                    )
                    merged = True
                    break
            if merged:
                break
    clipped = [np.clip(r, -half, half) for r in rects]
    kept = [r for r in clipped if r[1] > r[0] and r[3] > r[2]]
    return np.array(kept).reshape(-1, 4)


def distance_to_pads(x: np.ndarray, y: np.ndarray, rects: np.ndarray) -> np.ndarray:
    """Return the distance in [m] from points (x, y) to the nearest pad (0 on a pad)."""
    dist = np.full(np.broadcast(x, y).shape, np.inf)
    for xmin, xmax, ymin, ymax in rects:
        dx = np.maximum(np.maximum(xmin - x, x - xmax), 0.0)
        dy = np.maximum(np.maximum(ymin - y, y - ymax), 0.0)
        dist = np.minimum(dist, np.hypot(dx, dy))
    return dist


def add_pads(spec: mujoco.MjSpec, rects: np.ndarray, geom_kwargs: dict) -> list[str]:
    """Add one box per pad, top at z = 0; return the geom names."""
    names = []
    for k, (xmin, xmax, ymin, ymax) in enumerate(rects):
        name = f"terrain_pad_{k}"
        spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[(xmax - xmin) / 2, (ymax - ymin) / 2, PAD_THICKNESS / 2],
            pos=[(xmin + xmax) / 2, (ymin + ymax) / 2, -PAD_THICKNESS / 2],
            **geom_kwargs,
        )
        names.append(name)
    return names


HeightFunction = Callable[[float | np.ndarray, float | np.ndarray], float | np.ndarray]


@dataclass(frozen=True, eq=False)
class PaddedSurface:
    """A relief's heights with the pads on top: 0 on a pad, the relief elsewhere."""

    relief: HeightFunction
    """Height function (x, y) -> z in [m] of the relief under and around the pads."""
    rects: np.ndarray
    """Pads (m, 4) as (xmin, xmax, ymin, ymax) in [m]."""

    def __call__(self, x: float | np.ndarray, y: float | np.ndarray) -> float | np.ndarray:
        """Return the height in [m] at (x, y) in [m].

        The relief is evaluated only where a point is off every pad (a scalar point on a
        pad, the common query next to the table, costs a few comparisons).
        """
        if np.ndim(x) == 0 and np.ndim(y) == 0:
            xf, yf = float(x), float(y)
            for xmin, xmax, ymin, ymax in self._rect_list:
                if xmin <= xf <= xmax and ymin <= yf <= ymax:
                    return 0.0
            return float(self.relief(xf, yf))
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        on_pad = distance_to_pads(x, y, self.rects) <= 0.0
        if on_pad.all():
            return np.zeros(on_pad.shape)
        return np.where(on_pad, 0.0, self.relief(x, y))

    @functools.cached_property
    def _rect_list(self) -> list[tuple[float, float, float, float]]:
        return [tuple(float(v) for v in r) for r in self.rects]
