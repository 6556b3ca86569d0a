"""Procedural scene content: terrains, a table, graspable objects and their spawning."""

from robots.scene.builder import SceneInfo, add_scene
from robots.scene.objects import OBJECT_CATEGORIES, ObjectShape, ShapePiece, make_object
from robots.scene.spawn import ObjectPlacement, spawn_object
from robots.scene.table import TableInfo, add_table
from robots.scene.terrain import TERRAINS, TerrainInfo, add_terrain

__all__ = [
    "OBJECT_CATEGORIES",
    "TERRAINS",
    "ObjectPlacement",
    "ObjectShape",
    "SceneInfo",
    "ShapePiece",
    "TableInfo",
    "TerrainInfo",
    "add_scene",
    "add_table",
    "add_terrain",
    "make_object",
    "spawn_object",
]
