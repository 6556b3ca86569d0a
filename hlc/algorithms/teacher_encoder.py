"""Teacher encoder: an MLP on the privileged object state and the shape latent."""

from __future__ import annotations

import torch
import torch.nn as nn
from rsl_rl.modules import MLP


class TeacherEncoder(nn.Module):
    """Map the teacher's privileged inputs (concatenated) to the latent ``l``.

    Args:
        input_dim: Dimension of the concatenated privileged inputs (object pose, shape latent).
        latent_dim: Dimension of the latent ``l``.
        hidden_dims: Hidden layers of the MLP.
        activation: Activation (rsl-rl name).
    """

    def __init__(
        self,
        input_dim: int,
        latent_dim: int = 32,
        hidden_dims: tuple[int, ...] | list[int] = (128, 64),
        activation: str = "elu",
    ) -> None:
        super().__init__()
        if input_dim < 1 or latent_dim < 1:
            raise ValueError(
                f"input_dim and latent_dim must be >= 1, got {input_dim}, {latent_dim}"
            )
        self.input_dim = input_dim
        self.latent_dim = latent_dim
        self.mlp = MLP(input_dim, latent_dim, list(hidden_dims), activation)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Return the latent, shape (B, latent_dim), of inputs of shape (B, input_dim)."""
        return self.mlp(x)
