"""Closed-form geometry of MuJoCo primitives and of convex hulls, in their local frame.

Local frames follow MuJoCo: centred at the origin, the cylinder's and the capsule's axis
along z; sizes are MuJoCo sizes in [m] (radii, half extents, half lengths).
"""

from __future__ import annotations

import math
import weakref

import numpy as np
from scipy.spatial import ConvexHull

_THOMSEN_P = 1.6075
_CIRCLE_POINTS = 48
_SPHERE_POINTS = 256


def volume(kind: str, size: np.ndarray) -> float:
    """Return the volume in [m^3] of a primitive."""
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * size[0] ** 3
    if kind == "ellipsoid":
        return 4.0 / 3.0 * math.pi * float(np.prod(size))
    if kind == "box":
        return 8.0 * float(np.prod(size))
    if kind == "cylinder":
        return math.pi * size[0] ** 2 * 2.0 * size[1]
    if kind == "capsule":
        return math.pi * size[0] ** 2 * 2.0 * size[1] + 4.0 / 3.0 * math.pi * size[0] ** 3
    raise ValueError(f"unknown primitive {kind!r}")


def area(kind: str, size: np.ndarray) -> float:
    """Return the surface area in [m^2] of a primitive."""
    if kind == "sphere":
        return 4.0 * math.pi * size[0] ** 2
    if kind == "ellipsoid":
        a, b, c = size**_THOMSEN_P
        return 4.0 * math.pi * ((a * b + a * c + b * c) / 3.0) ** (1.0 / _THOMSEN_P)
    if kind == "box":
        x, y, z = size
        return 8.0 * (x * y + y * z + x * z)
    if kind == "cylinder":
        r, h = size
        return 4.0 * math.pi * r * h + 2.0 * math.pi * r**2
    if kind == "capsule":
        r, h = size
        return 4.0 * math.pi * r * h + 4.0 * math.pi * r**2
    raise ValueError(f"unknown primitive {kind!r}")


def sdf(kind: str, size: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Return the signed distance in [m] of local points ``p`` (n, 3) to a primitive.

    Exact for every primitive but the ellipsoid, whose first-order estimate is exact on
    the surface and has the right gradient there.
    """
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - size[0]
    if kind == "ellipsoid":
        k0 = np.linalg.norm(p / size, axis=1)
        k1 = np.linalg.norm(p / size**2, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = k0 * (k0 - 1.0) / k1
        return np.where(k1 > 0, d, -float(np.min(size)))
    if kind == "box":
        q = np.abs(p) - size
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)
    if kind == "cylinder":
        q = np.stack([np.hypot(p[:, 0], p[:, 1]) - size[0], np.abs(p[:, 2]) - size[1]], 1)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)
    if kind == "capsule":
        q = p.copy()
        q[:, 2] -= np.clip(p[:, 2], -size[1], size[1])
        return np.linalg.norm(q, axis=1) - size[0]
    raise ValueError(f"unknown primitive {kind!r}")


def _unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _disc(n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    r = radius * np.sqrt(rng.uniform(size=n))
    phi = rng.uniform(0.0, 2.0 * math.pi, size=n)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def sample(kind: str, size: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Return ``n`` area-uniform surface points (n, 3) of a primitive, local frame."""
    if kind == "sphere":
        return size[0] * _unit_vectors(n, rng)
    if kind == "ellipsoid":
        # Map the unit sphere; the area element grows with |u / size|: rejection-sample it.
        out = np.empty((0, 3))
        bound = float(np.max(1.0 / size))
        while len(out) < n:
            u = _unit_vectors(2 * n + 16, rng)
            keep = rng.uniform(size=len(u)) * bound <= np.linalg.norm(u / size, axis=1)
            out = np.vstack([out, u[keep] * size])
        return out[:n]
    if kind == "box":
        x, y, z = size
        faces = np.array([y * z, x * z, x * y])
        axis = rng.choice(3, size=n, p=faces / faces.sum())
        p = rng.uniform(-1.0, 1.0, size=(n, 3)) * size
        sign = np.where(rng.uniform(size=n) < 0.5, -1.0, 1.0)
        p[np.arange(n), axis] = sign * size[axis]
        return p
    if kind in ("cylinder", "capsule"):
        r, h = size
        side = 4.0 * math.pi * r * h
        ends = 2.0 * math.pi * r**2 if kind == "cylinder" else 4.0 * math.pi * r**2
        on_side = rng.uniform(size=n) < side / (side + ends)
        p = np.empty((n, 3))
        m = int(on_side.sum())
        phi = rng.uniform(0.0, 2.0 * math.pi, size=m)
        p[on_side] = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-h, h, m)], 1)
        k = n - m
        if kind == "cylinder":
            z = np.where(rng.uniform(size=k) < 0.5, -h, h)
            p[~on_side] = np.column_stack([_disc(k, r, rng), z])
        else:
            u = r * _unit_vectors(k, rng)
            u[:, 2] += np.where(u[:, 2] >= 0.0, h, -h)
            p[~on_side] = u
        return p
    raise ValueError(f"unknown primitive {kind!r}")


def support(kind: str, size: np.ndarray, d: np.ndarray) -> float:
    """Return ``max p . d`` over a primitive (its support function), local frame, in [m]."""
    if kind == "sphere":
        return float(size[0] * np.linalg.norm(d))
    if kind == "ellipsoid":
        return float(np.linalg.norm(size * d))
    if kind == "box":
        return float(np.abs(d) @ size)
    if kind == "cylinder":
        return float(size[0] * math.hypot(d[0], d[1]) + size[1] * abs(d[2]))
    if kind == "capsule":
        return float(size[0] * np.linalg.norm(d) + size[1] * abs(d[2]))
    raise ValueError(f"unknown primitive {kind!r}")


def _fibonacci_sphere(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z**2)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def hull_points(kind: str, size: np.ndarray) -> np.ndarray:
    """Return points (k, 3) on a primitive whose convex hull approximates it from inside."""
    if kind == "sphere":
        return size[0] * _fibonacci_sphere(_SPHERE_POINTS)
    if kind == "ellipsoid":
        return size * _fibonacci_sphere(_SPHERE_POINTS)
    if kind == "box":
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * size
    phi = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS, endpoint=False)
    ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1) * size[0]
    if kind == "cylinder":
        return np.vstack([ring + [0, 0, size[1]], ring - [0, 0, size[1]]])
    if kind == "capsule":
        cap = size[0] * _fibonacci_sphere(_SPHERE_POINTS)
        cap[:, 2] += np.where(cap[:, 2] >= 0.0, size[1], -size[1])
        return np.vstack([cap, ring + [0, 0, size[1]], ring - [0, 0, size[1]]])
    raise ValueError(f"unknown primitive {kind!r}")


# --- convex hulls -------------------------------------------------------------------------
def hull_centroid(hull: ConvexHull) -> np.ndarray:
    """Return the centre of volume (3,) of a 3-D convex hull."""
    o = hull.points[hull.vertices].mean(axis=0)
    tri = hull.points[hull.simplices] - o
    vol = np.abs(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))) / 6.0
    centres = o + tri.sum(axis=1) / 4.0
    return (vol[:, None] * centres).sum(axis=0) / vol.sum()


def sample_hull(hull: ConvexHull, n: int, rng: np.random.Generator) -> np.ndarray:
    """Return ``n`` area-uniform points (n, 3) on the boundary of a convex hull."""
    tri = hull.points[hull.simplices]
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    idx = rng.choice(len(tri), size=n, p=areas / areas.sum())
    s = np.sqrt(rng.uniform(size=(n, 1)))
    t = rng.uniform(size=(n, 1))
    a, b, c = tri[idx, 0], tri[idx, 1], tri[idx, 2]
    return (1.0 - s) * a + s * (1.0 - t) * b + s * t * c


#: Per-hull constants of :func:`hull_sdf` (corners, edges, in-triangle normals).
_HULL_QUERY: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _hull_query(hull: ConvexHull) -> tuple[np.ndarray, ...]:
    got = _HULL_QUERY.get(hull)
    if got is None:
        tri = hull.points[hull.simplices]
        a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
        normal = np.cross(b - a, c - a)
        corners = np.stack([a, b, c])  # (3, T, 3): each edge's start u
        edges = np.stack([b - a, c - b, a - c])  # (3, T, 3): v - u
        # (v - u) x (q - u) . n >= 0  <=>  (q - u) . (n x (v - u)) >= 0
        inward = np.cross(normal[None], edges)
        got = (hull.equations, corners, edges, inward, (edges * edges).sum(axis=2))
        _HULL_QUERY[hull] = got
    return got


def hull_sdf(hull: ConvexHull, points: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Return the exact signed distance in [m] of points (n, 3) to a convex hull."""
    eq, corners, edges, inward, length2 = _hull_query(hull)
    out = np.empty(len(points))
    for start in range(0, len(points), chunk):
        p = points[start : start + chunk]
        plane = p @ eq[:, :3].T + eq[:, 3]  # (n, T): signed distance to each face's plane
        inside = plane.max(axis=1)
        d = p[:, None, None, :] - corners[None]  # (n, 3, T, 3)
        # Closest point: the projection when it falls in the triangle, else an edge.
        in_tri = (np.einsum("nktj,ktj->nkt", d, inward) >= 0.0).all(axis=1)
        t = np.clip(np.einsum("nktj,ktj->nkt", d, edges) / length2, 0.0, 1.0)
        gap = d - t[..., None] * edges
        edge = np.sqrt((gap * gap).sum(axis=3)).min(axis=1)
        dist = np.where(in_tri, np.abs(plane), edge).min(axis=1)
        out[start : start + chunk] = np.where(inside > 0.0, dist, inside)
    return out
