"""The shipped high-level policy on every phased low level, one seeded protocol.

The student (depth cameras) of ``hlc/assets/policy`` was trained on the ``kinematic``
backend; ``hlc eval --backend <name>`` runs it unchanged on ``kinematic``, ``qp``,
``rl`` and ``qp+rl`` with the same episodes. Usage::

    python benchmarks/eval_backends.py --episodes-per-category 5

writes ``benchmarks/results/eval_backends.json`` and ``.md`` (per-backend reports in
``runs/eval_backends/``; ``--reuse kinematic qp`` takes those backends' existing reports
instead of evaluating again). ``--checkpoint`` evaluates another policy (for example one
fine-tuned on ``rl`` with ``hlc train --init-checkpoint``), ``--name`` names its files,
``--qp-decimation`` sets how often the ``qp`` backend's QP ticks and ``--qp-physics-dt`` its
physics step.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hlc.cli import main as hlc  # noqa: E402
from hlc.env.config import QP_PHYSICS_DT, QP_PHYSICS_DT_RANGE  # noqa: E402
from hlc.evaluation.report import plot_success_bars  # noqa: E402
from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.training.run_config import load_run_config  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
BACKENDS = ("kinematic", "qp", "rl", "qp+rl")


def _row(name: str, doc: dict) -> dict:
    """Return the table row of one ``hlc eval`` report."""
    o = doc["overall"]
    outcomes: dict[str, int] = {}
    for e in doc["episodes"]:
        outcomes[e["outcome"]] = outcomes.get(e["outcome"], 0) + 1
    return {
        "backend": name,
        "success": o["success_rate"],
        "ci95": o["ci95"],
        # the score at the first 0.1 m of displacement, without the 1 s hold (older reports:
        # the same as success)
        "success_first_crossing": o.get("success_first_crossing_rate", o["success_rate"]),
        "lifted": o["lifted_rate"],
        "n": o["n"],
        "outcomes": outcomes,
        "wall_s": doc["header"]["wall_time_s"],
        "qp_decimation": doc["header"].get("qp_decimation"),
        # the physics step on qp (older reports: the 2 ms reference)
        "qp_physics_dt": doc["header"].get(
            "qp_physics_dt", QP_PHYSICS_DT if "qp_decimation" in doc["header"] else None
        ),
        "command": doc["header"]["command"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes-per-category", type=int, default=5)
    parser.add_argument("--backends", nargs="+", default=list(BACKENDS), choices=BACKENDS)
    parser.add_argument("--role", default="student", choices=("student", "teacher"))
    parser.add_argument("--checkpoint", default="hlc/assets/policy/latest.pt")
    parser.add_argument(
        "--reuse", nargs="*", default=[], choices=BACKENDS, help="use these backends' reports"
    )
    parser.add_argument("--name", default="eval_backends", help="results file stem")
    parser.add_argument(
        "--qp-decimation",
        type=int,
        choices=(1, 2, 3, 4),
        help="the qp backend's QP every N physics steps (default: the run's; 1 if not qp)",
    )
    parser.add_argument(
        "--qp-physics-dt",
        type=float,
        help="the qp backend's physics step in [s] (0.001-0.005; default: the run's)",
    )
    parser.add_argument(
        "--command-time-constant",
        type=float,
        help="the command filter's time constant in [s] (0: off; default: the run's)",
    )
    args = parser.parse_args()
    low, high = QP_PHYSICS_DT_RANGE
    if args.qp_physics_dt is not None and not low <= args.qp_physics_dt <= high:
        parser.error(f"--qp-physics-dt must be in [{low}, {high}] s; got {args.qp_physics_dt}")
    out = Path("runs") / args.name
    rows = []
    for name in args.backends:
        stem = name.replace("+", "_")
        if name in args.reuse and (out / f"{stem}.json").is_file():
            rows.append(_row(name, json.loads((out / f"{stem}.json").read_text())))
            continue
        rc = hlc(
            [
                "eval",
                "--checkpoint",
                args.checkpoint,
                "--backend",
                name,
                "--role",
                args.role,
                "--protocol.episodes-per-category",
                str(args.episodes_per_category),
                "--num-envs",
                "12",
                "--out",
                str(out),
                "--name",
                stem,
            ]
            + (
                ["--qp-decimation", str(args.qp_decimation)]
                if name == "qp" and args.qp_decimation
                else []
            )
            + (
                ["--qp-physics-dt", str(args.qp_physics_dt)]
                if name == "qp" and args.qp_physics_dt
                else []
            )
            + (
                ["--command-time-constant", str(args.command_time_constant)]
                if args.command_time_constant is not None
                else []
            )
        )
        if rc != 0:
            raise SystemExit(f"evaluating on {name} failed ({rc})")
        rows.append(_row(name, json.loads((out / f"{stem}.json").read_text())))
        r = rows[-1]
        print(name, f"{100 * r['success']:.1f} %", r["ci95"], r["outcomes"], flush=True)
    command = "python benchmarks/eval_backends.py " + " ".join(sys.argv[1:])
    machine = {"platform": platform.platform(), "cpus": os.cpu_count(), "load": os.getloadavg()}
    run_env = load_run_config(Path(args.checkpoint))[0]
    trained_on = run_env.backend
    if trained_on == "qp":
        trained_on += (
            f", QP every {run_env.qp_decimation} physics steps"
            f" of {1e3 * run_env.qp_physics_dt:g} ms"
        )
    qp_note = "".join(
        f" On `qp` the QP ticks every {r['qp_decimation']} physics step(s)"
        f" of {1e3 * r['qp_physics_dt']:g} ms."
        for r in rows
        if r["qp_decimation"] is not None
    )
    atomic_write_json(
        RESULTS / f"{args.name}.json",
        {
            "command": command,
            "machine": machine,
            "role": args.role,
            "command_time_constant": args.command_time_constant,
            "rows": rows,
        },
    )
    md = [
        "# The shipped high-level policy on each low level",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs. The {args.role} of "
        f"`{args.checkpoint}` (trained on `{trained_on}`) evaluated with `hlc eval --backend "
        f"<name>` on the same seeded protocol ({args.episodes_per_category} episodes per "
        f"category, terrains cycled, starts 0.1/0.3/0.5 m, tables 0-0.6 m).{qp_note}"
        + (
            f" The command every low level receives is low-pass filtered (time constant "
            f"{args.command_time_constant:g} s, the gripper unfiltered)."
            if args.command_time_constant
            else ""
        ),
        "",
        "Success: the object moved >= 0.1 m and still on its support (or held) 1 s later; "
        "beside it the score at the first crossing of 0.1 m (the earlier definition). "
        "Objects held out from every training pool.",
        "",
        "| backend | success % (95% CI) | at the first crossing % | lifted and held % | n "
        "| outcomes | wall s |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = r["ci95"]
        oc = ", ".join(f"{k} {v}" for k, v in sorted(r["outcomes"].items()))
        md.append(
            f"| {r['backend']} | {100 * r['success']:.1f} ({100 * lo:.1f}-{100 * hi:.1f}) | "
            f"{100 * r['success_first_crossing']:.1f} | {100 * r['lifted']:.1f} | {r['n']} | "
            f"{oc} | {r['wall_s']:.0f} |"
        )
    md += ["", f"![success per backend]({args.name}.png)"]
    atomic_write_bytes(RESULTS / f"{args.name}.md", ("\n".join(md) + "\n").encode())
    plot_backends(rows, RESULTS / f"{args.name}.png", f"{args.role} of {args.checkpoint}")


def plot_backends(rows: list[dict], path: Path, title: str) -> None:
    """Bar chart: success per backend with its 95 % interval, the first-crossing score dashed."""
    plot_success_bars(
        [r["backend"] for r in rows],
        [r["success"] for r in rows],
        [r["ci95"] for r in rows],
        path,
        title,
        marks=[r["success_first_crossing"] for r in rows],
        mark_label="first crossing",
    )


if __name__ == "__main__":
    main()
