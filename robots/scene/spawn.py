"""Put an object at rest on the table top (or on the ground where there is no table)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from robots.scene.checks import check_rng
from robots.scene.objects import ObjectShape
from robots.scene.table import TableInfo
from robots.scene.terrain import TerrainInfo
from robots.validation import check_positive

#: Gap in [m] between the object's lowest point and its support at spawn (it drops onto it).
SPAWN_CLEARANCE = 0.0015
#: Smallest distance in [m] between the object's footprint and the top's edge.
EDGE_CLEARANCE = 0.005


@dataclass(frozen=True)
class ObjectPlacement:
    """The world pose an object was spawned at."""

    body_name: str
    """Name of the object's free body."""
    pos: tuple[float, float, float]
    """Position in [m] of the object frame's origin."""
    quat: tuple[float, float, float, float]
    """Orientation of the object frame, unit quaternion (w, x, y, z)."""
    support_z: float
    """Height in [m] of the surface it rests on."""
    lowest_z: float
    """Height in [m] of the object's lowest point at spawn (``support_z`` + clearance)."""


def _footprint(shape: ObjectShape, rot: Rotation) -> np.ndarray:
    """Return the object's xy extents (-x, +x, -y, +y reach) in [m] after rotation ``rot``."""
    inv = rot.inv()
    dirs = [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]]
    return np.array([shape.support(inv.apply(d)) for d in dirs])


def spawn_object(
    spec: mujoco.MjSpec,
    shape: ObjectShape,
    table: TableInfo,
    terrain: TerrainInfo,
    rng: np.random.Generator,
    margin: float = 0.08,
    name: str = "object",
) -> ObjectPlacement:
    """Add ``shape`` as body ``name`` resting on the table top (or the ground) and return its pose.

    The object takes one of its stable rest poses (random yaw) at a random xy whose
    origin is at least ``margin`` in [m] from the top's edges, and its whole footprint at
    least ``EDGE_CLEARANCE`` inside them (at the top's centre if the top is too small).
    Its lowest point is ``SPAWN_CLEARANCE`` above the support: the top, or without a
    table the highest terrain point under the footprint.
    """
    if not isinstance(shape, ObjectShape):
        raise ValueError(f"shape must be an ObjectShape (from make_object); got {shape!r}")
    if not isinstance(table, TableInfo):
        raise ValueError(f"table must be a TableInfo (from add_table); got {table!r}")
    check_rng(rng)
    margin = check_positive("margin", margin, allow_zero=True)
    quat, z_offset = shape.rest_pose(rng)
    rot = Rotation.from_quat(quat, scalar_first=True)
    reach = _footprint(shape, rot)
    center, half = np.asarray(table.center), np.asarray(table.half_extents)
    low = center - half + np.maximum(margin, reach[[0, 2]] + EDGE_CLEARANCE)
    high = center + half - np.maximum(margin, reach[[1, 3]] + EDGE_CLEARANCE)
    xy = np.where(low <= high, rng.uniform(np.minimum(low, high), np.maximum(low, high)), center)
    if table.present:
        support = table.top_z
    else:
        gx = np.linspace(xy[0] - reach[0], xy[0] + reach[1], 9)
        gy = np.linspace(xy[1] - reach[2], xy[1] + reach[3], 9)
        xx, yy = np.meshgrid(gx, gy)
        support = float(np.max(terrain.height_at(xx, yy)))
    lowest = support + SPAWN_CLEARANCE
    pos = (float(xy[0]), float(xy[1]), lowest + z_offset)
    shape.add_to(spec, name=name, pos=pos, quat=quat)
    return ObjectPlacement(name, pos, tuple(float(q) for q in quat), float(support), float(lowest))
