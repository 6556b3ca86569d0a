"""Ablations on one protocol: full method vs no L_rec, non-full-body and non-phased.

Each variant is trained with ``hlc train --ablation <name>`` for the same number of
iterations and seed, then its student is evaluated with ``hlc eval`` on the same seeded
protocol. Usage::

    python benchmarks/ablations.py --iterations 150 --episodes-per-category 10

writes ``benchmarks/results/ablations.json`` and ``.md`` (runs go to ``runs/ablation_*``;
an existing run of the same name is reused with ``--reuse``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hlc.cli import main as hlc  # noqa: E402
from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
VARIANTS = ("none", "no_rec", "non_full_body", "non_phased")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=150)
    parser.add_argument("--episodes-per-category", type=int, default=10)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--reuse", action="store_true", help="reuse finished runs")
    args = parser.parse_args()
    rows = []
    for name in args.variants:
        run = Path("runs") / f"ablation_{name}"
        t0 = time.time()
        if not (args.reuse and (run / "latest.pt").is_file()):
            rc = hlc(
                [
                    "train",
                    "--ablation",
                    name,
                    "--iterations",
                    str(args.iterations),
                    "--run-name",
                    run.name,
                    "--no-progress",
                ]
            )
            if rc != 0:
                raise SystemExit(f"training {name} failed ({rc})")
        train_s = time.time() - t0
        out = Path("runs") / "ablation_eval"
        rc = hlc(
            [
                "eval",
                "--checkpoint",
                str(run / "latest.pt"),
                "--role",
                "student",
                "--protocol.episodes-per-category",
                str(args.episodes_per_category),
                "--num-envs",
                "24",
                "--out",
                str(out),
                "--name",
                name,
            ]
        )
        if rc != 0:
            raise SystemExit(f"evaluating {name} failed ({rc})")
        doc = json.loads((out / f"{name}.json").read_text())
        o = doc["overall"]
        by_h = {r["height_bin"]: r["success_rate"] for r in doc["tables"]["height_bin"]}
        rows.append(
            {
                "ablation": name,
                "train_s": train_s,
                "success": o["success_rate"],
                "ci95": o["ci95"],
                "n": o["n"],
                "by_height": by_h,
            }
        )
        print(name, f"{100 * o['success_rate']:.1f} %", o["ci95"], f"train {train_s:.0f} s")
    command = "python benchmarks/ablations.py " + " ".join(sys.argv[1:])
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()}
    atomic_write_json(
        RESULTS / "ablations.json",
        {"command": command, "machine": machine, "iterations": args.iterations, "rows": rows},
    )
    bins = sorted({b for r in rows for b in r["by_height"]})
    md = [
        "# Ablations (student success, same protocol)",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs. Each variant: "
        f"`hlc train --ablation <name> --iterations {args.iterations}` (seed 0), then "
        f"`hlc eval --role student` on {args.episodes_per_category} episodes per category.",
        "",
        "| ablation | success % (95% CI) | n | " + " | ".join(f"h {b}" for b in bins) + " |",
        "|---|---|---|" + "---|" * len(bins),
    ]
    for r in rows:
        lo, hi = r["ci95"]
        cells = " | ".join(f"{100 * r['by_height'].get(b, float('nan')):.0f}" for b in bins)
        md.append(
            f"| {r['ablation']} | {100 * r['success']:.1f} ({100 * lo:.1f}-{100 * hi:.1f})"
            f" | {r['n']} | {cells} |"
        )
    atomic_write_bytes(RESULTS / "ablations.md", ("\n".join(md) + "\n").encode())


if __name__ == "__main__":
    main()
