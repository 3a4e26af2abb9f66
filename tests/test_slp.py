"""hairgraph.hair.slp: kernels compiled with LLVM's SLP vectoriser on, and only those."""

import numpy as np
import pytest
from numba import njit, types
from numba.core import config

from hairgraph.hair.slp import slp_njit

_SIG = types.float32(types.Array(types.float32, 1, "C", readonly=True))


def _four_minima(x):  # pragma: no cover - compiled
    """Four independent running minima: vectorised by SLP only."""
    a0 = a1 = a2 = a3 = np.float32(np.inf)
    for j in range(0, len(x) - 3, 4):
        v0, v1, v2, v3 = x[j] * x[j], x[j + 1] * x[j + 1], x[j + 2] * x[j + 2], x[j + 3] * x[j + 3]
        a0 = v0 if v0 < a0 else a0
        a1 = v1 if v1 < a1 else a1
        a2 = v2 if v2 < a2 else a2
        a3 = v3 if v3 < a3 else a3
    return a0 + a1 + a2 + a3


def _vector_ops(dispatcher) -> int:
    """Lines of the compiled LLVM IR that work on float vectors."""
    return dispatcher.inspect_llvm(dispatcher.signatures[0]).count("x float>")


def test_slp_njit_vectorises_and_puts_the_setting_back():
    before = config.SLP_VECTORIZE
    fast = slp_njit([_SIG])(_four_minima)
    assert config.SLP_VECTORIZE == before
    plain = njit([_SIG])(_four_minima)
    x = np.random.default_rng(0).normal(size=1000).astype(np.float32)
    assert fast(x) == plain(x) == _four_minima(x)
    assert _vector_ops(fast) > 0
    if not before:  # numba's default: the same loop stays scalar without SLP
        assert _vector_ops(plain) == 0


def test_slp_njit_compiles_only_its_signatures():
    fast = slp_njit([_SIG])(_four_minima)
    fast(np.zeros(8, np.float32))  # a writable array fits the readonly signature
    with pytest.raises(TypeError):
        fast(np.zeros(8))  # float64: not compiled, and not compiled lazily without SLP


def test_the_eq1_kernel_is_vectorised():
    """The Eq. 1 kernel compiled as the module compiles it (its cached code cannot be
    inspected) works on float vectors: its 8 minima share a SIMD register."""
    from hairgraph.hair import retrieval_kernels as rk

    fresh = slp_njit(rk.strand_distances_eq1.signatures, nogil=True)(
        rk.strand_distances_eq1.py_func)
    assert _vector_ops(fresh) > 0


def test_the_grouped_sample_bound_kernel_is_vectorised():
    """The same for the sample bound over 8 stroke points a pass: its 8 distances and minima
    share SIMD registers."""
    from hairgraph.hair import retrieval_kernels as rk

    fresh = slp_njit(rk.sample_bound_group_sums.signatures, nogil=True)(
        rk.sample_bound_group_sums.py_func)
    assert _vector_ops(fresh) > 0
