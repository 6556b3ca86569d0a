import json

import numpy as np
import pytest
import torch

from hlc.evaluation import breakdown, failure_modes, wilson_interval, write_report
from hlc.evaluation.protocol import EvalProtocol
from hlc.evaluation.report import FAILURES


def test_wilson_interval_known_values():
    # Reference values (Wilson score, z = 1.96): 8/10 -> (0.4902, 0.9433).
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3)
    assert hi == pytest.approx(0.9433, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    lo, hi = wilson_interval(0, 50)
    assert lo == 0.0 and 0.0 < hi < 0.1
    with pytest.raises(ValueError, match="successes must be in"):
        wilson_interval(3, 2)
    # all or none succeeded: that bound is the rate exactly (49 of 49 rounded to
    # 0.9999999999999999 and broke the report's error bars)
    for n in range(1, 400):
        assert wilson_interval(n, n)[1] == 1.0 and wilson_interval(0, n)[0] == 0.0


def test_report_plots_a_bin_where_every_episode_succeeded(tmp_path):
    records = [
        {**r, "table_height": 0.05 if i < 49 else 0.35, "success": True if i < 49 else r["success"]}
        for i, r in enumerate(_records(n=98))
    ]
    write_report(records, tmp_path, {"title": "t"}, name="all_ok")
    assert (tmp_path / "all_ok_height.png").stat().st_size > 0


def _records(n=60, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        success = bool(rng.uniform() < 0.6)
        out.append(
            {
                "tag": i,
                "outcome": "success" if success else ("dropped" if i % 2 else "timeout"),
                "success": success,
                "lifted": success and i % 3 == 0,
                "category": ("spherical", "cuboidal")[i % 2],
                "terrain": ("plane", "heightfield", "trimesh")[i % 3],
                "table_height": float(rng.uniform(0, 0.6)),
                "start_distance": (0.1, 0.3, 0.5)[i % 3],
            }
        )
    return out


def test_breakdown_counts_add_up():
    recs = _records()
    for key in ("category", "terrain", "start_distance", "height_bin"):
        rows = breakdown(recs, key)
        assert sum(r["n"] for r in rows) == len(recs)
        assert sum(r["successes"] for r in rows) == sum(r["success"] for r in recs)
        for r in rows:
            assert r["ci95"][0] <= r["success_rate"] <= r["ci95"][1]
            fails = sum(r[f"fail_{f}"] for f in FAILURES)
            assert fails == r["n"] - r["successes"]
    bins = [r["height_bin"] for r in breakdown(recs, "height_bin")]
    assert bins == sorted(bins) and all("-" in b for b in bins)


def test_write_report_files(tmp_path):
    recs = _records()
    # five of the successes at the first crossing did not hold (knocked off, unsettled)
    knocked = [r for r in recs if not r["success"]][:5]
    for r in recs:
        r["success_first_crossing"] = r["success"] or r in knocked
    doc = write_report(recs, tmp_path, {"title": "t", "command": "x"}, name="e")
    saved = json.loads((tmp_path / "e.json").read_text())
    assert saved["overall"]["n"] == len(recs) == doc["overall"]["n"]
    n, s = len(recs), sum(r["success"] for r in recs)
    assert saved["overall"]["success_rate"] == s / n
    assert saved["overall"]["success_first_crossing_rate"] == (s + 5) / n
    md = (tmp_path / "e.md").read_text()
    assert "Success by object category" in md and "spherical" in md
    assert "first crossing" in md and f"{100 * (s + 5) / n:.1f} %" in md
    assert (tmp_path / "e_height.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_protocol_validation():
    with pytest.raises(ValueError, match="categories"):
        EvalProtocol(categories=("bananas",))
    with pytest.raises(ValueError, match="episodes_per_category"):
        EvalProtocol(episodes_per_category=0)
    with pytest.raises(ValueError, match="table_height_range"):
        EvalProtocol(table_height_range=(0.3, 0.1))
    assert EvalProtocol(episodes_per_category=4).num_episodes == 24


def test_failure_modes_summarize_each_outcome():
    recs = _records()
    for i, r in enumerate(recs):
        r["closest_gripper_m"] = 0.01 if r["success"] else 0.1 + 0.01 * (i % 5)
        r["max_displacement_m"] = 0.12 if r["success"] else 0.0
        r["forward_tracking"] = None if i % 7 == 0 else 0.5
    rows = failure_modes(recs)
    assert rows[0]["outcome"] == "success"  # successes first, then the failures by name
    assert [r["outcome"] for r in rows[1:]] == sorted(r["outcome"] for r in rows[1:])
    assert sum(r["n"] for r in rows) == len(recs)
    by = {r["outcome"]: r for r in rows}
    assert by["success"]["closest_gripper_m"] == 0.01
    assert by["timeout"]["closest_gripper_m"] >= 0.1 and by["timeout"]["max_displacement_m"] == 0
    assert by["success"]["forward_tracking"] == 0.5  # the episodes without it left out
    assert by["success"]["yaw_tracking"] is None  # no episode has it


def test_env_records_carry_the_diagnostics():
    from hlc.env import EnvConfig, LocoManipEnv

    cfg = EnvConfig(
        num_envs=2, pool_size=2, terrains=("plane",), categories=("cuboidal",), episode_steps=3
    )
    env = LocoManipEnv(cfg, perception=False)
    rng = np.random.default_rng(0)
    ended = []
    for _ in range(3):
        env.step(torch.as_tensor(rng.uniform(-1, 1, (2, 9)), dtype=torch.float32))
        ended += env.last_episodes
    assert len(ended) == 2
    for e in ended:
        assert 0.0 <= e["base_command_saturated"] <= 1.0 and e["yaw_flips_per_step"] <= 1.0
        assert e["closest_gripper_m"] > 0 and e["ee_target_error_m"] >= 0
        assert e["forward_tracking"] is None or np.isfinite(e["forward_tracking"])
        assert e["lowlevel_failures"] >= 0 and e["fallback_switches"] == 0
