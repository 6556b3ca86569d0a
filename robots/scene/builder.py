"""``add_scene``: terrain, table, object and light in one validated call."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from robots.scene.objects import ObjectShape, make_object
from robots.scene.objects.factory import check_category
from robots.scene.spawn import ObjectPlacement, spawn_object
from robots.scene.table import TableInfo, add_table, check_table_args
from robots.scene.terrain import MAX_AMPLITUDE, TerrainInfo, add_terrain, check_terrain_args
from robots.validation import check_range, check_shape

#: Radii in [m] of the flat discs around the robot's start and around the table.
ROBOT_PATCH_RADIUS = 0.9
TABLE_PATCH_RADIUS = 0.8
OBJECT_NAME = "object"


@dataclass(frozen=True)
class SceneInfo:
    """Everything ``add_scene`` built."""

    terrain: TerrainInfo
    """The terrain."""
    table: TableInfo
    """The table (or the ground area where the object lies without one)."""
    object: ObjectShape | None
    """The object's shape, mass and friction (None without an object)."""
    placement: ObjectPlacement | None
    """The object's spawn pose (None without an object)."""
    object_body: str | None
    """Name of the object's free body (None without an object)."""
    object_geoms: tuple[str, ...]
    """Names of the object's geoms (empty without an object)."""


def add_scene(
    spec: mujoco.MjSpec,
    terrain: str,
    table_height: float,
    object_category: str | None,
    rng: np.random.Generator,
    table_xy: Sequence[float] = (1.0, 0.0),
    robot_xy: Sequence[float] = (0.0, 0.0),
    terrain_amplitude: float = 0.03,
) -> SceneInfo:
    """Add a terrain, a table, an object resting on it and a light to ``spec``.

    Args:
        spec: the model being built (typically already holding the robot).
        terrain: one of ``TERRAINS``.
        table_height: table-top height in [m], in [0, 0.6]; 0 puts the object on the ground.
        object_category: one of ``OBJECT_CATEGORIES``, or None for no object.
        rng: source of randomness; the same seed gives the same scene.
        table_xy: table centre (x, y) in [m].
        robot_xy: robot start (x, y) in [m]; the terrain is flat around it.
        terrain_amplitude: peak-to-peak terrain relief in [m].

    Every argument is checked before anything is added.
    """
    robot = check_shape("robot_xy", robot_xy, (2,))
    table_center = check_shape("table_xy", table_xy, (2,))
    patches = [(*robot, ROBOT_PATCH_RADIUS), (*table_center, TABLE_PATCH_RADIUS)]
    check_range("terrain_amplitude", terrain_amplitude, 0.0, MAX_AMPLITUDE)
    check_terrain_args(terrain, rng, terrain_amplitude, 8.0, patches, 1.0)
    check_table_args(table_height, table_center, rng, (0.5, 0.6), 1.0)
    if object_category is not None:
        check_category(object_category, "object_category")

    terrain_info = add_terrain(spec, terrain, rng, terrain_amplitude, flat_patches=patches)
    table = add_table(spec, table_height, table_center, rng)
    shape, placement = None, None
    if object_category is not None:
        shape = make_object(object_category, rng)
        placement = spawn_object(spec, shape, table, terrain_info, rng, name=OBJECT_NAME)
    spec.worldbody.add_light(
        name="scene_light",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.0, 0.0, 4.0],
        dir=[0.3, 0.2, -1.0],
        diffuse=[0.8, 0.8, 0.8],
        castshadow=False,
    )
    return SceneInfo(
        terrain=terrain_info,
        table=table,
        object=shape,
        placement=placement,
        object_body=None if shape is None else OBJECT_NAME,
        object_geoms=() if shape is None else tuple(shape.geom_names(OBJECT_NAME)),
    )
