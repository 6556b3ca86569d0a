"""``ShapeEncoder``: a small PointNet++-style encoder of object-frame point clouds.

Two set-abstraction levels (farthest-point sampling, ball-query grouping, a shared MLP
on centroid-relative coordinates and max pooling) and a global set abstraction map a
(B, N, 3) cloud in [m] to a (B, latent_dim) latent. It runs once per object (the teacher's
shape latent is cached), so it favours clarity over speed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import NamedTuple

import torch
from torch import nn

from hlc.perception.sampling import ball_query, farthest_point_sample, gather_points


@dataclass(frozen=True)
class ShapeEncoderConfig:
    """Architecture of :class:`ShapeEncoder`; validated when built."""

    num_points: int = 256
    """Points per input cloud N, >= the first level's centroids."""
    latent_dim: int = 32
    """Size of the output latent, >= 1."""
    centroids: tuple[int, int] = (64, 16)
    """Centroids of the two set-abstraction levels (decreasing)."""
    radii: tuple[float, float] = (0.015, 0.035)
    """Ball-query radii in [m] of the two levels (objects are 4-8 cm across)."""
    group_size: tuple[int, int] = (16, 16)
    """Neighbours grouped per centroid at each level."""
    widths: tuple[tuple[int, ...], tuple[int, ...], tuple[int, ...]] = (
        (32, 32, 64),
        (64, 64, 128),
        (128, 256),
    )
    """Shared-MLP widths of level 1, level 2 and the global set abstraction."""
    position_scale: float = 20.0
    """Coordinates are multiplied by this in [1/m] before the global MLP (5 cm -> 1)."""

    def __post_init__(self) -> None:
        for name in ("num_points", "latent_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
        for name in ("centroids", "radii", "group_size"):
            value = getattr(self, name)
            if not isinstance(value, tuple) or len(value) != 2:
                raise ValueError(f"{name} must be a tuple of 2 entries; got {value!r}")
        m1, m2 = self.centroids
        if not (isinstance(m1, int) and isinstance(m2, int) and self.num_points >= m1 >= m2 >= 1):
            raise ValueError(
                f"centroids must be integers with num_points >= c1 >= c2 >= 1; got {self.centroids}"
            )
        if not all(r > 0.0 for r in self.radii):
            raise ValueError(f"radii must be > 0 [m]; got {self.radii}")
        if not (1 <= self.group_size[0] <= self.num_points and 1 <= self.group_size[1] <= m1):
            raise ValueError(
                f"group_size must be in [1, num_points] and [1, c1]; got {self.group_size}"
            )
        if len(self.widths) != 3 or not all(len(w) >= 1 and min(w) >= 1 for w in self.widths):
            raise ValueError(f"widths must be 3 non-empty tuples of sizes >= 1; got {self.widths}")
        if not self.position_scale > 0.0:
            raise ValueError(f"position_scale must be > 0 [1/m]; got {self.position_scale}")

    def to_dict(self) -> dict:
        """Return the configuration as plain JSON types (lists for tuples)."""
        return {k: _to_lists(v) for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> ShapeEncoderConfig:
        """Build a configuration from :meth:`to_dict`'s output.

        Raises:
            ValueError: on a missing or unknown field.
        """
        names = {f.name for f in fields(cls)}
        if set(data) != names:
            raise ValueError(
                f"shape encoder config fields differ: missing {sorted(names - set(data))}, "
                f"unknown {sorted(set(data) - names)}"
            )
        return cls(**{k: _to_tuples(v) for k, v in data.items()})


def _to_lists(value: object) -> object:
    return [_to_lists(v) for v in value] if isinstance(value, (tuple, list)) else value


def _to_tuples(value: object) -> object:
    return tuple(_to_tuples(v) for v in value) if isinstance(value, (tuple, list)) else value


def _mlp(sizes: list[int]) -> nn.Sequential:
    """Shared point-wise MLP (Linear + ReLU on the last axis), ReLU after every layer."""
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class Grouping(NamedTuple):
    """Sampling and grouping indices of both set-abstraction levels for a batch.

    They depend only on distances between points, so they hold for any rotation (or
    translation) of the same clouds: training computes them once per cloud.
    """

    centres1: torch.Tensor
    """(B, M1) level-1 centroid indices into the N input points."""
    groups1: torch.Tensor
    """(B, M1, k1) level-1 neighbour indices into the N input points."""
    centres2: torch.Tensor
    """(B, M2) level-2 centroid indices into the M1 level-1 centroids."""
    groups2: torch.Tensor
    """(B, M2, k2) level-2 neighbour indices into the M1 level-1 centroids."""


class SetAbstraction(nn.Module):
    """One set-abstraction level: FPS centroids, ball-query groups, MLP, max pool."""

    def __init__(
        self, centroids: int, radius: float, k: int, in_features: int, widths: tuple[int, ...]
    ) -> None:
        """Build a level of ``centroids`` groups of ``k`` points within ``radius`` [m]."""
        super().__init__()
        self.centroids, self.radius, self.k = centroids, radius, k
        self.mlp = _mlp([in_features + 3, *widths])

    def group(self, xyz: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Centroid (B, M) and neighbour (B, M, k) indices of (B, N, 3) positions [m]."""
        with torch.no_grad():
            centres = farthest_point_sample(xyz, self.centroids)
            groups = ball_query(xyz, gather_points(xyz, centres), self.radius, self.k)
        return centres, groups

    def forward(
        self,
        xyz: torch.Tensor,
        features: torch.Tensor | None,
        indices: tuple[torch.Tensor, torch.Tensor] | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Map (B, N, 3) positions [m] and (B, N, C) features to (B, M, 3), (B, M, C').

        ``indices`` are :meth:`group`'s output for ``xyz`` (None: computed here).
        """
        centre_idx, group_idx = self.group(xyz) if indices is None else indices
        centres = gather_points(xyz, centre_idx)
        local = (gather_points(xyz, group_idx) - centres[:, :, None, :]) / self.radius
        if features is not None:
            local = torch.cat([local, gather_points(features, group_idx)], dim=-1)
        return centres, self.mlp(local).amax(dim=2)


class ShapeEncoder(nn.Module):
    """PointNet++-style encoder: (B, N, 3) object-frame points [m] -> (B, latent_dim)."""

    def __init__(self, config: ShapeEncoderConfig | None = None) -> None:
        """Build the encoder; ``config`` None for the defaults."""
        super().__init__()
        config = ShapeEncoderConfig() if config is None else config
        if not isinstance(config, ShapeEncoderConfig):
            raise ValueError(f"config must be a ShapeEncoderConfig or None; got {config!r}")
        self.config = config
        w1, w2, wg = config.widths
        self.sa1 = SetAbstraction(config.centroids[0], config.radii[0], config.group_size[0], 0, w1)
        self.sa2 = SetAbstraction(
            config.centroids[1], config.radii[1], config.group_size[1], w1[-1], w2
        )
        self.global_mlp = _mlp([w2[-1] + 3, *wg])
        self.head = nn.Linear(wg[-1], config.latent_dim)

    def _check(self, points: torch.Tensor) -> None:
        n = self.config.num_points
        if points.dim() != 3 or points.shape[1:] != (n, 3):
            raise ValueError(f"points must have shape (B, {n}, 3); got {tuple(points.shape)}")

    def grouping(self, points: torch.Tensor) -> Grouping:
        """Both levels' sampling and grouping indices of (B, N, 3) clouds in [m]."""
        self._check(points)
        c1, g1 = self.sa1.group(points)
        c2, g2 = self.sa2.group(gather_points(points, c1))
        return Grouping(c1, g1, c2, g2)

    def forward(self, points: torch.Tensor, grouping: Grouping | None = None) -> torch.Tensor:
        """Encode (B, N, 3) clouds in [m], object frame, into (B, latent_dim) latents.

        Args:
            points: the clouds.
            grouping: :meth:`grouping` of the same clouds (or of rigidly moved copies);
                None computes it.

        Raises:
            ValueError: if ``points`` is not (B, num_points, 3).
        """
        self._check(points)
        g = self.grouping(points) if grouping is None else grouping
        xyz, feats = self.sa1(points, None, (g.centres1, g.groups1))
        xyz, feats = self.sa2(xyz, feats, (g.centres2, g.groups2))
        pooled = self.global_mlp(torch.cat([xyz * self.config.position_scale, feats], -1))
        return self.head(pooled.amax(dim=1))
