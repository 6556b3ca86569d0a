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
    from wbc_qp.controllers._legged_lane import LeggedLane

    cls = lm.LeggedManipulatorController
    walk = {k: vars(cls)[k] for k in ("_walk_tick", "_walk_inputs", "_walk_outputs")}
    lane_run, run_walking = vars(LeggedLane)["run"], vars(LeggedLane)["run_walking"]
    finish, fused = lm._kernels.finish_torques, lm._kernels.legged_torques
    r = bench.breakdown_tick(warmup=300, ticks=200)  # the walk starts at 0.5 s: a trot
    parts = r["parts"]
    assert list(parts) == [p[0] for p in bench.BREAKDOWN_PARTS]
    lane = "QP build, solve and torques in one kernel"
    walking = "locomotion kernel, QP build, solve and torques in one kernel"
    for label in ("Pinocchio update", "locomotion reference and EE target", walking, "bridge"):
        assert parts[label]["mean_us"] > 0, label
    # the locomotion reference's Python once per controller tick (twice on a tick whose
    # stance changed under a one-kernel call: before and after it); each QP solved by
    # the solver or a lane, mostly in one call with the locomotion kernel (a stance's
    # first ticks make the lanes, a contact change takes the lane alone)
    loco = parts["locomotion reference and EE target"]["calls_per_tick"]
    assert 1 <= loco <= 1.1
    solved = sum(parts[k]["calls_per_tick"] for k in ("solve", lane, walking))
    assert solved >= 1
    assert parts[walking]["calls_per_tick"] > 0.8
    total = sum(p["mean_us"] for p in parts.values())
    np.testing.assert_allclose(total, r["step_with_timers"]["mean_us"], rtol=1e-9)
    # class-level and module-level timers restored: later code in the process untouched
    assert {k: vars(cls)[k] for k in walk} == walk
    assert lm._kernels.finish_torques is finish and lm._kernels.legged_torques is fused
    assert vars(LeggedLane)["run"] is lane_run
    assert vars(LeggedLane)["run_walking"] is run_walking


def test_one_call_against_two_calls_times_both_controllers_as_configured():
    from wbc_qp.controllers._legged_lane import LeggedLane

    run_walking = vars(LeggedLane)["run_walking"]
    r = bench.walk_lane_side_by_side(warmup=300, ticks=200)  # a trot from 0.5 s
    assert r["ticks"] == 200
    # the default controller takes the one call on most ticks, the other never
    assert r["one_call_ticks"] > 0.8 * 200
    assert r["one_call_ticks_of_the_two_call_controller"] == 0
    assert r["one_call_step"]["n"] == r["two_calls_step"]["n"] == 200
    assert np.isfinite(r["ratio"]) and r["ratio"] > 0
    assert vars(LeggedLane)["run_walking"] is run_walking  # the counter removed


def test_whole_tick_run_times_compute_and_step_only():
    from wbc_qp.controllers._legged_lane import LeggedLane

    run, run_walking = vars(LeggedLane)["run"], vars(LeggedLane)["run_walking"]
    r = bench.id_tick(bench._walk_command, 300, 200, options={"solver": "daqp"}, parts=False)
    assert set(r) == {"realtime_factor", "compute", "step", "not_ok"}
    assert r["compute"]["n"] == r["step"]["n"] == 200 and r["not_ok"] == 0
    # the step is the bridge plus compute: never shorter, tick by tick in the median
    assert r["step"]["median_us"] > r["compute"]["median_us"] > 0
    assert 0 < r["realtime_factor"] < 1e4
    assert vars(LeggedLane)["run"] is run and vars(LeggedLane)["run_walking"] is run_walking
    with_parts = bench.id_tick(bench._walk_command, 300, 200, options={"solver": "daqp"})
    assert with_parts["update"]["n"] == 200 and with_parts["lane_ticks"] > 0
