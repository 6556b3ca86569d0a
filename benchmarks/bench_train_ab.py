"""Training throughput of two commits side by side: ``bench_train.py`` on each, interleaved.

This machine's speed drifts by tens of percent between sessions and by ~25 % between
runs minutes apart, so a figure from another day says little about a change. This
script checks out ``--base`` and ``--new`` (default ``HEAD``) into temporary git
worktrees and runs ``benchmarks/bench_train.py`` of each in turn (base, new, base, new,
...), ``--rounds`` times, with this interpreter. Each run measures its own tree's code
(the tree is the first entry of ``sys.path``). The table gives every row's mean over the
rounds per commit and the ratio new / base.

Usage: ``python benchmarks/bench_train_ab.py --base REV [--new REV] [--rounds 2] [--full]
[--name NAME]``; writes ``benchmarks/results/NAME.json`` and ``.md`` (default NAME
``train_throughput_ab``). Both commits must
have ``benchmarks/bench_train.py`` writing ``benchmarks/results/train_throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from machine import load_average, machine_info  # noqa: E402
from worktrees import checkouts, resolve  # noqa: E402

from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"


def combine(runs: dict[str, list[list[dict]]]) -> list[dict]:
    """Return per-row means over the rounds of each side and the ratio new / base.

    Args:
        runs: ``{"base": [rows, ...], "new": [rows, ...]}``, each ``rows`` the ``rows``
            list of one ``train_throughput.json`` (``row``, ``env_steps_per_s``,
            ``env_steps_per_cpu_s``). Rows are matched by name; rows only one side has
            are left out.
    """
    means: dict[str, dict[str, tuple[float, float, int]]] = {}
    for side, rounds in runs.items():
        acc: dict[str, list[tuple[float, float]]] = {}
        for rows in rounds:
            for r in rows:
                acc.setdefault(r["row"], []).append(
                    (r["env_steps_per_s"], r["env_steps_per_cpu_s"])
                )
        means[side] = {
            k: (sum(a for a, _ in v) / len(v), sum(b for _, b in v) / len(v), len(v))
            for k, v in acc.items()
        }
    out = []
    for name, (b_sps, b_cps, b_n) in means["base"].items():
        if name not in means["new"]:
            continue
        n_sps, n_cps, n_n = means["new"][name]
        out.append(
            {
                "row": name,
                "base_env_steps_per_s": b_sps,
                "new_env_steps_per_s": n_sps,
                "ratio": n_sps / b_sps,
                "base_env_steps_per_cpu_s": b_cps,
                "new_env_steps_per_cpu_s": n_cps,
                "ratio_cpu": n_cps / b_cps,
                "runs": min(b_n, n_n),
            }
        )
    return out


def _run(tree: Path, full: bool) -> list[dict]:
    cmd = [sys.executable, "benchmarks/bench_train.py"] + ([] if full else ["--quick"])
    subprocess.run(cmd, cwd=tree, check=True)
    doc = json.loads((tree / "benchmarks" / "results" / "train_throughput.json").read_text())
    return doc["rows"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", required=True, help="the reference commit")
    parser.add_argument("--new", default="HEAD", help="the commit compared with it")
    parser.add_argument("--rounds", type=int, default=2, help="runs of each commit (>= 1)")
    parser.add_argument("--full", action="store_true", help="bench_train without --quick")
    parser.add_argument(
        "--name", default="train_throughput_ab", help="results file name (without .json/.md)"
    )
    args = parser.parse_args()
    if not args.name or "/" in args.name or args.name.startswith("."):
        parser.error(f"--name must be a plain file name; got {args.name!r}")
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1; got {args.rounds}")
    try:
        revs = {name: resolve(getattr(args, name), "--base/--new") for name in ("base", "new")}
    except ValueError as exc:
        parser.error(str(exc))
    load_start = load_average()
    runs: dict[str, list[list[dict]]] = {"base": [], "new": []}
    with checkouts(revs, "bench_ab_") as trees:
        for k in range(args.rounds):
            for side in ("base", "new"):
                print(f"== round {k + 1}/{args.rounds}: {side} {revs[side][:8]}", flush=True)
                runs[side].append(_run(trees[side], args.full))
    rows = combine(runs)
    bench = "python benchmarks/bench_train.py" + ("" if args.full else " --quick")
    command = f"python benchmarks/bench_train_ab.py --base {args.base} --new {args.new}"
    command += f" --rounds {args.rounds}" + (" --full" if args.full else "")
    if args.name != "train_throughput_ab":
        command += f" --name {args.name}"
    machine = machine_info(load_start)
    doc = {"command": command, "bench": bench, "commits": revs, "machine": machine, "rows": rows}
    RESULTS.mkdir(exist_ok=True)
    atomic_write_json(RESULTS / f"{args.name}.json", doc)
    md = [
        "# Training throughput, two commits side by side",
        "",
        f"`{command}` on {machine['platform']}, {machine['cpus']} CPUs: `{bench}` of"
        f" base `{revs['base'][:8]}` and new `{revs['new'][:8]}` in turn, {args.rounds}"
        " rounds; means over the rounds. env-steps/s (wall time) and, in brackets,"
        " env-steps per CPU-s of all the processes.",
        "",
        "| measurement | base | new | new / base |",
        "|---|---|---|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['row']} | {r['base_env_steps_per_s']:.0f} ({r['base_env_steps_per_cpu_s']:.0f})"
            f" | {r['new_env_steps_per_s']:.0f} ({r['new_env_steps_per_cpu_s']:.0f})"
            f" | {r['ratio']:.2f} ({r['ratio_cpu']:.2f}) |"
        )
    atomic_write_bytes(RESULTS / f"{args.name}.md", ("\n".join(md) + "\n").encode())
    print("\n".join(md))


if __name__ == "__main__":
    main()
