"""Where example-robot-data keeps its URDFs in this environment."""

from __future__ import annotations

import functools
import site
import sys
from pathlib import Path

_SUBDIR = Path("cmeel.prefix") / "share"


@functools.cache
def share_dir() -> Path:
    """Return the ``share`` folder holding ``example-robot-data/robots``.

    The PyPI package ``example-robot-data`` installs its robots under
    ``site-packages/cmeel.prefix/share/example-robot-data``; that ``share`` folder is
    also the package directory that resolves the URDFs' ``package://`` mesh paths.
    """
    candidates = [Path(p) for p in sys.path if p]
    candidates += [Path(p) for p in site.getsitepackages()]
    for base in candidates:
        share = base / _SUBDIR
        if (share / "example-robot-data" / "robots").is_dir():
            return share
    raise FileNotFoundError(
        "example-robot-data is not installed: run `pip install example-robot-data`"
    )


def robot_file(relative: str) -> Path:
    """Return the absolute path of a file under ``example-robot-data/robots``.

    Args:
        relative: path below ``robots/``, e.g. ``"b1_description/urdf/b1-z1.urdf"``.
    """
    path = share_dir() / "example-robot-data" / "robots" / relative
    if not path.is_file():
        raise FileNotFoundError(f"example-robot-data has no file robots/{relative}")
    return path
