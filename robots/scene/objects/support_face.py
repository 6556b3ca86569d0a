"""Faces a rigid object can rest on: the facets of its convex hull, scored for stability."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

_COPLANAR_DOT = 1.0 - 1e-9
_COPLANAR_OFFSET = 1e-9


@dataclass(frozen=True, eq=False)
class SupportFace:
    """A (merged, planar) face of an object's convex hull, in the object frame."""

    normal: np.ndarray
    """Outward unit normal (3,); resting on the face points it straight down."""
    com_height: float
    """Height in [m] of the centre of mass above the face's plane when resting on it."""
    margin: float
    """Distance in [m] from the centre of mass's projection to the face's boundary; > 0
    means the projection is inside the face, so resting on it is statically stable."""

    def rotation(self, yaw: float = 0.0) -> Rotation:
        """Rotation that turns the normal to -z, then yaws by ``yaw`` in [rad] about z."""
        return Rotation.from_euler("z", yaw) * rotation_between(self.normal, np.array([0, 0, -1.0]))


def rotation_between(a: np.ndarray, b: np.ndarray) -> Rotation:
    """Return the smallest rotation that maps unit vector ``a`` onto unit vector ``b``."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0.0:
            return Rotation.identity()
        # Antiparallel: half a turn about any axis perpendicular to a.
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return Rotation.from_rotvec(np.pi * perp / np.linalg.norm(perp))
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c))


def _face_margin(points: np.ndarray, normal: np.ndarray, com: np.ndarray) -> float:
    """Distance from ``com`` projected on the face to the face's boundary (signed)."""
    u = np.cross(normal, [1.0, 0.0, 0.0])
    if np.linalg.norm(u) < 1e-6:
        u = np.cross(normal, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    flat = (points - com) @ np.stack([u, v], axis=1)
    try:
        polygon = ConvexHull(flat)
    except QhullError:
        return 0.0  # a degenerate (edge-like) face
    return float(-np.max(polygon.equations[:, 2]))  # the projected com is (0, 0)


def support_faces(points: np.ndarray, com: np.ndarray) -> list[SupportFace]:
    """Return the merged planar faces of the convex hull of ``points`` (k, 3).

    ``com`` (3,) is the centre of mass, inside the hull; coplanar hull triangles are merged
    into one face so that a box has 6 faces and a cylinder's cap is one face.
    """
    hull = ConvexHull(points)
    eq = hull.equations
    unassigned = np.ones(len(eq), dtype=bool)
    faces = []
    for i in range(len(eq)):
        if not unassigned[i]:
            continue
        same = (
            unassigned
            & (eq[:, :3] @ eq[i, :3] > _COPLANAR_DOT)
            & (np.abs(eq[:, 3] - eq[i, 3]) < _COPLANAR_OFFSET)
        )
        unassigned &= ~same
        normal = eq[i, :3] / np.linalg.norm(eq[i, :3])
        verts = hull.points[np.unique(hull.simplices[same])]
        height = float(-(normal @ com + eq[i, 3]))
        faces.append(SupportFace(normal, height, _face_margin(verts, normal, com)))
    return faces


def choose_face(
    faces: list[SupportFace],
    min_margin: float,
    rng: np.random.Generator,
    height_tol: float = 1e-3,
) -> SupportFace:
    """Pick a face to rest on: stable with ``min_margin`` in [m], lowest centre of mass.

    Among the faces whose margin reaches ``min_margin``, those whose centre-of-mass
    height is within ``height_tol`` in [m] of the lowest are equally likely (a cube lands
    on any face). If no face has the margin, the one with the largest margin is used.
    """
    stable = [f for f in faces if f.margin >= min_margin]
    if not stable:
        return max(faces, key=lambda f: f.margin)
    lowest = min(f.com_height for f in stable)
    best = [f for f in stable if f.com_height <= lowest + height_tol]
    return best[int(rng.integers(len(best)))]
