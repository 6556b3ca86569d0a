"""benchmarks/rollout_digest.py: seeded rollouts hash the same, run to run and commit to commit."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "benchmarks" / "rollout_digest.py"
SMALL = ["--steps", "2", "--num-envs", "4", "--pool-size", "1"]  # 3 teachers in the mix


def test_head_against_itself_gives_the_same_digests(tmp_path):
    # the base side runs in a fresh process on a worktree of HEAD: same code, same numbers
    done = subprocess.run(
        [sys.executable, str(SCRIPT), "--base", "HEAD", *SMALL, "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    doc = json.loads((tmp_path / "rollout_digest.json").read_text())
    assert set(doc["cases"]) == set(doc["base_cases"]) and len(doc["cases"]) == 3
    for name, case in doc["cases"].items():
        assert len(case["digest"]) == 16
        assert case["digest"] == doc["base_cases"][name]["digest"], name
    # the shipped policy's rollouts differ from a fresh policy's
    assert len({c["digest"] for c in doc["cases"].values()}) == 3
    assert "| yes |" in (tmp_path / "rollout_digest.md").read_text()


def test_bad_arguments_are_refused_before_any_run(tmp_path):
    for args, msg in (
        (["--steps", "0"], "--steps must be >= 1"),
        (["--num-envs", "1"], "--num-envs must be >= 2"),
        (["--base", "no-such-revision-xyz"], "--base must name a commit"),
    ):
        done = subprocess.run(
            [sys.executable, str(SCRIPT), *args, "--out", str(tmp_path)],
            capture_output=True,
            text=True,
        )
        assert done.returncode == 2 and msg in done.stderr, done.stderr
    assert not (tmp_path / "rollout_digest.json").exists()
