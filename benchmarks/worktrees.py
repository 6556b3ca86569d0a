"""Temporary git worktrees of other commits, for benchmarks that compare two commits.

Used by ``bench_train_ab.py`` and ``rollout_digest.py``: each runs another commit's code
from a detached worktree that is removed afterwards.
"""

from __future__ import annotations

import subprocess
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def git(*args: str) -> str:
    """Run ``git -C REPO args`` and return its stripped stdout (raises on failure)."""
    done = subprocess.run(["git", "-C", str(REPO), *args], check=True, capture_output=True)
    return done.stdout.decode().strip()


def resolve(rev: str, option: str) -> str:
    """Return the full commit hash of ``rev``, or raise ValueError naming ``option``."""
    try:
        return git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}")
    except subprocess.CalledProcessError:
        raise ValueError(f"{option} must name a commit of this repository; got {rev!r}") from None


@contextmanager
def checkouts(revs: dict[str, str], prefix: str) -> Iterator[dict[str, Path]]:
    """Yield ``{name: path}`` of detached worktrees of ``revs`` (commit hashes) in a temp dir.

    The worktrees are removed on exit, also after an error.
    """
    with tempfile.TemporaryDirectory(prefix=prefix) as tmp:
        trees = {name: Path(tmp) / name for name in revs}
        try:
            for name, rev in revs.items():
                git("worktree", "add", "--detach", "--quiet", str(trees[name]), rev)
            yield trees
        finally:
            for tree in trees.values():
                if tree.exists():
                    git("worktree", "remove", "--force", str(tree))
