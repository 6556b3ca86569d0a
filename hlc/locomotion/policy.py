"""LocomotionPolicy: the learned low level's network, with its checkpoint format.

An MLP (rsl-rl's ``MLP``, ELU) behind rsl-rl's ``EmpiricalNormalization`` of the
observation; the submodule names (``obs_normalizer``, ``mlp``) are those of rsl-rl's
``MLPModel``, so the weights move into an rsl-rl actor for PPO fine-tuning and back.

A checkpoint is one ``torch.save`` dict: ``state_dict`` plus ``meta`` (variant, the
observation terms, action size, hidden sizes, PD gains and the physics / control
periods it was trained with, and free-form ``provenance``). :func:`load_policy` refuses a
checkpoint whose observation layout differs from this code's, naming the terms.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from rsl_rl.modules import MLP, EmpiricalNormalization
from torch import nn

from hlc.io import atomic_write_bytes
from hlc.locomotion.observations import (
    ACTION_CLIP,
    action_dim,
    check_variant,
    observation_dim,
    observation_terms,
)

#: Checkpoint format version.
FORMAT = 1
#: PD gains and periods the policy runs with unless a checkpoint says otherwise.
DEFAULT_GAINS = {"kp_leg": 300.0, "kd_leg": 15.0, "kp_arm": 400.0, "kd_arm": 6.0}
PHYSICS_DT = 0.005
CONTROL_DT = 0.02


class LocomotionPolicy(nn.Module):
    """Normalized observation -> normalized joint-target action (deterministic).

    Args:
        variant: ``"legs"`` or ``"full"`` (see :mod:`hlc.locomotion.observations`).
        hidden_dims: MLP hidden sizes.
        gains: PD gains (:data:`DEFAULT_GAINS` keys) the targets are meant for.
        physics_dt, control_dt: simulation and policy periods in [s].
    """

    def __init__(
        self,
        variant: str = "legs",
        hidden_dims: tuple[int, ...] = (256, 256, 128),
        gains: dict[str, float] | None = None,
        physics_dt: float = PHYSICS_DT,
        control_dt: float = CONTROL_DT,
    ) -> None:
        super().__init__()
        self.variant = check_variant(variant)
        self.obs_dim = observation_dim(variant)
        self.action_dim = action_dim(variant)
        self.hidden_dims = tuple(int(h) for h in hidden_dims)
        self.gains = {**DEFAULT_GAINS, **(gains or {})}
        self.physics_dt = float(physics_dt)
        self.control_dt = float(control_dt)
        self.provenance: dict[str, Any] = {}
        self._np: tuple | None = None
        self.obs_normalizer = EmpiricalNormalization(self.obs_dim)
        self.mlp = MLP(self.obs_dim, self.action_dim, self.hidden_dims, "elu")

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Return the action (clipped to +-ACTION_CLIP) of observations ``(..., obs_dim)``."""
        return self.mlp(self.obs_normalizer(obs)).clamp(-ACTION_CLIP, ACTION_CLIP)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Return the action of one observation (numpy in, numpy out).

        Evaluated in numpy (float64) from a copy of the weights made on first use after
        :meth:`train`/:meth:`eval`/:meth:`load_state_dict`: one small MLP per 50 Hz
        tick costs ~30 us this way, against 0.4-1.2 ms through torch with two intra-op
        threads on a loaded 2-core machine. Matches :meth:`forward` to float32 rounding.
        """
        if self._np is None:
            self._np = self._numpy_weights()
        mean, std, layers = self._np
        x = (np.asarray(obs, dtype=float) - mean) / std
        for i, (w, b) in enumerate(layers):
            x = w @ x + b
            if i < len(layers) - 1:
                x = np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))  # ELU
        return np.clip(x, -ACTION_CLIP, ACTION_CLIP)

    def _numpy_weights(self) -> tuple[np.ndarray, np.ndarray, list]:
        norm = self.obs_normalizer
        with torch.no_grad():
            mean = norm._mean.squeeze(0).double().cpu().numpy()
            std = (norm._std.squeeze(0) + norm.eps).double().cpu().numpy()
            layers = [
                (m.weight.double().cpu().numpy(), m.bias.double().cpu().numpy())
                for m in self.mlp
                if isinstance(m, nn.Linear)
            ]
        return mean, std, layers

    def train(self, mode: bool = True) -> LocomotionPolicy:
        """Set the training mode (and drop :meth:`act`'s weight copy)."""
        self._np = None
        return super().train(mode)

    def load_state_dict(self, state_dict, strict: bool = True, assign: bool = False):
        """Load weights (and drop :meth:`act`'s weight copy)."""
        self._np = None
        return super().load_state_dict(state_dict, strict=strict, assign=assign)

    def meta(self) -> dict[str, Any]:
        """Return the checkpoint metadata of this policy."""
        return {
            "format": FORMAT,
            "variant": self.variant,
            "observation_terms": [list(t) for t in observation_terms(self.variant)],
            "action_dim": self.action_dim,
            "hidden_dims": list(self.hidden_dims),
            "gains": self.gains,
            "physics_dt": self.physics_dt,
            "control_dt": self.control_dt,
            "provenance": self.provenance,
        }

    def save(self, path: str | Path) -> None:
        """Write the checkpoint atomically (temp file, then rename)."""
        import io

        buf = io.BytesIO()
        torch.save({"meta": self.meta(), "state_dict": self.state_dict()}, buf)
        atomic_write_bytes(Path(path), buf.getvalue())


def check_layout(meta: dict[str, Any], path: str | Path = "checkpoint") -> None:
    """Raise ``ValueError`` unless ``meta``'s observation/action layout is this code's."""
    if meta.get("format") != FORMAT:
        raise ValueError(f"{path}: checkpoint format {meta.get('format')!r}; expected {FORMAT}")
    variant = meta.get("variant")
    if variant not in ("legs", "full"):
        raise ValueError(f"{path}: unknown policy variant {variant!r}")
    want = [list(t) for t in observation_terms(variant)]
    got = [list(t) for t in meta.get("observation_terms", [])]
    if got != want:
        names = {n for n, _ in want} ^ {n for n, _ in got}
        diff = [(g, w) for g, w in zip(got, want, strict=False) if g != w]
        raise ValueError(
            f"{path}: observation layout mismatch for variant {variant!r}: checkpoint has "
            f"{got}, this code expects {want} (terms differing: "
            f"{sorted(names) or [d[0][0] for d in diff]})"
        )
    if meta.get("action_dim") != action_dim(variant):
        raise ValueError(
            f"{path}: action_dim {meta.get('action_dim')} does not match variant "
            f"{variant!r} ({action_dim(variant)})"
        )


def load_policy(path: str | Path) -> LocomotionPolicy:
    """Load a :class:`LocomotionPolicy` checkpoint, checking its layout first."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"locomotion checkpoint not found: {path}")
    ckpt = torch.load(path, map_location="cpu", weights_only=False)
    if not isinstance(ckpt, dict) or "meta" not in ckpt or "state_dict" not in ckpt:
        raise ValueError(f"{path}: not a locomotion policy checkpoint (no meta/state_dict)")
    meta = ckpt["meta"]
    check_layout(meta, path)
    policy = LocomotionPolicy(
        meta["variant"],
        tuple(meta["hidden_dims"]),
        meta["gains"],
        meta["physics_dt"],
        meta["control_dt"],
    )
    policy.load_state_dict(ckpt["state_dict"])
    policy.provenance = dict(meta.get("provenance", {}))
    policy.eval()
    return policy
