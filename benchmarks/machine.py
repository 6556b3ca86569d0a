"""What a benchmark records about the machine it ran on (platform, CPUs, load, versions)."""

from __future__ import annotations

import os
import platform
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def load_average() -> tuple[float, float, float]:
    """Return the 1, 5 and 15 minute load averages."""
    return os.getloadavg()


def machine_info(load_start: tuple[float, float, float], **versions: str) -> dict:
    """Return the platform, CPU count, load at ``load_start`` and now, and ``versions``.

    Args:
        load_start: :func:`load_average` when the benchmark started.
        **versions: library versions to record (e.g. ``torch=torch.__version__``).
    """
    return {
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_avg_start": tuple(load_start),
        "load_avg": load_average(),
        **versions,
    }


def cpu_name() -> str:
    """Return the CPU model from /proc/cpuinfo (the platform's processor string elsewhere)."""
    try:
        with open("/proc/cpuinfo") as f:
            return next(line.split(":", 1)[1].strip() for line in f if "model name" in line)
    except (OSError, StopIteration):
        return platform.processor()


def code_state(folder: str = "wbc_qp") -> dict:
    """Return the measured code's commit and whether ``folder`` has uncommitted changes."""
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        try:
            return subprocess.run(
                ["git", *args], cwd=root, capture_output=True, text=True, check=True
            ).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    return {
        "git_commit": git("rev-parse", "--short", "HEAD"),
        f"{folder}_uncommitted_changes": bool(git("status", "--porcelain", "--", folder)),
    }


def package_version(name: str) -> str:
    """Return the installed distribution's version, or ``"unknown"``."""
    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"
