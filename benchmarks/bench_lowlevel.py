"""Low-level backends and the student's perception: CPU cost per 0.1 s high-level step.

Rows: each 9-D-command backend's median CPU time per 0.1 s step standing and walking, the EE error
after a 2 cm + 2 cm delta, the walking distance error over 1 s
(:func:`hlc.lowlevel.benchmark.measure`); then the object-cloud sensor's cost and point
counts (:mod:`hlc.perception.cloud_benchmark`, printed block kept verbatim).

Usage: ``python benchmarks/bench_lowlevel.py [--quick]``; writes
``benchmarks/results/lowlevel.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.lowlevel.benchmark import measure  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SETTINGS = (
    ("kinematic (default: 10 Hz IK, contact-free physics skipped)", "kinematic", {}),
    ("kinematic, physics every step", "kinematic", {"skip_free_physics": False}),
    (
        "kinematic, 20 Hz IK, physics every step",
        "kinematic",
        {"ik_dt": 0.05, "ik_correction": 0.8, "skip_free_physics": False},
    ),
    ("qp (2 ms physics, QP every step)", "qp", {}),
    ("qp, QP every 2nd step", "qp", {"decimation": 2}),
    ("qp, QP every 4th step (hlc train --env.qp-decimation 4)", "qp", {"decimation": 4}),
    ("qp, 5 ms physics, QP every step", "qp", {"physics_dt": 0.005}),
    (
        "qp, 5 ms physics, QP every 2nd step"
        " (hlc train --env.qp-physics-dt 0.005 --env.qp-decimation 2)",
        "qp",
        {"physics_dt": 0.005, "decimation": 2},
    ),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps, no perception block")
    args = parser.parse_args()
    from hlc.lowlevel import LOWLEVELS

    rows = []
    for label, name, cfg in SETTINGS:
        if name not in LOWLEVELS:
            continue
        r = measure(name, steps=10 if args.quick else 30, **cfg)
        rows.append({"setting": label, **r})
        print(label, {k: round(v, 2) for k, v in r.items()})
    perception = ""
    if not args.quick:
        from hlc.perception import cloud_benchmark

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            cloud_benchmark.main()
        perception = buf.getvalue()
        print(perception)
    command = "python benchmarks/bench_lowlevel.py" + (" --quick" if args.quick else "")
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "load_avg": os.getloadavg()}
    atomic_write_json(
        RESULTS / "lowlevel.json",
        {"command": command, "machine": machine, "rows": rows, "perception": perception},
    )
    keys = list(rows[0])[1:]
    md = [
        "# Low-level backends: cost per 0.1 s high-level step",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs, "
        f"load {machine['load_avg']} (CPU time, medians).",
        "",
        "| setting | " + " | ".join(keys) + " |",
        "|---|" + "---|" * len(keys),
    ]
    md += [
        "| " + r["setting"] + " | " + " | ".join(f"{r[k]:.2f}" for k in keys) + " |" for r in rows
    ]
    if perception:
        md += [
            "",
            "## Student perception (object cloud, both cameras)",
            "",
            "```",
            perception,
            "```",
        ]
    atomic_write_bytes(RESULTS / "lowlevel.md", ("\n".join(md) + "\n").encode())


if __name__ == "__main__":
    main()
