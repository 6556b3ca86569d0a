"""``ShapeLatentCache``: the frozen encoder's latent of each object, computed once."""

from __future__ import annotations

from collections.abc import Hashable
from pathlib import Path

import numpy as np
import torch

from hlc.perception.encoder_io import load_shape_encoder
from hlc.perception.shape_encoder import ShapeEncoder
from robots.scene.objects import ObjectShape

#: Seed of the canonical surface cloud an object's latent is computed from.
CANONICAL_CLOUD_SEED = 0


def canonical_cloud(shape: ObjectShape, num_points: int, seed: int = CANONICAL_CLOUD_SEED):
    """Return the object's canonical surface cloud (num_points, 3) float32 in [m], object frame.

    The same shape and seed always give the same points.
    """
    return shape.sample_surface(num_points, np.random.default_rng(seed)).astype(np.float32)


class ShapeLatentCache:
    """Latents (latent_dim,) float32 of objects, by a key the caller chooses.

    The key must identify the object's shape, e.g. ``(category, seed, size_scale)`` of
    the ``make_object`` call that drew it; the first :meth:`get` for a key encodes the
    object's canonical cloud, later ones return the stored array (read-only).
    """

    def __init__(
        self,
        encoder: ShapeEncoder | None = None,
        path: str | Path | None = None,
        cloud_seed: int = CANONICAL_CLOUD_SEED,
    ) -> None:
        """Use ``encoder``, or load the frozen one from ``path`` (None: the shipped file).

        Raises:
            ValueError: if both ``encoder`` and ``path`` are given, or ``cloud_seed`` < 0.
        """
        if encoder is not None and path is not None:
            raise ValueError("give encoder or path, not both")
        if isinstance(cloud_seed, bool) or not isinstance(cloud_seed, int) or cloud_seed < 0:
            raise ValueError(f"cloud_seed must be an integer >= 0; got {cloud_seed!r}")
        self.encoder = load_shape_encoder(path) if encoder is None else encoder
        self.cloud_seed = cloud_seed
        self._latents: dict[Hashable, np.ndarray] = {}
        self.hits = 0
        """Calls answered from the cache."""
        self.misses = 0
        """Calls that ran the encoder."""

    @property
    def latent_dim(self) -> int:
        """Size of every latent."""
        return self.encoder.config.latent_dim

    def __len__(self) -> int:
        return len(self._latents)

    def __contains__(self, key: Hashable) -> bool:
        return key in self._latents

    def get(self, key: Hashable, shape: ObjectShape) -> np.ndarray:
        """Return the latent (latent_dim,) float32 of ``shape``, cached under ``key``.

        ``shape`` is encoded only on the key's first call; on later calls it is not
        looked at, so one key must always mean one shape.
        """
        cached = self._latents.get(key)
        if cached is not None:
            self.hits += 1
            return cached
        if not isinstance(shape, ObjectShape):
            raise ValueError(f"shape must be an ObjectShape; got {type(shape).__name__}")
        cloud = canonical_cloud(shape, self.encoder.config.num_points, self.cloud_seed)
        was_training = self.encoder.training
        self.encoder.eval()
        with torch.no_grad():
            latent = self.encoder(torch.from_numpy(cloud)[None])[0].numpy().astype(np.float32)
        self.encoder.train(was_training)
        latent.flags.writeable = False
        self._latents[key] = latent
        self.misses += 1
        return latent

    def clear(self) -> None:
        """Forget every latent (after the encoder changed)."""
        self._latents.clear()
