"""Truly concave objects built from convex pieces: cups, bowls and U-channels.

MuJoCo collides every geom as a convex shape, so the cavity exists only because the
walls are separate boxes. Origins are at the centre of the bottom face.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from robots.scene.objects.piece import ShapePiece

#: Number of wall boxes around a cup or a bowl.
RING_SEGMENTS = 12


def _quat(rotation: Rotation) -> np.ndarray:
    return rotation.as_quat(scalar_first=True)


def make_cup(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a cup: a ring of wall boxes (a 12-gon prism shell) on a disc base.

    Outer radius 3-4 cm, walls 4-6 mm thick, 5-9 cm tall. The walls' outer corners meet,
    their inner corners overlap; the base sits inside the walls' thickness.
    """
    radius = rng.uniform(0.03, 0.04)
    wall = rng.uniform(0.004, 0.006)
    height = rng.uniform(0.05, 0.09)
    base = rng.uniform(0.005, 0.008)
    half_len = radius * np.tan(np.pi / RING_SEGMENTS)
    pieces = [ShapePiece("cylinder", [radius - wall / 2, base / 2], pos=[0, 0, base / 2])]
    for k in range(RING_SEGMENTS):
        theta = 2 * np.pi * k / RING_SEGMENTS
        rho = radius - wall / 2
        pieces.append(
            ShapePiece(
                "box",
                [wall / 2, half_len, height / 2],
                pos=[rho * np.cos(theta), rho * np.sin(theta), height / 2],
                quat=_quat(Rotation.from_euler("z", theta)),
            )
        )
    return pieces


def make_bowl(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a bowl: a ring of outward-leaning wall boxes around a disc base.

    Bottom radius 2.5-3.5 cm, walls 3-4.5 cm long leaning out by 20-35 degrees.
    """
    radius = rng.uniform(0.025, 0.035)
    wall = rng.uniform(0.004, 0.006)
    length = rng.uniform(0.03, 0.045)
    lean = np.deg2rad(rng.uniform(20.0, 35.0))
    base = rng.uniform(0.005, 0.008)
    top_radius = radius + length * np.sin(lean) + wall
    half_len = top_radius * np.tan(np.pi / RING_SEGMENTS)
    dip = wall / 2 * np.sin(lean)  # the outer bottom edge of a leaning wall is this low
    pieces = [ShapePiece("cylinder", [radius - wall / 2, base / 2], pos=[0, 0, base / 2 - dip])]
    rho = radius - wall / 2 + length / 2 * np.sin(lean)
    z = length / 2 * np.cos(lean)
    for k in range(RING_SEGMENTS):
        theta = 2 * np.pi * k / RING_SEGMENTS
        rot = Rotation.from_euler("z", theta) * Rotation.from_euler("y", lean)
        pieces.append(
            ShapePiece(
                "box",
                [wall / 2, half_len, length / 2],
                pos=[rho * np.cos(theta), rho * np.sin(theta), z],
                quat=_quat(rot),
            )
        )
    return pieces


def make_u_channel(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a U-channel: a base plate and two side walls, 5-8 cm wide, 3-6 cm tall."""
    width = rng.uniform(0.05, 0.08)
    length = rng.uniform(0.05, 0.1)
    height = rng.uniform(0.03, 0.06)
    wall = rng.uniform(0.005, 0.01)
    base = rng.uniform(0.005, 0.01)
    pieces = [ShapePiece("box", [width / 2, length / 2, base / 2], pos=[0, 0, base / 2])]
    for side in (-1.0, 1.0):
        pieces.append(
            ShapePiece(
                "box",
                [wall / 2, length / 2, height / 2],
                pos=[side * (width - wall) / 2, 0, height / 2],
            )
        )
    return pieces


CONCAVE_MAKERS = (make_cup, make_bowl, make_u_channel)


def make_concave(rng: np.random.Generator) -> list[ShapePiece]:
    """Return a cup, a bowl or a U-channel, equally likely."""
    return CONCAVE_MAKERS[int(rng.integers(len(CONCAVE_MAKERS)))](rng)
