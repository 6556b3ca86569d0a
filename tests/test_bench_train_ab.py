"""benchmarks/bench_train_ab.py: per-row means of two commits' runs and their ratio."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("ab", ROOT / "benchmarks" / "bench_train_ab.py")
ab = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ab)


def _rows(**sps: float) -> list[dict]:
    return [{"row": k, "env_steps_per_s": v, "env_steps_per_cpu_s": v / 2} for k, v in sps.items()]


def test_means_over_rounds_and_ratio():
    runs = {
        "base": [_rows(a=100.0, b=50.0), _rows(a=300.0, b=70.0, only_base=1.0)],
        "new": [_rows(a=250.0, b=90.0), _rows(a=250.0, b=90.0)],
    }
    rows = {r["row"]: r for r in ab.combine(runs)}
    assert set(rows) == {"a", "b"}  # a row only one side has is left out
    assert rows["a"]["base_env_steps_per_s"] == 200.0
    assert rows["a"]["new_env_steps_per_s"] == 250.0
    assert rows["a"]["ratio"] == pytest.approx(1.25)
    assert rows["b"]["ratio"] == pytest.approx(1.5)
    assert rows["b"]["ratio_cpu"] == pytest.approx(1.5)
    assert rows["b"]["runs"] == 2


def test_bad_revision_and_rounds_are_refused_before_any_run():
    assert (
        ab.resolve("HEAD", "--base/--new")
        == subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
    )
    with pytest.raises(ValueError, match="--base/--new must name a commit"):
        ab.resolve("no-such-revision-xyz", "--base/--new")
    script = ROOT / "benchmarks" / "bench_train_ab.py"
    for args, msg in (
        (["--base", "no-such-revision-xyz"], "must name a commit"),
        (["--base", "HEAD", "--rounds", "0"], "--rounds must be >= 1"),
    ):
        out = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
        assert out.returncode == 2 and msg in out.stderr
