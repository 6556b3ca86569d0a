"""The ``hlc`` command line: typed config dataclasses turned into subcommands by tyro.

- ``hlc train``: concurrent teacher-student PPO (or the two-stage baseline) on a backend;
- ``hlc train-lowlevel``: the learned low level (``rl`` backend), DAgger from wbc_qp;
- ``hlc eval``: success tables (95 % intervals) by category, height, distance, terrain;
- ``hlc play``: one episode to MP4/GIF, or the MuJoCo viewer;
- ``hlc export``: the teacher and student policies with their encoders (TorchScript/ONNX);
- ``hlc demo``: stand the robot in a scene and render it.
"""

from __future__ import annotations

import os

# Headless rendering: EGL (software Mesa works). MuJoCo picks its GL platform when it is
# first imported, which the subcommands' modules below do, so this comes first.
os.environ.setdefault("MUJOCO_GL", "egl")

import json  # noqa: E402
import sys  # noqa: E402
from typing import Annotated  # noqa: E402

import tyro  # noqa: E402

from hlc.demo import DemoConfig  # noqa: E402
from hlc.locomotion.train import LowLevelTrainConfig  # noqa: E402
from hlc.training.evaluate import EvalConfig  # noqa: E402
from hlc.training.export import ExportConfig  # noqa: E402
from hlc.training.play import PlayConfig  # noqa: E402
from hlc.training.train import TrainConfig  # noqa: E402


def _print_eval(doc: dict) -> None:
    o = doc["overall"]
    lo, hi = o["ci95"]
    print(
        f"success {100 * o['success_rate']:.1f} % (95% CI {100 * lo:.1f}-{100 * hi:.1f}, "
        f"n={o['n']}), lifted and held {100 * o['lifted_rate']:.1f} %"
    )
    for key, rows in doc["tables"].items():
        cells = ", ".join(f"{r[key]}: {100 * r['success_rate']:.0f}%" for r in rows)
        print(f"  by {key}: {cells}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hlc`` console script."""
    args = sys.argv[1:] if argv is None else argv
    commands = (
        Annotated[
            TrainConfig,
            tyro.conf.subcommand(
                "train", description="Train teacher and student concurrently (PPO + L_rec)."
            ),
        ]
        | Annotated[
            LowLevelTrainConfig,
            tyro.conf.subcommand(
                "train-lowlevel",
                description="Train the learned low level (rl backend): DAgger from wbc_qp.",
            ),
        ]
        | Annotated[
            EvalConfig,
            tyro.conf.subcommand("eval", description="Evaluate a checkpoint; write tables."),
        ]
        | Annotated[
            PlayConfig,
            tyro.conf.subcommand("play", description="Render one episode to MP4/GIF."),
        ]
        | Annotated[
            ExportConfig,
            tyro.conf.subcommand(
                "export", description="Write the teacher and student policies (TorchScript/ONNX)."
            ),
        ]
        | Annotated[
            DemoConfig,
            tyro.conf.subcommand("demo", description="Stand the robot in a scene and render it."),
        ]
    )
    try:
        # tyro reports parse and validation errors (our configs' ValueErrors, naming the
        # field) on stderr and exits with 2; hand that code back to the caller.
        cfg = tyro.cli(
            commands | Annotated[None, tyro.conf.Suppress],
            args=args,
            prog="hlc",
            description="Hierarchical loco-manipulation for the B1 + Z1.",
        )
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else 0
    try:
        if isinstance(cfg, TrainConfig):
            from hlc.training.train import run_train

            summary = run_train(cfg, args[1:])
            print(json.dumps(summary, indent=2, default=str))
        elif isinstance(cfg, LowLevelTrainConfig):
            from hlc.locomotion.train import train_lowlevel

            train_lowlevel(cfg, command="hlc " + " ".join(args))
            print(f"wrote {cfg.run_dir}/policy.pt, history.json, summary.json")
        elif isinstance(cfg, EvalConfig):
            from hlc.training.evaluate import run_eval

            doc = run_eval(cfg, args[1:])
            _print_eval(doc)
            print(f"wrote {cfg.out}/{cfg.name}.json, .md, _height.png")
        elif isinstance(cfg, PlayConfig):
            from hlc.training.play import run_play

            result = run_play(cfg, args[1:])
            print(json.dumps({k: v for k, v in result.items() if k != "command"}, default=str))
        elif isinstance(cfg, ExportConfig):
            from hlc.training.export import run_export

            for path in run_export(cfg):
                print(f"wrote {path}")
        elif isinstance(cfg, DemoConfig):
            from hlc.demo import run_demo

            run_demo(cfg)
    except ValueError as exc:
        print(f"hlc: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
