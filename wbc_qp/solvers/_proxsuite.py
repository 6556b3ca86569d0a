"""Import ProxSuite's baseline build, whose answers do not depend on memory alignment.

ProxSuite's Python package loads its AVX-512 (or AVX2) extension where the CPU has it.
That build's solutions of one and the same QP differ in the last bits from run to run
(``python benchmarks/bench_proxsuite_builds.py``: 13 of 19 fresh controllers' first
walking-tick solutions differed from the first one's, by up to 1.6e-12, with the QPs
bit-identical; the baseline build: 0 of 19), most likely because its vector loops meet
the solver's own heap buffers at varying alignment to the 64-byte vectors. In a closed
loop with contacts such differences grow into different episodes, so the same seed would
not give the same numbers. The baseline (SSE2) build costs ~9 % more per solve (140 vs
128 us on the walking QPs, ~1 % of a controller tick) and is deterministic.

So this module blocks the vectorized extensions before the package's first import. Set
``WBC_QP_PROXSUITE_SIMD=1`` to let ProxSuite pick them. If ``proxsuite`` was imported
before ``wbc_qp`` (for example through ``qpsolvers``), its build stays as loaded and
:data:`DETERMINISTIC` says which one it is.
"""

from __future__ import annotations

import os
import sys

#: ProxSuite's vectorized extension modules (loaded in this order where the CPU allows).
VECTORIZED = ("proxsuite.proxsuite_pywrap_avx512", "proxsuite.proxsuite_pywrap_avx2")

if "proxsuite" not in sys.modules and os.environ.get("WBC_QP_PROXSUITE_SIMD", "") != "1":
    for _name in VECTORIZED:
        # None in sys.modules makes the import raise ModuleNotFoundError, which the
        # package's loader takes as "not built" and falls back to the baseline build.
        sys.modules.setdefault(_name, None)  # type: ignore[arg-type]

import proxsuite  # noqa: E402

#: The loaded ProxSuite extension (for example ``proxsuite.proxsuite_pywrap``).
BUILD: str = proxsuite.proxqp.dense.QP.__module__.rsplit(".proxqp", 1)[0]
#: Whether ProxQP's answers are bit-reproducible (the baseline build is loaded).
DETERMINISTIC: bool = BUILD == "proxsuite.proxsuite_pywrap"

__all__ = ["BUILD", "DETERMINISTIC", "VECTORIZED", "proxsuite"]
