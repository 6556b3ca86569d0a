"""Student encoder: a light PointNet on the segmented partial object point cloud."""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules import MLP
from rsl_rl.utils import resolve_nn_activation


class StudentEncoder(nn.Module):
    """PointNet: shared per-point MLP, masked max-pool, then a small MLP to the latent ``l``.

    The head also receives the fraction of valid points (so an empty cloud is distinguishable
    from one at the origin) and, when ``extra_dim > 0``, extra features such as proprioception.

    Args:
        latent_dim: Dimension of the latent ``l``.
        point_dims: Widths of the shared per-point MLP (last entry: pooled feature size).
        head_dims: Hidden layers of the MLP after the pool.
        extra_dim: Dimension of extra per-sample features fed to the head (0: none).
        activation: Activation (rsl-rl name).
    """

    def __init__(
        self,
        latent_dim: int = 32,
        point_dims: tuple[int, ...] | list[int] = (32, 64),
        head_dims: tuple[int, ...] | list[int] = (64,),
        extra_dim: int = 0,
        activation: str = "elu",
    ) -> None:
        super().__init__()
        if latent_dim < 1 or len(point_dims) == 0 or extra_dim < 0:
            raise ValueError(
                f"need latent_dim >= 1, non-empty point_dims, extra_dim >= 0; got "
                f"{latent_dim}, {point_dims}, {extra_dim}"
            )
        self.latent_dim = latent_dim
        self.extra_dim = extra_dim
        layers: list[nn.Module] = []
        width = 3
        for d in point_dims:
            layers += [nn.Linear(width, d), resolve_nn_activation(activation)]
            width = d
        self.point_mlp = nn.Sequential(*layers)
        self.pooled_dim = width
        self.head = MLP(width + 1 + extra_dim, latent_dim, list(head_dims), activation)

    def forward(
        self, points: torch.Tensor, mask: torch.Tensor, extra: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Encode clouds.

        Args:
            points: Points, shape (B, K, 3), in the robot frame [m].
            mask: Validity, shape (B, K); entries > 0.5 (or True) are valid points.
            extra: Extra features, shape (B, extra_dim), required iff ``extra_dim > 0``.

        Returns:
            The latent, shape (B, latent_dim). A cloud without valid points pools to zeros.
        """
        valid = mask > 0.5
        feats = self.point_mlp(points)
        feats = feats.masked_fill(~valid.unsqueeze(-1), float("-inf"))
        pooled = feats.amax(dim=1)
        any_valid = valid.any(dim=1, keepdim=True)
        pooled = torch.where(any_valid, pooled, torch.zeros_like(pooled))
        fraction = valid.to(points.dtype).mean(dim=1, keepdim=True)
        if extra is not None:
            x = torch.cat([pooled, fraction, extra], dim=-1)
        else:
            x = torch.cat([pooled, fraction], dim=-1)
        return self.head(x)
