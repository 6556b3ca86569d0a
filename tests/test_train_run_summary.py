"""benchmarks/train_run.py: a run's throughput segments and success crossings."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("train_run", ROOT / "benchmarks" / "train_run.py")
train_run = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(train_run)


def _history(n: int = 8) -> list[dict]:
    # 100 env-steps per iteration; the first half at 1 s per iteration, then 2 s
    rows, t = [], 0.0
    for i in range(n):
        t += 1.0 if i < n // 2 else 2.0
        rows.append(
            {"iteration": i, "steps": 100 * (i + 1), "time_s": t, "success_rate_10it": i / 8}
        )
    return rows


def test_summary_segments_and_crossings():
    s = train_run.summarize(_history(), segments=2)
    assert s["iterations"] == 8 and s["env_steps"] == 800 and s["training_s"] == 12.0
    assert [r["env_steps_per_s"] for r in s["segments"]] == [100.0, 50.0]
    assert [r["iterations"] for r in s["segments"]] == [[0, 3], [4, 7]]
    # 8 iterations: no full 10-iteration window, so no crossing is reported
    assert s["first_reached"]["50%"] is None
    assert s["success_rate_last_100it"] == pytest.approx(sum(range(8)) / 8 / 8)
    # a fine-tuning run: the starting policy's first episodes succeed at once, then the
    # rate drops and climbs back; only full windows count (a resumed run's too)
    rates = [1.0, 1.0, 0.9] + [0.3] * 9 + [0.6, 0.85, 0.95]
    for first in (0, 40):
        rows = [
            {"iteration": first + i, "steps": 100 * (i + 1), "time_s": i + 1.0, **r}
            for i, r in enumerate({"success_rate_10it": x} for x in rates)
        ]
        s = train_run.summarize(rows)
        assert s["first_reached"]["50%"] == {"iteration": first + 12, "time_s": 13.0}
        assert s["first_reached"]["80%"]["iteration"] == first + 13
        assert s["first_reached"]["90%"]["iteration"] == first + 14
    with pytest.raises(ValueError, match="history is empty"):
        train_run.summarize([])


def test_script_writes_the_tables(tmp_path):
    run = tmp_path / "myrun"
    run.mkdir()
    (run / "history.json").write_text(json.dumps(_history()))
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "train_run.py"), str(run)]
        + ["--name", "x", "--out", str(tmp_path / "results")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stderr
    doc = json.loads((tmp_path / "results" / "x.json").read_text())
    assert doc["env_steps"] == 800 and doc["command"].endswith("--name x")
    assert "| 0-1 | 200 |" in (tmp_path / "results" / "x.md").read_text()
    missing = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "train_run.py"), str(tmp_path / "none")],
        capture_output=True,
        text=True,
    )
    assert missing.returncode != 0 and "no history.json" in missing.stderr
