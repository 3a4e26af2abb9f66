"""The compiled style-growth helpers round exactly as the numpy code they replace.

The growth march (``styles.march_kernels``) depends on ``_exact.exp32`` being numpy's float32
``exp``; the resampling and collision kernels are checked against the vectorised numpy
formulas they replaced. The end-to-end guard is ``test_style_digests``.
"""

from __future__ import annotations

import numpy as np
import pytest

from hairgraph.hair.resample import resample_with_values


def _numpy_simd_exp() -> bool:
    """Whether numpy's float32 exp is its AVX2+FMA3 / AVX512F kernel on this CPU."""
    from numpy._core._multiarray_umath import __cpu_features__ as f

    return bool(f.get("AVX512F") or (f.get("AVX2") and f.get("FMA3")))


@pytest.mark.skipif(not _numpy_simd_exp(), reason="numpy's float32 exp is libm's on this CPU")
def test_exp32_is_numpys_float32_exp():
    from hairgraph.hair.styles._exact import exp32_matches_numpy

    rng = np.random.default_rng(0)
    x = np.concatenate([
        np.array([0.0, -0.0, 1.0, -1.0, -87.0, -87.5, -100.0, -103.9, -104.0, 88.7, 89.0,
                  -np.inf, np.inf], dtype=np.float32),
        (-rng.random(200_000) * 110.0).astype(np.float32),
        (rng.standard_normal(200_000) * 3.0).astype(np.float32),
    ])
    assert exp32_matches_numpy(x)


def _resample_reference(points, counts, samples):
    """The vectorised numpy resampling the compiled one replaced (global search)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    d = np.diff(pts, axis=0)
    seg = np.sqrt(np.einsum("ij,ij->i", d, d))
    seg[starts[1:] - 1] = 0.0
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    base, total = cum[starts], cum[starts + counts - 1] - cum[starts]
    target = base[:, None] + np.linspace(0.0, 1.0, samples)[None, :] * total[:, None]
    idx = np.clip(np.searchsorted(cum, target, side="right") - 1, starts[:, None],
                  (starts + counts - 2)[:, None])
    span = cum[idx + 1] - cum[idx]
    t = np.divide(target - cum[idx], span, out=np.zeros_like(target), where=span > 0)
    t[:, 0], t[:, -1] = 0.0, 1.0
    idx[:, 0], idx[:, -1] = starts, starts + counts - 2
    v = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    tt = t.astype(np.float32)[..., None]
    return v[idx] + tt * (v[idx + 1] - v[idx])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_compiled_resampling_equals_the_vectorised_formula(dtype):
    rng = np.random.default_rng(1)
    counts = rng.integers(2, 60, 400)
    pts = np.cumsum(rng.normal(0.0, 1.0, (counts.sum(), 3)), axis=0).astype(dtype)
    pts[5:9] = pts[4]  # zero-length segments
    pts[counts[0]:counts[0] + counts[1]] = pts[counts[0]]  # a strand of zero length
    got, _ = resample_with_values(pts, counts, 37)
    assert got.dtype == np.float32 and got.shape == (400, 37, 3)
    assert np.array_equal(got, _resample_reference(pts, counts, 37))


def test_compiled_maybe_below_equals_the_vectorised_formula():
    from hairgraph.hair.head import SDFGrid
    from hairgraph.hair.styles import SdfSampler

    rng = np.random.default_rng(2)
    x, y, z = np.meshgrid(*[np.arange(-40.0, 41.0, 2.0)] * 3, indexing="ij")
    values = (np.sqrt(x**2 + y**2 + z**2) - 25.0).astype(np.float32)
    s = SdfSampler(SDFGrid(origin=np.array([-40.0, -40.0, -40.0]), spacing=2.0, values=values))
    p = rng.normal(0.0, 35.0, (20_000, 3))
    p[:500] = np.round(p[:500] / 2.0) * 2.0 + 1.0  # half-way between nodes
    q = np.clip(p, s.origin, s.upper)
    i = np.rint((q - s.origin) * (1.0 / s.h)).astype(np.int64)
    out = p - q
    want = s.flat[i @ s.strides, 0] + np.sqrt(np.einsum("ij,ij->i", out, out)) < 3.0 + 0.9 * s.h
    assert np.array_equal(s.maybe_below(p, 3.0), want)
