"""``hlc export``: write a checkpoint's teacher and student policies (encoders included)."""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import torch

Format = Literal["jit", "onnx"]


@dataclass(frozen=True)
class ExportConfig:
    """Export the deployable policies of a checkpoint: TorchScript and/or ONNX.

    The teacher takes (proprio, privileged, shape_latent), the student (proprio, points,
    points_mask); both return the deterministic normalized action.
    """

    checkpoint: Path = Path("hlc/assets/policy/latest.pt")
    """Checkpoint next to its run's ``config.json``."""
    out: Path = Path("export")
    """Output folder: ``teacher.jit.pt``, ``student.jit.pt`` (and ``.onnx``)."""
    formats: tuple[Format, ...] = ("jit",)
    """``jit`` (TorchScript) and/or ``onnx`` (needs the ``onnx`` package)."""

    def __post_init__(self) -> None:
        if not Path(self.checkpoint).is_file():
            raise ValueError(f"checkpoint: no file at {self.checkpoint}")
        for f in self.formats:
            if f not in ("jit", "onnx"):
                raise ValueError(f"formats: {f!r} is not one of ['jit', 'onnx']")
        if "onnx" in self.formats:
            try:
                import onnx  # noqa: F401
            except ImportError as exc:
                raise ValueError(
                    "formats: 'onnx' needs the onnx package (pip install onnx)"
                ) from exc


def run_export(cfg: ExportConfig) -> list[str]:
    """Write the files; return their paths."""
    from hlc.algorithms import export_jit, export_onnx, make_train_cfg
    from hlc.training.run_config import load_run_config
    from hlc.training.runner import HlcRunner
    from hlc.training.train import make_env

    env_cfg, algo, _ = load_run_config(cfg.checkpoint)
    env_cfg = dataclasses.replace(env_cfg, num_envs=2, workers=1, pool_size=1, teacher_fraction=0.5)
    env = make_env(env_cfg, perception=False)
    runner = HlcRunner(env, make_train_cfg(algo), None, progress=False)
    runner.load(str(cfg.checkpoint))  # refuses another observation layout
    actor = runner.alg.get_policy().to("cpu").eval()
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    written = []
    for role in ("teacher", "student"):
        for fmt in cfg.formats:
            path = Path(cfg.out) / f"{role}.{'jit.pt' if fmt == 'jit' else 'onnx'}"
            tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
            with torch.no_grad():
                (export_jit if fmt == "jit" else export_onnx)(actor, str(tmp), role)
            os.replace(tmp, path)
            written.append(str(path))
    return written
