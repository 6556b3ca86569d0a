"""What a benchmark records about the machine it ran on (platform, CPUs, load, versions)."""

from __future__ import annotations

import os
import platform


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
