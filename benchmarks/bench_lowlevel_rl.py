"""Low-level benchmark: the QP, the learned policy (RL) and QP with RL fallback (QP+RL).

Every controller runs the same seeded command sequences
(:func:`hlc.locomotion.evaluate.random_segments`) through
:func:`hlc.locomotion.evaluate.track` under each condition: the three terrains (the
scenes' default 0.03 m relief), model mismatch on the plane (trunk mass x0.8 / x1.2,
foot and terrain friction x0.3 / x1.5), pushes on the plane (150 N and 250 N, a random
direction, the first 0.15 s of every segment), and a 5 s walk at 0.3 m/s. QP+RL runs as
shipped and with its optional slip rule (``qp+rl_slip``); it also gets a fault-injection
row (the QP reports failure for 0.2 s at t = 2 s of the walk) so
that its handover forces are measured even when nothing trips it naturally.

Reported per controller x condition: forward / yaw velocity RMSE, EE error, falls and
falls per 100 s simulated (``track`` stops at a fall), actuator torque RMS, energy per
second, CPU time of ``LowLevel.step`` (controller and physics) per simulated second,
per 20 ms (the high level's policy period) and per controller tick (2 ms QP, 20 ms
policy), and QP+RL's handovers (count, reasons, largest per-step actuator force change
within FORCE_WINDOW (0.1 s) of a handover, fraction of time in RL mode).

The high level's success rate on each low level comes from ``hlc eval --backend NAME``
(too slow here); its tables go to ``benchmarks/results/eval_backends.md``.

Usage::

    python benchmarks/bench_lowlevel_rl.py [--quick] [--seconds 30] [--seeds 0 1]
        [--checkpoint PATH] [--full-checkpoint PATH] [--torch-threads 1]

writes ``benchmarks/results/lowlevel_rl.json`` and ``.md`` (``--quick``: ``_quick``).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import torch  # noqa: E402

import hlc.lowlevel.qp_rl  # noqa: E402, F401  (registers "qp+rl")
import hlc.lowlevel.rl  # noqa: E402, F401  (registers "rl")
from hlc.io import atomic_write_bytes, atomic_write_json  # noqa: E402
from hlc.locomotion.evaluate import (  # noqa: E402
    Segment,
    chatter_segments,
    random_segments,
    reach_segments,
    track,
)
from hlc.lowlevel import make_lowlevel  # noqa: E402
from hlc.lowlevel.base import LowLevel  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
ROOT = Path(__file__).resolve().parents[1]
SHIPPED_LEGS = ROOT / "hlc" / "assets" / "locomotion" / "legs.pt"
SHIPPED_FULL = ROOT / "hlc" / "assets" / "locomotion" / "full.pt"
TRAINING_LEGS = ROOT / "runs" / "lowlevel_legs" / "policy.pt"
#: The high level's policy period [s], the unit of the "per 20 ms" compute column.
HL_PERIOD = 0.02
WALK = (5.0, 0.3)
"""The walk row: duration [s], forward velocity [m/s]."""
FAULT_AT, FAULT_FOR = 2.0, 0.2
"""QP+RL fault row: injected QP failure start and duration [s] of the walk."""


@dataclass(frozen=True)
class Condition:
    """One benchmark condition (the same for every controller)."""

    name: str
    group: str
    """``terrain``, ``mismatch``, ``push``, ``walk``, ``reach`` or ``chatter``."""
    terrain: str = "plane"
    friction_scale: float = 1.0
    """Multiplies the nominal foot and terrain sliding friction."""
    mass_scale: float = 1.0
    """Multiplies the trunk's mass and inertia."""
    push: float = 0.0
    """Push magnitude [N] at each segment's start (random direction), 0: none."""
    walk: bool = False
    """Constant :data:`WALK` command instead of random segments."""
    fault: bool = False
    """Inject a QP failure (QP+RL only)."""
    reach: tuple[float, float, float] | None = None
    """Scripted EE reach [m] from the ready pose while standing (reach_segments)."""
    chatter: bool = False
    """Commands redrawn every 0.1 s (chatter_segments), as a high-level policy sends."""

    def segments(self, seed: int, seconds: float) -> list[Segment]:
        """Return this condition's command sequence for ``seed``."""
        if self.reach is not None:
            return reach_segments(self.reach)
        if self.chatter:
            return chatter_segments(seed, seconds)
        if self.walk:
            return [Segment(WALK[0], WALK[1], 0.0)]
        return random_segments(seed, seconds, push=self.push)


CONDITIONS = (
    Condition("plane", "terrain"),
    Condition("heightfield", "terrain", terrain="heightfield"),
    Condition("trimesh", "terrain", terrain="trimesh"),
    Condition("mass x0.8", "mismatch", mass_scale=0.8),
    Condition("mass x1.2", "mismatch", mass_scale=1.2),
    Condition("friction x0.3", "mismatch", friction_scale=0.3),
    Condition("friction x1.5", "mismatch", friction_scale=1.5),
    Condition("push 150 N", "push", push=150.0),
    Condition("push 250 N", "push", push=250.0),
    Condition("walk 0.3 m/s, 5 s", "walk", walk=True),
    Condition("reach low ahead (+0.2, 0, -0.6) m", "reach", reach=(0.2, 0.0, -0.6)),
    Condition("reach low left (+0.1, +0.2, -0.3) m", "reach", reach=(0.1, 0.2, -0.3)),
    Condition("chatter: command redrawn every 0.1 s", "chatter", chatter=True),
    Condition(f"walk + QP fault at {FAULT_AT:g} s", "walk", walk=True, fault=True),
)


@dataclass
class Controller:
    """A low level under test: label, backend name, settings, tick period [s]."""

    label: str
    backend: str
    settings: dict = field(default_factory=dict)
    tick: float = 0.002


class FaultInjector:
    """Delegate to a QP+RL low level; make its QP fail once, at ``at`` for ``length`` [s]."""

    def __init__(self, lowlevel: LowLevel, at: float, length: float) -> None:
        self._ll, self._at, self._len = lowlevel, at, length
        self._t, self._done = 0.0, False

    def __getattr__(self, name: str):
        return getattr(self._ll, name)

    def reset(self, *args, **kwargs) -> None:
        """Reset the wrapped low level and the fault clock."""
        self._ll.reset(*args, **kwargs)
        self._t, self._done = 0.0, False

    def step(self, data, command, duration: float):
        """Step the wrapped low level, injecting the fault when its time comes."""
        if not self._done and self._t >= self._at - 1e-9:
            self._ll.inject_qp_failure(self._len)
            self._done = True
        self._t += duration
        return self._ll.step(data, command, duration)


def _git(*args: str) -> str:
    return subprocess.run(
        ["git", *args], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def git_commit() -> str:
    """Return the checkout's commit, with ``-dirty`` when tracked files are modified."""
    try:
        dirty = bool(_git("status", "-uno", "--porcelain"))
        return _git("rev-parse", "--short", "HEAD") + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def handovers(log: list[dict], seconds: float) -> dict:
    """Summarize a QP+RL ``handover_log``: counts, reasons, peak force step, RL time."""
    rl_time, since = 0.0, None
    for h in log:
        if h["to"] == "rl":
            since = h["t"]
        elif since is not None:
            rl_time += h["t"] - since
            since = None
    if since is not None:
        rl_time += seconds - since
    reasons: dict[str, int] = {}
    for h in log:
        if h["to"] == "rl":
            reasons[h["reason"]] = reasons.get(h["reason"], 0) + 1
    return {
        "to_rl": sum(h["to"] == "rl" for h in log),
        "to_qp": sum(h["to"] == "qp" for h in log),
        "reasons": reasons,
        "max_dforce_n": max((h["max_dforce"] for h in log), default=float("nan")),
        "rl_time_fraction": rl_time / seconds if seconds else float("nan"),
    }


def run_one(ctl: Controller, lowlevel: LowLevel, cond: Condition, seed: int, T: float) -> dict:
    """Track one condition; return ``track``'s metrics plus derived columns."""
    ll = FaultInjector(lowlevel, FAULT_AT, FAULT_FOR) if cond.fault else lowlevel
    t0 = time.perf_counter()
    try:
        r = track(
            ll,  # type: ignore[arg-type]
            cond.segments(seed, T),
            cond.terrain,
            seed,
            friction_scale=cond.friction_scale,
            mass_scale=cond.mass_scale,
        )
    except Exception:  # a crash is a result: record it and go on
        return {"error": traceback.format_exc(), "wall_s": time.perf_counter() - t0}
    cps = r["compute_s_per_sim_s"]
    r.update(
        falls_per_100s=100.0 * r["falls"] / r["seconds"],
        ee_error_mm=1e3 * r["ee_error_mean"],
        cpu_ms_per_sim_s=1e3 * cps,
        cpu_ms_per_20ms=1e3 * cps * HL_PERIOD,
        cpu_ms_per_tick=1e3 * cps * ctl.tick,
        wall_s=time.perf_counter() - t0,
    )
    if ctl.backend == "qp+rl":
        r["handovers"] = handovers(lowlevel.handover_log, r["seconds"])
        r["handover_log"] = list(lowlevel.handover_log)
    return r


def aggregate(runs: list[dict]) -> dict:
    """Combine one controller x condition over seeds: sums of time and falls, means."""
    ok = [r for r in runs if "error" not in r]
    out: dict = {"runs": len(runs), "errors": [r["error"] for r in runs if "error" in r]}
    if not ok:
        return out
    sec = sum(r["seconds"] for r in ok)
    falls = sum(r["falls"] for r in ok)
    out.update(seconds=sec, falls=falls, falls_per_100s=100.0 * falls / sec)
    for k in ("v_x_rmse", "yaw_rmse", "ee_error_mm", "torque_rms", "energy_j_per_s"):
        vals = [r[k] for r in ok if math.isfinite(r[k])]
        out[k] = float(np.mean(vals)) if vals else float("nan")
    cps = sum(r["compute_s_per_sim_s"] * r["seconds"] for r in ok) / sec
    for k, r0 in (("cpu_ms_per_sim_s", 1.0), ("cpu_ms_per_20ms", HL_PERIOD)):
        out[k] = 1e3 * cps * r0
    out["cpu_ms_per_tick"] = float(np.mean([r["cpu_ms_per_tick"] for r in ok]))
    statuses: dict[str, int] = {}
    for r in ok:
        for s, n in r["statuses"].items():
            statuses[s] = statuses.get(s, 0) + n
    out["statuses"] = statuses
    if "handovers" in ok[0]:
        hs = [r["handovers"] for r in ok]
        reasons: dict[str, int] = {}
        for h in hs:
            for s, n in h["reasons"].items():
                reasons[s] = reasons.get(s, 0) + n
        df = [h["max_dforce_n"] for h in hs if math.isfinite(h["max_dforce_n"])]
        out["handovers"] = {
            "to_rl": sum(h["to_rl"] for h in hs),
            "to_qp": sum(h["to_qp"] for h in hs),
            "reasons": reasons,
            "max_dforce_n": max(df) if df else float("nan"),
            "rl_time_fraction": sum(
                h["rl_time_fraction"] * r["seconds"] for h, r in zip(hs, ok, strict=True)
            )
            / sec,
        }
    return out


def goals(table: dict[str, dict[str, dict]], labels: list[str]) -> list[tuple[bool, str]]:
    """Return (passed, line) for the issue's goals."""
    out = []
    for rl in [lab for lab in labels if lab.startswith("rl")]:
        a = table["plane"].get(rl, {})
        if "falls" not in a:
            out.append((False, f"{rl}: no result on the plane"))
            continue
        ok = a["v_x_rmse"] <= 0.1 and a["falls"] == 0
        out.append(
            (
                ok,
                f"{rl} on the plane: forward RMSE {a['v_x_rmse']:.3f} m/s (<= 0.1), "
                f"falls {a['falls']} (0)",
            )
        )
    for cond in [c for c in CONDITIONS if c.group == "terrain"]:
        row = table[cond.name]
        if not all("falls" in row.get(k, {}) for k in ("qp", "rl", "qp+rl")):
            out.append((False, f"QP+RL vs QP, RL on {cond.name}: a run is missing"))
            continue
        f = {k: row[k]["falls"] for k in ("qp", "rl", "qp+rl")}
        out.append(
            (
                f["qp+rl"] <= min(f["qp"], f["rl"]),
                f"QP+RL falls on {cond.name}: {f['qp+rl']} <= min(QP {f['qp']}, RL {f['rl']})",
            )
        )
    return out


def _fmt(x, spec: str = ".3f") -> str:
    if isinstance(x, float) and not math.isfinite(x):
        return "-"
    return format(x, spec)


def markdown(meta: dict, table: dict, labels: list[str], goal_lines: list) -> str:
    """Return the results page."""
    lines = [
        "# Low level: QP vs RL vs QP+RL (B1 + Z1, MuJoCo)",
        "",
        f"- command: `{meta['command']}`",
        f"- machine: {meta['machine']}; git {meta['git']}",
        f"- seeds {meta['seeds']}, {meta['seconds']:g} s of random commands per condition "
        f"and seed; wall time {meta['wall_s']:.0f} s",
        f"- checkpoint ({meta['checkpoint']['path']}): sha256 "
        f"{meta['checkpoint']['sha256'][:12]}, {meta['checkpoint']['provenance']}",
        f"- torch threads: {meta['torch_threads']}",
        "",
        "CPU: time in `LowLevel.step` (controller + physics) per simulated second, per 20 ms "
        "(the learned policy's period) and per controller tick (QP and QP+RL: 2 ms; RL: 20 ms "
        "policy period). Falls: `track` stops at a fall, so a fallen run has fewer seconds. "
        "Energy: sum of |tau dq| over the joints per second. QP+RL handovers: "
        "to RL / back to QP (reasons), the largest per-step actuator force change within "
        "0.1 s (`qp_rl.FORCE_WINDOW`) of a handover, and the fraction of time in RL mode.",
        "",
        "| condition | controller | s | falls (/100 s) | v_x RMSE m/s | yaw RMSE rad/s "
        "| EE err mm | torque RMS Nm | energy J/s | CPU ms/sim s | ms/20 ms | ms/tick "
        "| handovers | max dF N | RL time |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|",
    ]
    for cond in CONDITIONS:
        for lab in labels:
            a = table[cond.name].get(lab)
            if a is None:
                continue
            if "falls" not in a:
                lines.append(f"| {cond.name} | {lab} | error: see the JSON |" + " |" * 12)
                continue
            h = a.get("handovers")
            if h:
                why = ", ".join(f"{k} {v}" for k, v in sorted(h["reasons"].items()))
                hand = f"{h['to_rl']}/{h['to_qp']}" + (f" ({why})" if why else "")
                hcols = f"{hand} | {_fmt(h['max_dforce_n'], '.0f')} | {h['rl_time_fraction']:.0%}"
            else:
                hcols = "- | - | -"
            lines.append(
                f"| {cond.name} | {lab} | {a['seconds']:.1f} | {a['falls']} "
                f"({_fmt(a['falls_per_100s'], '.1f')}) | {_fmt(a['v_x_rmse'])} "
                f"| {_fmt(a['yaw_rmse'])} | {_fmt(a['ee_error_mm'], '.1f')} "
                f"| {_fmt(a['torque_rms'], '.1f')} | {_fmt(a['energy_j_per_s'], '.0f')} "
                f"| {a['cpu_ms_per_sim_s']:.0f} | {a['cpu_ms_per_20ms']:.2f} "
                f"| {a['cpu_ms_per_tick']:.2f} | {hcols} |"
            )
    lines += ["", "## Goals", ""]
    lines += [f"- {'PASS' if ok else 'FAIL'}: {text}" for ok, text in goal_lines]
    lines += [
        "",
        "## High-level success per low level",
        "",
        "The teacher/student policy's success rate on each backend comes from "
        "`hlc eval --backend NAME` (hlc/training/evaluate.py), not from this script: see "
        "`benchmarks/results/eval_backends.md` (and `eval_<backend>_<policy>.md`).",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=30.0, help="random commands per run [s]")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="command-sequence seeds")
    p.add_argument("--quick", action="store_true", help="8 s runs (smoke run), _quick files")
    p.add_argument("--checkpoint", type=Path, default=SHIPPED_LEGS, help="legs policy")
    p.add_argument("--full-checkpoint", type=Path, default=SHIPPED_FULL, help="full policy")
    p.add_argument("--torch-threads", type=int, default=1, help="torch intra-op threads")
    a = p.parse_args()
    seconds = 8.0 if a.quick else a.seconds
    torch.set_num_threads(a.torch_threads)
    if not a.checkpoint.is_file():
        sys.exit(f"checkpoint not found: {a.checkpoint} (training writes {TRAINING_LEGS})")
    # one snapshot for RL and QP+RL (a training run rewrites its checkpoint each round)
    tmp = Path(tempfile.mkdtemp(prefix="bench_lowlevel_rl."))
    legs = Path(shutil.copy(a.checkpoint, tmp / "legs.pt"))
    controllers = [
        Controller("qp", "qp", {}, 0.002),
        Controller("rl", "rl", {"checkpoint": legs}, 0.02),
        Controller("qp+rl", "qp+rl", {"checkpoint": legs}, 0.002),
        # the optional slip rule (off by default: in the task it hands over to falls)
        Controller("qp+rl_slip", "qp+rl", {"checkpoint": legs, "slip_rule": True}, 0.002),
    ]
    if a.full_checkpoint.is_file():
        full = Path(shutil.copy(a.full_checkpoint, tmp / "full.pt"))
        controllers.append(Controller("rl_full", "rl", {"checkpoint": full}, 0.02))
    lowlevels = {c.label: make_lowlevel(c.backend, **c.settings) for c in controllers}
    for c in controllers:
        if c.backend == "rl":
            c.tick = lowlevels[c.label].control_dt
    labels = [c.label for c in controllers]
    t_start = time.perf_counter()
    table: dict[str, dict[str, dict]] = {}
    raw: list[dict] = []
    for cond in CONDITIONS:
        table[cond.name] = {}
        for c in controllers:
            if cond.fault and c.backend != "qp+rl":
                continue
            runs = []
            for seed in a.seeds:
                r = run_one(c, lowlevels[c.label], cond, seed, seconds)
                runs.append(r)
                raw.append({"condition": cond.name, "controller": c.label, "seed": seed, **r})
                if "error" in r:
                    print(f"{cond.name:24s} {c.label:8s} seed {seed}: ERROR\n{r['error']}")
                else:
                    print(
                        f"{cond.name:24s} {c.label:8s} seed {seed}: {r['seconds']:5.1f} s "
                        f"falls {r['falls']} v_x {r['v_x_rmse']:.3f} yaw {r['yaw_rmse']:.3f} "
                        f"EE {r['ee_error_mm']:.1f} mm CPU {r['cpu_ms_per_sim_s']:.0f} ms/s "
                        f"{r.get('handovers', '')} ({r['wall_s']:.0f} s)",
                        flush=True,
                    )
            table[cond.name][c.label] = aggregate(runs)
    goal_lines = goals(table, labels)
    ckpt = lowlevels["rl"].policy
    meta = {
        "command": shlex.join(["python", *sys.orig_argv[1:]]),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_avg": [round(x, 2) for x in os.getloadavg()],
        },
        "git": git_commit(),
        "seeds": a.seeds,
        "seconds": seconds,
        "torch_threads": a.torch_threads,
        "wall_s": time.perf_counter() - t_start,
        "checkpoint": {
            "path": os.path.relpath(a.checkpoint.resolve(), ROOT),
            "sha256": hashlib.sha256(legs.read_bytes()).hexdigest(),
            "provenance": {
                k: ckpt.provenance.get(k) for k in ("trainer", "rounds_done", "samples")
            },
        },
        "full_checkpoint": str(a.full_checkpoint) if "rl_full" in labels else None,
        "conditions": [asdict(c) for c in CONDITIONS],
        "controllers": [
            {**asdict(c), "settings": {k: str(v) for k, v in c.settings.items()}}
            for c in controllers
        ],
    }
    shutil.rmtree(tmp, ignore_errors=True)
    for ok, text in goal_lines:
        print(("PASS: " if ok else "FAIL: ") + text)
    md = markdown(meta, table, labels, goal_lines)
    print(md)
    name = "lowlevel_rl_quick" if a.quick else "lowlevel_rl"
    atomic_write_json(
        RESULTS / f"{name}.json",
        {
            **meta,
            "goals": [{"pass": ok, "goal": t} for ok, t in goal_lines],
            "table": table,
            "runs": raw,
        },
    )
    atomic_write_bytes(RESULTS / f"{name}.md", md.encode())


if __name__ == "__main__":
    main()
