"""Irregular compounds that fit no other category: L and T shapes, dumbbells, clusters."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from robots.scene.objects.piece import ShapePiece

_X_AXIS = Rotation.from_euler("y", np.pi / 2).as_quat(scalar_first=True)


def make_l_shape(rng: np.random.Generator) -> list[ShapePiece]:
    """Return an L of two bars, arms 5-9 cm long, 1.6-3 cm wide, 1.6-4 cm thick."""
    arm_a, arm_b = rng.uniform(0.025, 0.045, size=2)
    w, h = rng.uniform(0.008, 0.015), rng.uniform(0.008, 0.02)
    return [
        ShapePiece("box", [arm_a, w, h], pos=[arm_a - w, 0, h]),
        ShapePiece("box", [w, arm_b, h], pos=[0, w / 2 + arm_b, h]),
    ]


def make_t_shape(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a T: a cross bar with a thinner stem, 5-9 cm each way."""
    bar, stem = rng.uniform(0.025, 0.045, size=2)
    w, h = rng.uniform(0.008, 0.015), rng.uniform(0.01, 0.02)
    h_stem = h * rng.uniform(0.6, 1.0)
    return [
        ShapePiece("box", [bar, w, h], pos=[0, 0, h]),
        ShapePiece("box", [w * 0.8, stem, h_stem], pos=[0, w / 2 + stem, h_stem]),
    ]


def _hex_prism(radius: float, half_length: float) -> np.ndarray:
    """Vertices (12, 3) of a hexagonal prism along x."""
    phi = np.arange(6) * np.pi / 3
    ring = np.stack([np.zeros(6), radius * np.cos(phi), radius * np.sin(phi)], axis=1)
    return np.vstack([ring + [half_length, 0, 0], ring - [half_length, 0, 0]])


def make_dumbbell(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a dumbbell: a cylinder bar along x with a box or hexagonal weight at each end.

    The weights are wider than the bar, so it rests on them without rolling.
    """
    bar_r, bar_half = rng.uniform(0.007, 0.011), rng.uniform(0.025, 0.04)
    end, end_half = rng.uniform(0.016, 0.024), rng.uniform(0.008, 0.015)
    pieces = [ShapePiece("cylinder", [bar_r, bar_half], quat=_X_AXIS)]
    hexagonal = rng.uniform() < 0.5
    for side in (-1.0, 1.0):
        pos = [side * bar_half, 0.0, 0.0]
        if hexagonal:
            verts = _hex_prism(end, end_half)
            pieces.append(ShapePiece("mesh", np.zeros(0), pos=pos, vertices=verts))
        else:
            pieces.append(ShapePiece("box", [end_half, end, end], pos=pos))
    return pieces


def make_cluster(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a box core with 1-3 random primitives fused onto its surface."""
    core = ShapePiece("box", rng.uniform(0.015, 0.03, size=3))
    pieces = [core]
    for _ in range(int(rng.integers(1, 4))):
        kind = ("sphere", "box", "cylinder", "capsule")[int(rng.integers(4))]
        size = {"sphere": 1, "box": 3, "cylinder": 2, "capsule": 2}[kind]
        centre = core.sample_surface(1, rng)[0]
        quat = Rotation.random(rng=rng).as_quat(scalar_first=True)
        pieces.append(ShapePiece(kind, rng.uniform(0.008, 0.02, size=size), centre, quat))
    return pieces


OTHER_MAKERS = (make_l_shape, make_t_shape, make_dumbbell, make_cluster)


def make_other(rng: np.random.Generator) -> list[ShapePiece]:
    """Return an L, a T, a dumbbell or a cluster, equally likely."""
    return OTHER_MAKERS[int(rng.integers(len(OTHER_MAKERS)))](rng)
