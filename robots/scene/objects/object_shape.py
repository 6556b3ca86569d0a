"""A graspable rigid object: a union of convex pieces with a mass and a friction."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from robots.conventions import GROUP_OBJECT, WORLD_CONAFFINITY, WORLD_CONTYPE
from robots.scene.checks import check_rng
from robots.scene.objects.piece import GEOM_TYPES, ShapePiece
from robots.scene.objects.support_face import choose_face, rotation_between, support_faces
from robots.validation import check_finite, check_int, check_positive, check_shape

#: Contact dimension of object geoms: sliding, torsional and rolling friction.
OBJECT_CONDIM = 6
#: Torsional and rolling friction coefficients in [m] of object geoms.
OBJECT_SPIN_FRICTION = 0.005
OBJECT_ROLL_FRICTION = 1e-4
#: A surface point of one piece this far inside another in [m] is not on the outer surface.
_INSIDE_TOL = 1e-9
#: A resting face must hold the centre of mass's projection this far inside its boundary:
#: ``REST_MARGIN_FRACTION`` of the object's radius, at least ``REST_MARGIN_MIN`` in [m].
REST_MARGIN_MIN = 0.002
REST_MARGIN_FRACTION = 0.1


def _canonical_quat(rotation: Rotation) -> np.ndarray:
    q = rotation.as_quat(scalar_first=True)
    return q if q[0] >= 0.0 else -q


@dataclass(frozen=True, eq=False)
class ObjectShape:
    """A rigid object made of convex pieces, everything in the object frame.

    The collision shape is the union of the pieces, so concave objects are exact. The
    body's mass is split over the pieces by volume (overlaps count twice, as MuJoCo
    counts them), so the centre of mass here and in MuJoCo agree.
    """

    category: str
    """The object category (one of ``OBJECT_CATEGORIES``)."""
    pieces: tuple[ShapePiece, ...]
    """Convex pieces in the object frame."""
    mass: float
    """Total mass in [kg]."""
    friction: float
    """Sliding friction coefficient (dimensionless)."""
    rgba: tuple[float, float, float, float] = field(default=(0.8, 0.3, 0.2, 1.0))
    """Display colour."""

    def __post_init__(self) -> None:
        if not self.pieces:
            raise ValueError("pieces must hold at least one ShapePiece")
        object.__setattr__(self, "pieces", tuple(self.pieces))
        check_positive("mass", self.mass)
        check_positive("friction", self.friction)

    # --- mass properties --------------------------------------------------------------------
    @cached_property
    def piece_masses(self) -> np.ndarray:
        """Mass in [kg] of every piece: ``mass`` split by piece volume."""
        vol = np.array([p.volume for p in self.pieces])
        return self.mass * vol / vol.sum()

    @cached_property
    def com(self) -> np.ndarray:
        """Centre of mass (3,) in [m] in the object frame."""
        centres = np.array([p.centroid for p in self.pieces])
        return self.piece_masses @ centres / self.mass

    @cached_property
    def radius(self) -> float:
        """Largest distance in [m] from the centre of mass to the object's surface."""
        return float(
            max(np.linalg.norm(p.hull_points() - self.com, axis=1).max() for p in self.pieces)
        )

    # --- geometry ---------------------------------------------------------------------------
    def sdf(self, points: np.ndarray) -> np.ndarray:
        """Signed distance in [m] of object-frame points (n, 3) to the object (< 0 inside).

        The minimum over the pieces: exact outside the object and on its surface.
        """
        pts = np.atleast_2d(check_finite("points", points))
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points must have shape (n, 3); got {pts.shape}")
        if len(self.pieces) == 1:  # most objects: no list to reduce
            return self.pieces[0].sdf(pts)
        return np.min([p.sdf(pts) for p in self.pieces], axis=0)

    def support(self, direction: np.ndarray) -> float:
        """Return ``max p . direction`` in [m] over the object, object frame."""
        return max(p.support(direction) for p in self.pieces)

    def sample_surface(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Return ``n`` area-uniform points (n, 3) on the outer surface, object frame.

        Points of a piece that lie inside another piece are dropped (and redrawn), so only
        the union's outer surface is covered.
        """
        n = check_int("n", n, 1)
        check_rng(rng)
        areas = np.array([p.area for p in self.pieces])
        kept: list[np.ndarray] = []
        count = 0
        while count < n:
            draws = rng.multinomial(max(n - count, 16) * 2, areas / areas.sum())
            for i, (piece, k) in enumerate(zip(self.pieces, draws, strict=True)):
                if k == 0:
                    continue
                pts = piece.sample_surface(int(k), rng)
                for j, other in enumerate(self.pieces):
                    if j != i and len(pts):
                        pts = pts[other.sdf(pts) >= -_INSIDE_TOL]
                kept.append(pts)
                count += len(pts)
        points = np.vstack(kept)
        return points[rng.permutation(len(points))[:n]]

    def rest_pose(self, rng: np.random.Generator) -> tuple[np.ndarray, float]:
        """Return a stable resting orientation and the origin's height above the support.

        The orientation is a unit quaternion (w, x, y, z) of the object in the world, with
        a random yaw; the height in [m] puts the object's lowest point on the plane z = 0.
        A sphere gets a random orientation, an ellipsoid rests on its shortest axis; other
        objects rest on the hull face nearest to the centre of mass among those whose
        support polygon contains its projection with a margin (statically stable).
        """
        check_rng(rng)
        yaw = float(rng.uniform(-np.pi, np.pi))
        single = self.pieces[0] if len(self.pieces) == 1 else None
        if single is not None and single.kind == "sphere":
            rot = Rotation.random(rng=rng)
        elif single is not None and single.kind == "ellipsoid":
            axis = single.rotation[:, int(np.argmin(single.size))]
            down = axis if rng.uniform() < 0.5 else -axis
            rot = Rotation.from_euler("z", yaw) * rotation_between(down, np.array([0, 0, -1.0]))
        else:
            points = np.vstack([p.hull_points() for p in self.pieces])
            faces = support_faces(points, self.com)
            margin = max(REST_MARGIN_MIN, REST_MARGIN_FRACTION * self.radius)
            face = choose_face(faces, margin, rng)
            rot = face.rotation(yaw)
        down = rot.inv().apply([0.0, 0.0, -1.0])
        return _canonical_quat(rot), self.support(down)

    # --- MuJoCo -----------------------------------------------------------------------------
    def geom_names(self, name: str = "object") -> list[str]:
        """Names of the geoms ``add_to`` creates for body ``name``."""
        return [f"{name}_geom{i}" for i in range(len(self.pieces))]

    def add_to(
        self,
        spec: mujoco.MjSpec,
        name: str = "object",
        pos: Sequence[float] = (0.0, 0.0, 0.0),
        quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    ) -> mujoco.MjsBody:
        """Add the object to ``spec`` as a free body named ``name`` at world pose (pos, quat).

        Geoms are named ``f"{name}_geom{i}"``, meshes ``f"{name}_mesh{i}"``; positions in
        [m], ``quat`` a (w, x, y, z) quaternion. MuJoCo computes the inertia from the geoms.
        """
        if not isinstance(name, str) or not name:
            raise ValueError(f"name must be a non-empty string; got {name!r}")
        pos_arr = check_shape("pos", pos, (3,))
        quat_arr = check_shape("quat", quat, (4,))
        if np.linalg.norm(quat_arr) < 1e-9:
            raise ValueError("quat must be a non-zero quaternion (w, x, y, z)")
        if spec.body(name) is not None:
            raise ValueError(f"name must be unused in the spec; a body {name!r} exists")
        body = spec.worldbody.add_body(
            name=name, pos=pos_arr, quat=quat_arr / np.linalg.norm(quat_arr)
        )
        body.add_freejoint(name=f"{name}_freejoint")
        friction = [self.friction, OBJECT_SPIN_FRICTION, OBJECT_ROLL_FRICTION]
        for i, (piece, mass) in enumerate(zip(self.pieces, self.piece_masses, strict=True)):
            geom = body.add_geom(
                name=f"{name}_geom{i}",
                type=GEOM_TYPES[piece.kind],
                pos=piece.pos,
                quat=piece.quat,
                mass=float(mass),
                friction=friction,
                condim=OBJECT_CONDIM,
                group=GROUP_OBJECT,
                contype=WORLD_CONTYPE,
                conaffinity=WORLD_CONAFFINITY,
                rgba=list(self.rgba),
            )
            if piece.kind == "mesh":
                mesh_name = f"{name}_mesh{i}"
                spec.add_mesh(name=mesh_name, uservert=piece.vertices.ravel().tolist())
                geom.meshname = mesh_name
            else:
                geom.size = np.pad(piece.size, (0, 3 - len(piece.size)))
        return body
