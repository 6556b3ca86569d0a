"""Summarize one ``hlc train`` run: its throughput over the whole run and its success curve.

``bench_train.py`` measures a few iterations; a whole run shows what a user waits for:
training time, env-steps per second end to end over the run and per segment (the policy
changes what the environment costs: a wandering policy lets the ``kinematic`` low level
skip the physics, one that works at the table does not), and the training success rate
(stochastic actions, ``success_rate_10it`` of the run's ``history.json``) against time.
Usage::

    hlc train --run-name b1z1_v3 --no-progress        # the run (defaults: 2601 iterations)
    python benchmarks/train_run.py runs/b1z1_v3 [--name train_run_default]

writes ``benchmarks/results/<name>.json`` and ``.md``. Evaluate the run's checkpoint with
``hlc eval`` (deterministic actions) for success rates comparable with the shipped policy's.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: Training success rates (10-iteration means) whose first crossing the summary reports.
LEVELS = (0.5, 0.8, 0.9)
#: Iterations in a ``success_rate_10it`` mean.
WINDOW = 10


def summarize(history: list[dict], segments: int = 4) -> dict:
    """Return the run's totals, per-segment throughput and first success crossings.

    Args:
        history: the rows of a run's ``history.json`` (iteration, steps, time_s,
            success_rate_10it, ...), in iteration order.
        segments: how many equal iteration spans the throughput is split into.
    """
    if not history:
        raise ValueError("history is empty: the run has not logged an iteration")
    if segments < 1:
        raise ValueError(f"segments must be >= 1; got {segments}")
    last = history[-1]
    rows = []
    n = len(history)
    for k in range(segments):
        lo, hi = k * n // segments, (k + 1) * n // segments - 1
        if hi < lo:
            continue
        a = history[lo - 1] if lo else {"steps": 0, "time_s": 0.0}
        b = history[hi]
        dt = b["time_s"] - a["time_s"]
        rows.append(
            {
                "iterations": [history[lo]["iteration"], b["iteration"]],
                "env_steps": b["steps"] - a["steps"],
                "seconds": dt,
                "env_steps_per_s": (b["steps"] - a["steps"]) / dt if dt > 0 else None,
                "success_rate_10it_end": b.get("success_rate_10it"),
            }
        )
    crossings = {}
    # only full 10-iteration windows: the first few means cover a handful of episodes (a
    # fine-tuning run's, the starting policy's), which reach any level at once
    start = history[0]["iteration"]
    full = [r for r in history if r["iteration"] - start >= WINDOW - 1]
    for level in LEVELS:
        hit = next((r for r in full if (r.get("success_rate_10it") or 0.0) >= level), None)
        crossings[f"{level:.0%}"] = (
            None if hit is None else {"iteration": hit["iteration"], "time_s": hit["time_s"]}
        )
    tail = [r["success_rate_10it"] for r in history[-100:]]
    tail = [x for x in tail if x is not None]
    return {
        "iterations": last["iteration"] + 1,
        "env_steps": last["steps"],
        "training_s": last["time_s"],
        "env_steps_per_s": last["steps"] / last["time_s"] if last["time_s"] > 0 else None,
        "success_rate_last_100it": sum(tail) / len(tail) if tail else None,
        "segments": rows,
        "first_reached": crossings,
    }


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="an hlc train run folder (its history.json)")
    parser.add_argument("--name", default=None, help="results file name (default train_run_<run>)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    args = parser.parse_args()
    history_file = args.run / "history.json"
    if not history_file.is_file():
        raise SystemExit(f"run: no history.json in {args.run} (an hlc train run folder?)")
    history = json.loads(history_file.read_text())
    summary = summarize(history)
    config_file = args.run / "config.json"
    config = json.loads(config_file.read_text()) if config_file.is_file() else {}
    name = args.name or f"train_run_{args.run.name}"
    command = f"python benchmarks/train_run.py {args.run}" + (
        f" --name {args.name}" if args.name else ""
    )
    doc = {
        "command": command,
        "run_command": config.get("command"),
        "machine": config.get("machine"),
        **summary,
    }
    s = summary
    lines = [
        f"# Training run `{args.run.name}`",
        "",
        f"`{command}`, summarizing the run of `{doc['run_command']}`"
        + (f" on {doc['machine'].get('platform', '?')}" if isinstance(doc["machine"], dict) else "")
        + ". Success: the training episodes' (stochastic actions), 10-iteration means.",
        "",
        f"- {s['iterations']} iterations, {s['env_steps']:,} env-steps in"
        f" {s['training_s'] / 60:.1f} min of training:"
        f" {_fmt(s['env_steps_per_s'], '.0f')} env-steps/s end to end",
        f"- success over the last 100 iterations: {_fmt(s['success_rate_last_100it'], '.1%')}",
        "- first reached: "
        + ", ".join(
            f"{k} at iteration {v['iteration']} ({v['time_s'] / 60:.1f} min)" if v else f"{k} never"
            for k, v in s["first_reached"].items()
        ),
        "",
        "| iterations | env-steps | minutes | env-steps/s | success at the end |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['iterations'][0]}-{r['iterations'][1]} | {r['env_steps']:,} |"
        f" {r['seconds'] / 60:.1f} | {_fmt(r['env_steps_per_s'], '.0f')} |"
        f" {_fmt(r['success_rate_10it_end'], '.1%')} |"
        for r in s["segments"]
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / f"{name}.json", doc)
    atomic_write_bytes(args.out / f"{name}.md", ("\n".join(lines) + "\n").encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
