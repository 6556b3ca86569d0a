"""The ``hlc`` command line: typed config dataclasses turned into subcommands by tyro."""

from __future__ import annotations

import os
import sys
from typing import Annotated

import tyro

from hlc.demo import DemoConfig


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``hlc`` console script."""
    # Headless rendering: EGL (software Mesa works); must be chosen before MuJoCo loads.
    os.environ.setdefault("MUJOCO_GL", "egl")
    commands = Annotated[
        DemoConfig,
        tyro.conf.subcommand("demo", description="Stand the robot in a scene and render it."),
    ]
    cfg = tyro.cli(
        commands | Annotated[None, tyro.conf.Suppress],
        args=sys.argv[1:] if argv is None else argv,
        prog="hlc",
        description="Hierarchical loco-manipulation for the B1 + Z1.",
    )
    try:
        if isinstance(cfg, DemoConfig):
            from hlc.demo import run_demo

            run_demo(cfg)
    except ValueError as exc:
        print(f"hlc: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
