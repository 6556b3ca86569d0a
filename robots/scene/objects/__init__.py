"""Procedural graspable objects in six categories, each a union of convex pieces."""

from robots.scene.objects.factory import (
    FRICTION_RANGE,
    MASS_RANGE,
    OBJECT_CATEGORIES,
    make_object,
)
from robots.scene.objects.object_shape import ObjectShape
from robots.scene.objects.piece import ShapePiece
from robots.scene.objects.support_face import SupportFace

__all__ = [
    "FRICTION_RANGE",
    "MASS_RANGE",
    "OBJECT_CATEGORIES",
    "ObjectShape",
    "ShapePiece",
    "SupportFace",
    "make_object",
]
