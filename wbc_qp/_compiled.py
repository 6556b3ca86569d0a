"""The compiled hot path: numba kernels and the switch between them and the reference.

Per tick the controller does a few hundred small array operations; in numpy each costs
about a microsecond of interpreter overhead, far more than its arithmetic. The hot
pieces (task references, constraint rows, the QP assembly, the torque recovery) have a
kernel here, compiled by numba on first use and cached on disk. The plain numpy code
they replace stays in place as the *reference path*: it is what the kernels are tested
against (``tests/wbc_qp/test_compiled.py``: QP matrices and torques agree to 1e-6).

Switch: :func:`use_compiled` (process-wide), or the environment variable
``WBC_QP_COMPILED=0`` read at import. Without numba installed the reference path runs.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

try:
    from numba import njit as _njit

    AVAILABLE = True
except ImportError:  # pragma: no cover - numba is a dependency; kept for odd platforms
    AVAILABLE = False

#: whether the kernels run (read at every call site; change it with :func:`use_compiled`)
ENABLED = AVAILABLE and os.environ.get("WBC_QP_COMPILED", "1") not in ("0", "false", "no")


def njit(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Compile ``fn`` with numba (cached, no Python fallback); identity without numba."""
    if not AVAILABLE:  # pragma: no cover
        return fn
    return _njit(cache=True, nogil=True)(fn)


def preload(fn: Callable[..., Any], args: tuple) -> None:
    """Make the kernel ``fn``'s machine code for ``args``' types ready without running it.

    Numba loads a kernel's compiled code (from its on-disk cache, tens of milliseconds
    for a large kernel; compiled the first time on a machine) at the first call with
    those argument types. A kernel first called in the middle of a control loop stalls
    that tick; this does the load at a moment the caller picks (a lane's construction).
    Nothing without numba.
    """
    if AVAILABLE and hasattr(fn, "compile"):
        from numba import typeof

        fn.compile(tuple(typeof(a) for a in args))


def pick(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Return the kernel ``fn`` when the kernels run, else its Python source.

    For a kernel written once in numba's subset of Python: the reference path runs that
    same source interpreted (``fn.py_func``).
    """
    return fn if ENABLED else getattr(fn, "py_func", fn)


def use_compiled(flag: bool) -> None:
    """Run the compiled kernels (True) or the numpy reference path (False), process-wide.

    Raises:
        RuntimeError: if ``flag`` is True and numba is not installed.
    """
    global ENABLED
    if flag and not AVAILABLE:  # pragma: no cover
        raise RuntimeError("use_compiled(True) needs numba (pip install numba)")
    ENABLED = bool(flag)


@contextmanager
def reference_path() -> Iterator[None]:
    """Context manager: run the numpy reference path inside, restore the switch after."""
    before = ENABLED
    use_compiled(False)
    try:
        yield
    finally:
        use_compiled(before)
