"""benchmarks/bench_wbc.py's tick breakdown: parts add up, every timer is removed after."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
_spec = importlib.util.spec_from_file_location("bench_wbc", ROOT / "benchmarks" / "bench_wbc.py")
bench = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = bench  # dataclasses look their module up
_spec.loader.exec_module(bench)


def test_breakdown_parts_cover_the_tick_and_the_timers_are_removed():
    from wbc_qp.controllers import legged_manipulator as lm

    originals = {a: vars(lm.SwingTrajectory)[a] for a in ("evaluate", "retarget", "__init__")}
    finish = lm._kernels.finish_torques
    r = bench.breakdown_tick(warmup=300, ticks=200)  # the walk starts at 0.5 s: a trot
    parts = r["parts"]
    assert list(parts) == [p[0] for p in bench.BREAKDOWN_PARTS]
    for label in (
        "Pinocchio update",
        "gait schedule",
        "QP build",
        "solve",
        "torques",
        "bridge",
    ):
        assert parts[label]["mean_us"] > 0, label
    # swing feet while trotting: the swing curves are evaluated every tick
    assert parts["footholds and swing curves"]["calls_per_tick"] >= 2
    assert parts["solve"]["calls_per_tick"] >= 1
    total = sum(p["mean_us"] for p in parts.values())
    np.testing.assert_allclose(total, r["step_with_timers"]["mean_us"], rtol=1e-9)
    # class-level and module-level timers restored: later code in the process untouched
    for attr, fn in originals.items():
        assert vars(lm.SwingTrajectory)[attr] is fn, attr
    assert lm._kernels.finish_torques is finish
