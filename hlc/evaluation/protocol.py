"""EvalProtocol: a seeded list of episodes (category x terrain x start distance x height)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hlc.env.config import EnvConfig
from hlc.env.episode import EpisodeSampler, EpisodeSpec, default_sampler
from hlc.env.randomization import draw_params
from hlc.env.scene_pool import ScenePool
from robots.scene import OBJECT_CATEGORIES, TERRAINS
from robots.validation import check_choice, check_int, check_range, check_seed


@dataclass(frozen=True)
class EvalProtocol:
    """Which episodes an evaluation runs; the same seed gives the same episodes."""

    episodes_per_category: int = 20
    """Episodes per object category."""
    categories: tuple[str, ...] = OBJECT_CATEGORIES
    """Object categories."""
    terrains: tuple[str, ...] = TERRAINS
    """Terrains, cycled through over the episodes."""
    start_distances: tuple[float, ...] = (0.1, 0.3, 0.5)
    """Start distances in [m] from the approach pose, cycled through (the reference's bins)."""
    table_height_range: tuple[float, float] = (0.0, 0.6)
    """Table heights in [m], stratified over this range (0.5-0.6 is the stretch band)."""
    seed: int = 0
    """Seeds the episodes' remaining randomization."""

    def __post_init__(self) -> None:
        check_int("episodes_per_category", self.episodes_per_category, 1, 100_000)
        for name, values, allowed in (
            ("categories", self.categories, OBJECT_CATEGORIES),
            ("terrains", self.terrains, TERRAINS),
        ):
            if not values:
                raise ValueError(f"{name} must name at least one of {list(allowed)}")
            for v in values:
                check_choice(name, v, allowed)
        if not self.start_distances:
            raise ValueError("start_distances must hold at least one distance")
        for d in self.start_distances:
            check_range("start_distances", d, 0.0, 1.0)
        lo, hi = self.table_height_range
        check_range("table_height_range[0]", lo, 0.0, 0.6)
        check_range("table_height_range[1]", hi, lo, 0.6)
        check_seed("seed", self.seed)

    @property
    def num_episodes(self) -> int:
        """Total episodes."""
        return self.episodes_per_category * len(self.categories)

    def specs(self, cfg: EnvConfig, pool: ScenePool) -> list[EpisodeSpec]:
        """Return the episodes, tagged 0..num_episodes-1, on ``pool``'s scenes."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 7]))
        lo, hi = self.table_height_range
        n = self.episodes_per_category
        out: list[EpisodeSpec] = []
        for category in self.categories:
            heights = lo + (rng.permutation(n) + rng.uniform(0, 1, n)) / n * (hi - lo)
            for j in range(n):
                # Cycle terrains and distances over the whole protocol, so small
                # protocols still cover them evenly.
                idx = len(out)
                terrain = self.terrains[idx % len(self.terrains)]
                choices = pool.matching(terrain=terrain, category=category)
                if not choices:
                    raise ValueError(
                        f"the scene pool holds no ({terrain}, {category}) scene; "
                        "raise pool_size or include the terrain/category in the env config"
                    )
                params = draw_params(
                    rng, cfg.friction_range, cfg.base_mass_range, cfg.com_offset, (0.0, 0.0)
                )
                params = dataclasses.replace(params, table_height=float(heights[j]))
                dist_index = (idx // len(self.terrains)) % len(self.start_distances)
                out.append(
                    EpisodeSpec(
                        pool_index=int(rng.choice(choices)),
                        start_distance=float(self.start_distances[dist_index]),
                        start_angle=float(rng.uniform(-np.pi, np.pi)),
                        heading_error=float(rng.uniform(-cfg.heading_range, cfg.heading_range)),
                        object_depth=float(rng.uniform(0.0, 1.0)),
                        object_lateral=float(rng.uniform(-1.0, 1.0)),
                        object_yaw=float(rng.uniform(-np.pi, np.pi)),
                        params=params,
                        tag=len(out),
                    )
                )
        return out


class EvalSampler:
    """Hands out a protocol's episodes in order; once they are all out, untagged fillers.

    Use as the env's ``sampler`` factory: ``LocoManipEnv(cfg, sampler=EvalSampler(p))``.
    """

    def __init__(self, protocol: EvalProtocol, shard_index: int = 0, num_shards: int = 1) -> None:
        if not 0 <= shard_index < num_shards:
            raise ValueError(f"shard_index must be in [0, {num_shards}); got {shard_index}")
        self.protocol = protocol
        self.shard_index, self.num_shards = shard_index, num_shards
        self.specs: list[EpisodeSpec] = []
        self._next = 0
        self._filler: EpisodeSampler | None = None

    def __call__(self, cfg: EnvConfig, pool: ScenePool) -> EpisodeSampler:
        """Draw the protocol's episodes on ``pool`` and return the sampler."""
        self.specs = self.protocol.specs(cfg, pool)[self.shard_index :: self.num_shards]
        self._next = 0
        self._filler = default_sampler(cfg, pool)
        return self._sample

    def shard(self, index: int, count: int) -> EvalSampler:
        """Return the sampler of worker ``index`` of ``count``: every ``count``-th episode."""
        return EvalSampler(self.protocol, index, count)

    @property
    def remaining(self) -> int:
        """Episodes not yet handed out."""
        return len(self.specs) - self._next

    def _sample(self, env_id: int, rng: np.random.Generator) -> EpisodeSpec:
        if self._next < len(self.specs):
            self._next += 1
            return self.specs[self._next - 1]
        return self._filler(env_id, rng)
