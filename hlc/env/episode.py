"""EpisodeSpec: what one episode draws (scene, start, object pose, physics), and its sampler."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hlc.env.config import EnvConfig
from hlc.env.randomization import EpisodeParams, draw_params
from hlc.env.scene_pool import ScenePool


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode's randomization.

    The object is put near the table's front edge (``object_depth`` in [0, 1] across a
    0.12 m band behind the edge, ``object_lateral`` in [-1, 1] across the top); the
    robot's nominal approach pose is ``approach_distance`` in front of the object, facing
    it, and the start is ``start_distance`` from there in direction ``start_angle``
    (mirrored away from the table when it would start inside it), heading
    ``heading_error`` off facing the object.
    """

    pool_index: int
    start_distance: float
    start_angle: float
    heading_error: float
    object_depth: float
    object_lateral: float
    object_yaw: float
    params: EpisodeParams
    tag: int = -1
    """Caller's label (evaluation numbers its episodes; -1: not recorded)."""


EpisodeSampler = Callable[[int, np.random.Generator], EpisodeSpec]
"""``sampler(env_id, rng) -> EpisodeSpec``; the default draws everything from the config."""


def default_sampler(cfg: EnvConfig, pool: ScenePool) -> EpisodeSampler:
    """Draw every field uniformly from the ranges of ``cfg`` (pool entry uniformly)."""

    def sample(env_id: int, rng: np.random.Generator) -> EpisodeSpec:
        return EpisodeSpec(
            pool_index=int(rng.integers(len(pool))),
            start_distance=float(rng.uniform(*cfg.start_distance_range)),
            start_angle=float(rng.uniform(-np.pi, np.pi)),
            heading_error=float(rng.uniform(-cfg.heading_range, cfg.heading_range)),
            object_depth=float(rng.uniform(0.0, 1.0)),
            object_lateral=float(rng.uniform(-1.0, 1.0)),
            object_yaw=float(rng.uniform(-np.pi, np.pi)),
            params=draw_params(
                rng, cfg.friction_range, cfg.base_mass_range, cfg.com_offset, cfg.table_height_range
            ),
        )

    return sample
