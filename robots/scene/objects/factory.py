"""The object categories and ``make_object``, which draws an object of one of them."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robots.scene.checks import check_rng
from robots.scene.objects.concave import make_concave
from robots.scene.objects.convex import make_convex
from robots.scene.objects.object_shape import ObjectShape
from robots.scene.objects.others import make_other
from robots.scene.objects.piece import ShapePiece
from robots.scene.objects.primitives import make_cuboidal, make_cylindrical, make_spherical
from robots.validation import check_choice, check_positive

OBJECT_CATEGORIES = ("spherical", "cuboidal", "cylindrical", "concave", "convex", "others")

_MAKERS: dict[str, Callable[[np.random.Generator], list[ShapePiece]]] = {
    "spherical": make_spherical,
    "cuboidal": make_cuboidal,
    "cylindrical": make_cylindrical,
    "concave": make_concave,
    "convex": make_convex,
    "others": make_other,
}

#: Range of object masses in [kg] and of sliding friction coefficients.
MASS_RANGE = (0.05, 0.5)
FRICTION_RANGE = (0.5, 1.2)


def check_category(category: object, name: str = "category") -> str:
    """Return ``category`` if it is one of ``OBJECT_CATEGORIES``, else raise ``ValueError``.

    ``name`` is the parameter's name the message gives.
    """
    return check_choice(name, category, OBJECT_CATEGORIES)


def check_size_scale(size_scale: object) -> float:
    """Return ``size_scale`` as a float if it is finite and > 0, else raise ``ValueError``."""
    return check_positive("size_scale", size_scale)


def make_object(category: str, rng: np.random.Generator, size_scale: float = 1.0) -> ObjectShape:
    """Draw a random object of ``category`` (one of ``OBJECT_CATEGORIES``).

    Lengths are multiplied by ``size_scale`` (dimensionless, > 0); at 1 the characteristic
    size is 4-8 cm. The mass in [kg] is uniform in ``MASS_RANGE`` and the friction in
    ``FRICTION_RANGE``, whatever the scale.
    """
    category = check_category(category)
    scale = check_size_scale(size_scale)
    check_rng(rng)
    pieces = [p.scaled(scale) for p in _MAKERS[category](rng)]
    mass = float(rng.uniform(*MASS_RANGE))
    friction = float(rng.uniform(*FRICTION_RANGE))
    rgba = (*rng.uniform(0.15, 0.95, size=3).tolist(), 1.0)
    return ObjectShape(category, tuple(pieces), mass, friction, rgba)
