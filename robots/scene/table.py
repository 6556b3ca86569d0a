"""A static table: a top slab on a pedestal that reaches below the ground."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.scene.checks import check_rng
from robots.scene.terrain import world_geom_kwargs
from robots.validation import check_finite, check_positive, check_range, check_shape

#: Allowed table-top heights in [m] above the ground; 0 means no table.
TABLE_HEIGHT_RANGE = (0.0, 0.6)
#: Thickness in [m] of the top slab, inset in [m] of the pedestal under the top, and depth
#: in [m] of the pedestal below the ground (so uneven ground never shows a gap).
TOP_THICKNESS = 0.03
PEDESTAL_INSET = 0.06
BURY_DEPTH = 0.05
#: Relative jitter of the top's size when a generator is given.
SIZE_JITTER = 0.1
TABLE_RGBA = (0.55, 0.38, 0.22, 1.0)


@dataclass(frozen=True)
class TableInfo:
    """Where objects can be put: the table top, or the ground where there is no table."""

    top_z: float
    """Height in [m] of the support surface (the ground's when there is no table)."""
    center: tuple[float, float]
    """Centre (x, y) in [m] of the top (of the placement area without a table)."""
    half_extents: tuple[float, float]
    """Half sizes (x, y) in [m] of the top (of the placement area without a table)."""
    present: bool
    """False when ``table_height`` was 0 and nothing was built."""
    body_name: str | None = None
    """Name of the table's body, None without a table."""
    geom_names: tuple[str, ...] = ()
    """Names of the table's geoms, the top first."""


def check_table_args(
    height: object, center_xy: object, rng: object, top_size: object, friction: object
) -> tuple[float, np.ndarray, np.ndarray, float]:
    """Validate ``add_table``'s arguments; return them converted."""
    h = check_range("table_height", height, *TABLE_HEIGHT_RANGE)
    center = check_shape("center_xy", center_xy, (2,))
    check_rng(rng, allow_none=True)
    size = check_shape("top_size", top_size, (2,))
    if np.any(size <= 0.0):
        raise ValueError(f"top_size must be > 0 in both directions; got {size.tolist()}")
    mu = check_positive("friction", friction)
    return h, center, size, mu


def add_table(
    spec: mujoco.MjSpec,
    height: float,
    center_xy: Sequence[float],
    rng: np.random.Generator | None = None,
    top_size: Sequence[float] = (0.5, 0.6),
    friction: float = 1.0,
    ground_z: float = 0.0,
) -> TableInfo:
    """Add a static table whose top is ``height`` in [m] above the ground.

    Args:
        spec: the model being built.
        height: top height in [m] above ``ground_z``, in [0, 0.6]; 0 builds nothing and
            the returned placement area is the ground there.
        center_xy: centre (x, y) of the top in [m]; the ground there should be flat.
        rng: if given, the top's size is jittered by +-10 % (and drawn from it).
        top_size: full size (x, y) of the top in [m].
        friction: sliding friction coefficient of the table.
        ground_z: height in [m] of the ground under the table.

    The body is named ``table``, its geoms ``table_top`` (a slab) and ``table_pedestal``
    (a block under it, inset, that reaches ``BURY_DEPTH`` below the ground).
    """
    h, center, size, mu = check_table_args(height, center_xy, rng, top_size, friction)
    ground = float(check_finite("ground_z", ground_z))
    if rng is not None:
        size = size * rng.uniform(1 - SIZE_JITTER, 1 + SIZE_JITTER, size=2)
    half = size / 2
    top_z = ground + h
    if h == 0.0:
        return TableInfo(top_z, tuple(center.tolist()), tuple(half.tolist()), present=False)
    kwargs = world_geom_kwargs(mu, TABLE_RGBA)
    body = spec.worldbody.add_body(name="table", pos=[center[0], center[1], 0.0])
    body.add_geom(
        name="table_top",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half[0], half[1], TOP_THICKNESS / 2],
        pos=[0.0, 0.0, top_z - TOP_THICKNESS / 2],
        **kwargs,
    )
    names = ["table_top"]
    low, high = ground - BURY_DEPTH, top_z - TOP_THICKNESS
    if high > low:
        inset = np.maximum(half - PEDESTAL_INSET, half / 2)
        body.add_geom(
            name="table_pedestal",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[inset[0], inset[1], (high - low) / 2],
            pos=[0.0, 0.0, (high + low) / 2],
            **kwargs,
        )
        names.append("table_pedestal")
    return TableInfo(
        top_z, tuple(center.tolist()), tuple(half.tolist()), True, "table", tuple(names)
    )
