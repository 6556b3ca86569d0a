"""Saving and loading the frozen shape encoder shipped in ``hlc/assets``."""

from __future__ import annotations

import io
from pathlib import Path

import torch

from hlc.io import atomic_write_bytes
from hlc.perception.shape_encoder import ShapeEncoder, ShapeEncoderConfig

#: The pre-trained encoder shipped with the package, and its JSON metadata beside it.
DEFAULT_ENCODER_PATH = Path(__file__).resolve().parent.parent / "assets" / "shape_encoder.pt"
#: Format tag written into every checkpoint; a file with another tag is refused.
CHECKPOINT_FORMAT = "hlc.shape_encoder/1"


def save_shape_checkpoint(
    path: str | Path,
    encoder: ShapeEncoder,
    heads: dict[str, torch.Tensor] | None = None,
    extra: dict | None = None,
) -> Path:
    """Write the encoder's config and weights (and pretraining heads) atomically.

    Args:
        path: destination ``.pt`` file.
        encoder: the trained encoder.
        heads: state dict of the pretraining heads, kept for checks; None for none.
        extra: plain-typed entries stored as ``checkpoint["extra"]`` (e.g. categories).
    """
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": encoder.config.to_dict(),
        "encoder": encoder.state_dict(),
        "heads": heads or {},
        "extra": extra or {},
    }
    buffer = io.BytesIO()
    torch.save(payload, buffer)
    return atomic_write_bytes(path, buffer.getvalue())


def load_shape_checkpoint(path: str | Path | None = None) -> dict:
    """Read a checkpoint written by :func:`save_shape_checkpoint` (tensors only, no code).

    Raises:
        FileNotFoundError: if the file does not exist.
        ValueError: if it is not a shape-encoder checkpoint.
    """
    path = DEFAULT_ENCODER_PATH if path is None else Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no shape encoder checkpoint at {path}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means a bad file
        raise ValueError(f"{path} is not a readable shape encoder checkpoint: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise ValueError(f"{path} is not a {CHECKPOINT_FORMAT!r} checkpoint; found {found!r}")
    return payload


def load_shape_encoder(
    path: str | Path | None = None, config: ShapeEncoderConfig | None = None
) -> ShapeEncoder:
    """Return the frozen (eval mode, no gradients) pre-trained encoder.

    Args:
        path: a checkpoint; None for the one shipped in ``hlc/assets``.
        config: the architecture the caller expects; None for ``ShapeEncoderConfig()``.
            A file trained with another configuration is refused.

    Raises:
        FileNotFoundError: if the file does not exist.
        ValueError: if the file is not a shape-encoder checkpoint, or its configuration
            differs from ``config`` (the message names the differing fields).
    """
    expected = ShapeEncoderConfig() if config is None else config
    payload = load_shape_checkpoint(path)
    where = DEFAULT_ENCODER_PATH if path is None else path
    stored = ShapeEncoderConfig.from_dict(payload["config"])
    if stored != expected:
        want, got = expected.to_dict(), stored.to_dict()
        diff = ", ".join(
            f"{k}: file {got[k]} vs expected {want[k]}" for k in want if want[k] != got[k]
        )
        raise ValueError(f"shape encoder config in {where} does not match: {diff}")
    encoder = ShapeEncoder(stored)
    encoder.load_state_dict(payload["encoder"])
    encoder.eval()
    encoder.requires_grad_(False)
    return encoder
