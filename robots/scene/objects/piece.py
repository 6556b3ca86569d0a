"""One convex piece of an object: a MuJoCo primitive or a convex mesh, posed in the object frame."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import mujoco
import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from robots.scene.objects import primitive_geometry as pg

PieceKind = Literal["sphere", "box", "cylinder", "capsule", "ellipsoid", "mesh"]

#: MuJoCo geom type of every piece kind.
GEOM_TYPES: dict[str, mujoco.mjtGeom] = {
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "mesh": mujoco.mjtGeom.mjGEOM_MESH,
}

_SIZE_LEN = {"sphere": 1, "box": 3, "cylinder": 2, "capsule": 2, "ellipsoid": 3, "mesh": 0}


@dataclass(frozen=True, eq=False)
class ShapePiece:
    """A convex piece of an object, in the object frame.

    Primitives follow MuJoCo's conventions: centred at ``pos``, their axes (the cylinder's
    and the capsule's along local z) rotated by ``quat``. A mesh piece is the convex hull
    of ``vertices`` (given in the piece frame), which is also what MuJoCo collides.
    """

    kind: PieceKind
    """One of ``sphere``, ``box``, ``cylinder``, ``capsule``, ``ellipsoid``, ``mesh``."""
    size: np.ndarray
    """MuJoCo size in [m]: sphere ``(r,)``, box half extents, cylinder and capsule
    ``(r, half_length)``, ellipsoid semi-axes; empty for a mesh."""
    pos: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """Position of the piece frame in the object frame in [m]."""
    quat: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    """Orientation of the piece frame in the object frame, unit quaternion (w, x, y, z)."""
    vertices: np.ndarray | None = None
    """Mesh vertices (k, 3) in [m] in the piece frame; only for ``kind == "mesh"``."""

    def __post_init__(self) -> None:
        if self.kind not in GEOM_TYPES:
            raise ValueError(f"kind must be one of {', '.join(GEOM_TYPES)}; got {self.kind!r}")
        size = np.asarray(self.size, dtype=float).reshape(-1)
        if size.shape != (_SIZE_LEN[self.kind],) or np.any(size <= 0):
            raise ValueError(f"size of a {self.kind} must be {_SIZE_LEN[self.kind]} values > 0")
        quat = np.asarray(self.quat, dtype=float).reshape(4)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "pos", np.asarray(self.pos, dtype=float).reshape(3))
        object.__setattr__(self, "quat", quat / np.linalg.norm(quat))
        if self.kind == "mesh":
            if self.vertices is None:
                raise ValueError("vertices are required for a mesh piece")
            object.__setattr__(self, "vertices", np.asarray(self.vertices, float).reshape(-1, 3))
        elif self.vertices is not None:
            raise ValueError("vertices are only allowed for a mesh piece")

    # --- frames -------------------------------------------------------------------------
    @cached_property
    def rotation(self) -> np.ndarray:
        """Rotation matrix (3, 3) of the piece frame in the object frame."""
        return Rotation.from_quat(self.quat, scalar_first=True).as_matrix()

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """Express object-frame points (n, 3) in the piece frame."""
        return (np.asarray(points, dtype=float) - self.pos) @ self.rotation

    def to_object(self, points: np.ndarray) -> np.ndarray:
        """Express piece-frame points (n, 3) in the object frame."""
        return np.asarray(points, dtype=float) @ self.rotation.T + self.pos

    @cached_property
    def hull(self) -> ConvexHull | None:
        """Convex hull of the mesh vertices in the piece frame (None for primitives)."""
        return ConvexHull(self.vertices) if self.kind == "mesh" else None

    # --- integral properties --------------------------------------------------------------
    @cached_property
    def volume(self) -> float:
        """Volume in [m^3] (for a mesh: of its convex hull, as MuJoCo computes it)."""
        if self.kind == "mesh":
            return float(self.hull.volume)
        return pg.volume(self.kind, self.size)

    @cached_property
    def area(self) -> float:
        """Surface area in [m^2] (the ellipsoid's by Thomsen's approximation, < 1.1 %)."""
        if self.kind == "mesh":
            return float(self.hull.area)
        return pg.area(self.kind, self.size)

    @cached_property
    def centroid(self) -> np.ndarray:
        """Centre of volume in [m] in the object frame."""
        if self.kind == "mesh":
            return self.to_object(pg.hull_centroid(self.hull)[None])[0]
        return self.pos.copy()

    # --- geometry queries -------------------------------------------------------------------
    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance in [m] of object-frame points (n, 3) to this piece."""
        local = self.to_local(np.atleast_2d(points))
        if self.kind == "mesh":
            return pg.hull_sdf(self.hull, local)
        return pg.sdf(self.kind, self.size, local)

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Return ``n`` area-uniform points (n, 3) on the surface, in the object frame."""
        if self.kind == "mesh":
            local = pg.sample_hull(self.hull, n, rng)
        else:
            local = pg.sample(self.kind, self.size, n, rng)
        return self.to_object(local)

    def support(self, direction: np.ndarray) -> float:
        """Support function: max of ``p . direction`` over the piece, object frame, in [m]."""
        d = np.asarray(direction, dtype=float)
        local = self.rotation.T @ d
        if self.kind == "mesh":
            reach = float(np.max(self.vertices @ local))
        else:
            reach = pg.support(self.kind, self.size, local)
        return float(self.pos @ d) + reach

    def hull_points(self) -> np.ndarray:
        """Points (k, 3) in the object frame whose convex hull approximates the piece from inside.

        Exact for boxes and meshes; curved surfaces are polygonised (flat caps stay exact).
        """
        if self.kind == "mesh":
            local = self.vertices[self.hull.vertices]
        else:
            local = pg.hull_points(self.kind, self.size)
        return self.to_object(local)

    def scaled(self, factor: float) -> ShapePiece:
        """Return this piece with every length multiplied by ``factor``."""
        return ShapePiece(
            kind=self.kind,
            size=self.size * factor,
            pos=self.pos * factor,
            quat=self.quat,
            vertices=None if self.vertices is None else self.vertices * factor,
        )
