"""Compiled kernels with LLVM's SLP (superword-level parallelism) vectoriser on.

Numba compiles with LLVM's loop vectoriser but leaves the SLP vectoriser off by default
since numba 0.57 (numba PR #8852: LLVM miscompiled some code with it). A loop carrying a few
independent scalar accumulators, such as the 8 running minima of
:func:`hairgraph.hair.retrieval_kernels.strand_distances_eq1`, is vectorised only by SLP
(one SIMD register instead of 8 scalars): about 4x faster there.

:func:`slp_njit` turns SLP on for the kernels it compiles, and for no other: each is compiled
at import for the signatures it is given (lazy compilation is then off, so a call with other
types raises instead of compiling without SLP), under numba's compiler lock with the setting
put back after. Each such kernel must be tested against a kernel compiled without SLP.
"""

from __future__ import annotations

from numba import njit
from numba.core import config
from numba.core.compiler_lock import global_compiler_lock

__all__ = ["slp_njit"]


def slp_njit(signatures, **options):
    """``numba.njit(signatures, **options)`` with the SLP vectoriser on while it compiles.

    Parameters
    ----------
    signatures : the numba signatures to compile (readonly arrays in them also accept
        writable ones).
    **options : as for :func:`numba.njit` (``cache=True`` keeps the SLP-compiled code).
    """

    def decorate(func):
        with global_compiler_lock:
            before = config.SLP_VECTORIZE
            config.SLP_VECTORIZE = 1
            try:
                return njit(signatures, **options)(func)
            finally:
                config.SLP_VECTORIZE = before

    return decorate
