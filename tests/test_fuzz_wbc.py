"""benchmarks/fuzz_wbc.py: counts in the results, no NaN torques, seeds reproduce."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from wbc_qp.formulations.qp_problem import QPProblem

ROOT = Path(__file__).resolve().parents[1]
_PATH = ROOT / "benchmarks" / "fuzz_wbc.py"
_spec = importlib.util.spec_from_file_location("fuzz_wbc", _PATH)
fuzz = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = fuzz  # dataclasses look their module up
_spec.loader.exec_module(fuzz)

COUNTS = ("ticks", "nan_torques", "unchecked_answers", "fallbacks", "exceptions")
#: Fields that depend on the clock, not on the draws.
TIMING = ("compute_s", "wall_s", "ticks_per_s", "tick_us")


def _run(out_dir: Path, seed: int, ticks: int = 300) -> dict:
    cfg = fuzz.FuzzConfig(ticks=ticks, seed=seed, out_dir=out_dir, progress=False)
    fuzz.main(cfg)
    return json.loads((out_dir / "fuzz_wbc.json").read_text())


def _counts(result: dict) -> dict:
    return {
        name: {k: v for k, v in c.items() if k not in TIMING}
        for name, c in result["controllers"].items()
    }


def test_fuzz_writes_counts_without_nan_and_the_same_seed_repeats_them(tmp_path):
    first = _run(tmp_path / "a", seed=3)
    assert (tmp_path / "a" / "fuzz_wbc.md").read_text().startswith("# Fuzz")
    assert first["totals"]["ticks"] == 300
    for field in COUNTS:
        assert first["totals"][field] is not None, field
    legged, arm = first["controllers"]["legged"], first["controllers"]["arm"]
    assert legged["ticks"] == 240 and arm["ticks"] == 60  # the 80 / 20 split
    for c in (legged, arm):
        for field in COUNTS:
            assert isinstance(c[field], int), field
        assert c["nan_torques"] == 0
        assert c["unchecked_answers"] == 0
        assert c["exceptions"] == 0, c["exception_examples"]
        assert c["solves"] >= c["ticks"]  # every tick's solve was rechecked
        assert sum(c["statuses"].values()) == c["ticks"]
    assert arm["fallbacks_counter_agrees"]
    assert len(legged["ticks_by_contacts"]) >= 2  # the contact mode changed
    assert first["command"] and first["date"] and first["machine"]["cpus"]
    assert first["config"]["seed"] == 3
    second = _run(tmp_path / "b", seed=3)
    assert _counts(second) == _counts(first)
    other = _run(tmp_path / "c", seed=4)
    assert (
        other["controllers"]["legged"]["max_ok_violation"] != legged["max_ok_violation"]
    )  # the seed reaches the draws


def test_answer_check_counts_an_ok_answer_that_violates_its_constraints():
    # x in [0, 1] per coordinate; a solver that returns x = 2 as "ok"
    n = 2
    problem = QPProblem(
        np.eye(n),
        np.zeros(n),
        np.zeros((0, n)),
        np.zeros(0),
        np.zeros((0, n)),
        np.zeros(0),
        np.zeros(0),
        np.zeros(n),
        np.ones(n),
    )
    answers = iter([np.full(n, 2.0), np.full(n, 0.5), np.full(n, np.nan)])

    class Liar:
        check_tolerance = 1e-4

        def solve(self, p):
            return SimpleNamespace(ok=True, x=next(answers), cold_retry=False)

    solver = Liar()
    check = fuzz.AnswerCheck(solver)
    for _ in range(3):
        solver.solve(problem)
    counts = check.counts(3)
    assert counts["solves"] == counts["solves_ok"] == 3
    assert counts["unchecked_answers"] == 2  # the violating and the NaN answer
    check.remove()
    assert solver.solve.__func__ is Liar.solve


def test_tally_counts_nan_torques_limits_and_exceptions():
    tally = fuzz.Tally(np.array([1.0, 1.0]))
    tally.run(0, lambda: (np.array([0.5, np.nan]), "ok"))
    tally.run(1, lambda: (np.array([0.5, 2.0]), "ok"))
    tally.run(2, lambda: (np.zeros(2), "qp_failed"))

    def boom():
        raise ValueError("bad state")

    tally.run(3, boom)
    counts = tally.counts(fuzz.AnswerCheck(object()), wall=1.0)
    assert counts["ticks"] == 4 and counts["nan_torques"] == 1
    assert counts["torques_over_limit"] == 1 and counts["fallbacks"] == 1
    assert counts["exceptions"] == 1 and "bad state" in counts["exception_examples"][0]
    assert counts["unchecked_answers"] is None  # no solver to recheck


def test_invalid_options_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="legged_share"):
        fuzz.main(fuzz.FuzzConfig(ticks=10, legged_share=1.0, out_dir=tmp_path))
    with pytest.raises(ValueError, match="ticks must be >= 2"):
        fuzz.main(fuzz.FuzzConfig(ticks=1, out_dir=tmp_path))
