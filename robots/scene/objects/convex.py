"""Random convex polyhedra: the convex category."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from robots.scene.objects.piece import ShapePiece
from robots.scene.objects.primitive_geometry import hull_centroid


def make_convex(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a random convex polyhedron of 8-16 points on a 4-8 cm ellipsoid.

    The hull's vertices become a mesh centred at its centre of volume; MuJoCo collides a
    mesh as its convex hull, which here is the mesh itself.
    """
    n = int(rng.integers(8, 17))
    axes = rng.uniform(0.02, 0.04, size=3)
    directions = rng.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * axes * rng.uniform(0.85, 1.0, size=(n, 1))
    hull = ConvexHull(points)
    vertices = points[hull.vertices] - hull_centroid(hull)
    return [ShapePiece("mesh", np.zeros(0), vertices=vertices)]
