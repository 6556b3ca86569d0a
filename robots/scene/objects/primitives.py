"""Single-primitive objects: the spherical, cuboidal and cylindrical categories.

Sizes are nominal (``size_scale`` = 1): characteristic sizes of 4-8 cm, graspable by a
parallel gripper. Every maker takes a generator and returns the pieces in the object
frame, origin at the centre of the primitive.
"""

from __future__ import annotations

import numpy as np

from robots.scene.objects.piece import ShapePiece

#: Probability that a spherical object is a flattened ellipsoid rather than a sphere.
ELLIPSOID_PROBABILITY = 0.3


def make_spherical(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a sphere of 4-8 cm diameter, or an ellipsoid flattened along its z axis."""
    if rng.uniform() >= ELLIPSOID_PROBABILITY:
        return [ShapePiece("sphere", [rng.uniform(0.02, 0.04)])]
    a, b = rng.uniform(0.025, 0.04, size=2)
    c = rng.uniform(0.6, 0.85) * min(a, b)
    return [ShapePiece("ellipsoid", [a, b, c])]


def make_cuboidal(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a box with half extents of 1.5-4 cm (edges 3-8 cm)."""
    return [ShapePiece("box", rng.uniform(0.015, 0.04, size=3))]


def make_cylindrical(rng: np.random.Generator) -> list[ShapePiece]:
    """Return an upright cylinder, 4-7 cm across and 4-10 cm tall."""
    return [ShapePiece("cylinder", [rng.uniform(0.02, 0.035), rng.uniform(0.02, 0.05)])]
