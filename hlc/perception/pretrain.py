"""Pre-train the shape encoder on procedural objects, then freeze and ship it.

Objects come from ``make_object`` over all categories and many seeds, with a random size
scale; each gets a few surface clouds once, with the encoder's sampling and grouping
indices (they do not change under rotation, so they are computed once). A training
sample is one of these clouds, randomly rotated (SO(3)); two heads on the latent predict
the category and the log of the object's radius. Held-out objects (other seeds) give the
accuracy and the size error written into the JSON metadata beside the checkpoint.

Run ``python -m hlc.perception.pretrain --out hlc/assets/shape_encoder.pt --seed 0``.
"""

from __future__ import annotations

import math
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import tyro
from scipy.spatial.transform import Rotation
from torch import nn

from hlc.io import atomic_write_json
from hlc.perception.encoder_io import DEFAULT_ENCODER_PATH, save_shape_checkpoint
from hlc.perception.shape_encoder import Grouping, ShapeEncoder, ShapeEncoderConfig
from robots.scene.objects import OBJECT_CATEGORIES, make_object

#: Held-out objects use seeds from here on (training seeds are below).
HELD_OUT_SEED_OFFSET = 1_000_000


@dataclass(frozen=True)
class PretrainConfig:
    """Pretraining run; the defaults produced the shipped encoder."""

    out: Path = DEFAULT_ENCODER_PATH
    """Checkpoint path; the metadata goes to the same path with a ``.json`` suffix."""
    seed: int = 0
    """Seed of objects, sampling, rotations and initial weights."""
    steps: int = 2000
    """Optimizer steps, >= 4 (one-cycle schedule: 5 % warm-up, cosine decay)."""
    batch_size: int = 64
    """Clouds per step."""
    lr: float = 2e-3
    """Peak AdamW learning rate (cosine decay to 5 % of it)."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    train_objects: int = 800
    """Training objects per category."""
    test_objects: int = 100
    """Held-out objects per category."""
    views: int = 2
    """Surface clouds drawn per training object (each is rotated anew at every use)."""
    size_scale: tuple[float, float] = (0.7, 1.4)
    """Range of ``make_object``'s size scale (uniform)."""
    size_weight: float = 1.0
    """Weight of the log-radius regression loss against the classification loss."""
    threads: int = 1
    """Torch CPU threads (1: on a shared 2-core machine, 2 threads spin and run 10x slower)."""

    def __post_init__(self) -> None:
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 4:
            raise ValueError(f"steps must be an integer >= 4; got {self.steps!r}")
        for name in ("batch_size", "train_objects", "test_objects", "views", "threads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1; got {value!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0; got {self.seed!r}")
        lo, hi = self.size_scale
        if not 0.0 < lo <= hi:
            raise ValueError(f"size_scale must be (low, high) with 0 < low <= high; got {lo, hi}")
        if not (self.lr > 0.0 and self.weight_decay >= 0.0 and self.size_weight >= 0.0):
            raise ValueError("lr must be > 0, weight_decay and size_weight >= 0")


class ShapeHeads(nn.Module):
    """Pretraining heads: category logits and log radius (log of [m]) from a latent."""

    def __init__(self, latent_dim: int, num_categories: int = len(OBJECT_CATEGORIES)) -> None:
        """Build both heads on a ``latent_dim`` latent."""
        super().__init__()
        self.category = nn.Sequential(
            nn.Linear(latent_dim, 64), nn.ELU(), nn.Linear(64, num_categories)
        )
        self.log_radius = nn.Sequential(nn.Linear(latent_dim, 32), nn.ELU(), nn.Linear(32, 1))

    def forward(self, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return (B, categories) logits and (B,) predicted log radius."""
        return self.category(latent), self.log_radius(latent)[:, 0]


@dataclass(frozen=True)
class ShapeDataset:
    """Surface clouds of procedural objects, their labels and their grouping indices."""

    points: np.ndarray
    """(M, N, 3) float32 surface points in [m], object frame."""
    labels: np.ndarray
    """(M,) int64 index into ``OBJECT_CATEGORIES``."""
    log_radius: np.ndarray
    """(M,) float32 log of ``ObjectShape.radius`` in [m]."""
    grouping: Grouping | None = None
    """The encoder's sampling/grouping indices of every cloud (rotation invariant)."""


def make_dataset(
    per_category: int,
    seed_offset: int,
    num_points: int,
    size_scale: tuple[float, float],
    views: int = 1,
) -> ShapeDataset:
    """Draw ``per_category`` objects of every category, ``views`` clouds of each.

    Object ``i`` of category ``c`` uses the generator seeded ``[seed_offset + i, c]``.
    """
    points, labels, log_radius = [], [], []
    for label, category in enumerate(OBJECT_CATEGORIES):
        for i in range(per_category):
            rng = np.random.default_rng([seed_offset + i, label])
            shape = make_object(category, rng, float(rng.uniform(*size_scale)))
            for _ in range(views):
                points.append(shape.sample_surface(num_points, rng).astype(np.float32))
                labels.append(label)
                log_radius.append(math.log(shape.radius))
    return ShapeDataset(
        np.stack(points), np.array(labels, np.int64), np.array(log_radius, np.float32)
    )


def with_grouping(data: ShapeDataset, encoder: ShapeEncoder, chunk: int = 256) -> ShapeDataset:
    """Return ``data`` with ``encoder``'s grouping indices of every cloud (int16)."""
    parts = []
    for start in range(0, len(data.labels), chunk):
        g = encoder.grouping(torch.from_numpy(data.points[start : start + chunk]))
        parts.append([t.to(torch.int16) for t in g])
    grouping = Grouping(*(torch.cat(p) for p in zip(*parts, strict=True)))
    return ShapeDataset(data.points, data.labels, data.log_radius, grouping)


def sample_batch(
    data: ShapeDataset, idx: np.ndarray, rng: np.random.Generator
) -> tuple[torch.Tensor, Grouping | None]:
    """Return the clouds ``idx`` (B, N, 3), each randomly rotated, and their grouping."""
    rot = Rotation.random(len(idx), rng=rng).as_matrix().astype(np.float32)
    clouds = torch.from_numpy(np.einsum("bij,bnj->bni", rot, data.points[idx]))
    if data.grouping is None:
        return clouds, None
    rows = torch.from_numpy(idx)
    return clouds, Grouping(*(t[rows].long() for t in data.grouping))


@torch.no_grad()
def evaluate(
    encoder: ShapeEncoder, heads: ShapeHeads, data: ShapeDataset, seed: int
) -> dict[str, float]:
    """Held-out accuracy (overall and per category) and mean relative radius error."""
    encoder.eval()
    heads.eval()
    rng = np.random.default_rng(seed)
    preds, log_r = [], []
    for start in range(0, len(data.labels), 128):
        idx = np.arange(start, min(start + 128, len(data.labels)))
        clouds, _ = sample_batch(data, idx, rng)
        logits, lr = heads(encoder(clouds))  # the encoder's own grouping, as in use
        preds.append(logits.argmax(1).numpy())
        log_r.append(lr.numpy())
    pred, log_r = np.concatenate(preds), np.concatenate(log_r)
    metrics = {"accuracy": float(np.mean(pred == data.labels))}
    for label, category in enumerate(OBJECT_CATEGORIES):
        sel = data.labels == label
        metrics[f"accuracy_{category}"] = float(np.mean(pred[sel] == label))
    rel = np.abs(np.exp(log_r - data.log_radius) - 1.0)
    metrics["radius_rel_error_mean"] = float(rel.mean())
    metrics["radius_rel_error_p90"] = float(np.quantile(rel, 0.9))
    return metrics


def pretrain(cfg: PretrainConfig, command: str | None = None) -> dict:
    """Train, evaluate and save the encoder; return the metadata written beside it."""
    t0 = time.perf_counter()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    enc_cfg = ShapeEncoderConfig()
    n = enc_cfg.num_points
    encoder, heads = ShapeEncoder(enc_cfg), ShapeHeads(enc_cfg.latent_dim)
    train = make_dataset(cfg.train_objects, cfg.seed * 10_000, n, cfg.size_scale, cfg.views)
    train = with_grouping(train, encoder)
    test_offset = HELD_OUT_SEED_OFFSET + cfg.seed * 10_000
    test = make_dataset(cfg.test_objects, test_offset, n, cfg.size_scale)
    t_data = time.perf_counter() - t0
    params = [*encoder.parameters(), *heads.parameters()]
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt,
        cfg.lr,
        total_steps=cfg.steps,
        pct_start=max(0.05, 2.0 / cfg.steps),
        final_div_factor=20.0,
    )
    labels, log_radius = torch.from_numpy(train.labels), torch.from_numpy(train.log_radius)
    mean_log_r = float(train.log_radius.mean())
    with torch.no_grad():
        heads.log_radius[-1].bias.fill_(mean_log_r)
    for step in range(cfg.steps):
        encoder.train()
        heads.train()
        idx = rng.integers(len(train.labels), size=cfg.batch_size)
        clouds, grouping = sample_batch(train, idx, rng)
        logits, pred_lr = heads(encoder(clouds, grouping))
        loss_cls = nn.functional.cross_entropy(logits, labels[idx])
        # Log-radius error in units of 0.2 (~20 %), so both losses start near 1.
        loss_size = ((pred_lr - log_radius[idx]) / 0.2).square().mean()
        loss = loss_cls + cfg.size_weight * loss_size
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if step % 100 == 0 or step == cfg.steps - 1:
            print(
                f"step {step:5d}  loss {loss.item():.3f}  cls {loss_cls.item():.3f}  "
                f"size {loss_size.item():.3f}  t {time.perf_counter() - t0:.0f} s",
                flush=True,
            )
    metrics = evaluate(encoder, heads, test, cfg.seed + 1)
    wall = time.perf_counter() - t0
    meta = {
        "command": command,
        "seed": cfg.seed,
        "pretrain_config": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()
        },
        "encoder_config": enc_cfg.to_dict(),
        "categories": list(OBJECT_CATEGORIES),
        "held_out": metrics,
        "held_out_objects_per_category": cfg.test_objects,
        "held_out_seed_offset": test_offset,
        "train_log_radius_mean": mean_log_r,
        "wall_time_s": round(wall, 1),
        "data_time_s": round(t_data, 1),
        "torch_version": torch.__version__,
    }
    save_shape_checkpoint(
        cfg.out,
        encoder,
        heads.state_dict(),
        {"categories": list(OBJECT_CATEGORIES), "held_out": metrics},
    )
    atomic_write_json(Path(cfg.out).with_suffix(".json"), meta)
    return meta


def load_shape_heads(payload: dict, latent_dim: int) -> ShapeHeads:
    """Return the frozen pretraining heads stored in a loaded checkpoint ``payload``."""
    heads = ShapeHeads(latent_dim, len(payload["extra"]["categories"]))
    heads.load_state_dict(payload["heads"])
    heads.eval()
    heads.requires_grad_(False)
    return heads


def main(argv: list[str] | None = None) -> None:
    """Parse the command line into a :class:`PretrainConfig` and run it."""
    argv = sys.argv[1:] if argv is None else argv
    cfg = tyro.cli(PretrainConfig, args=argv)
    command = shlex.join(["python", "-m", "hlc.perception.pretrain", *argv])
    meta = pretrain(cfg, command)
    print(f"wrote {cfg.out} in {meta['wall_time_s']} s; held-out {meta['held_out']}")


if __name__ == "__main__":
    main()
