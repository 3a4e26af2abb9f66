"""Scalar float32 arithmetic exactly as numpy does it, for the compiled growth kernels.

The kernels (:mod:`.march_kernels`, :mod:`.resample_kernels`) reproduce the vectorised numpy
code bit for bit, so every operation must round as numpy's does. Plain float32 ``+ - * /``
and ``sqrt`` are correctly rounded in both; what differs is numpy's float32 ``exp``: on an
x86-64 CPU with AVX2 and FMA (or AVX512F) it is not libm's ``expf`` but numpy's own SIMD
kernel (Cody–Waite range reduction, a 5th/2nd-order rational polynomial evaluated with
fused multiply-adds, then scaling by 2^k). :func:`exp32` is that kernel, one lane at a time;
:func:`exp32_matches_numpy` checks it against ``np.exp`` on this machine.

Constants are written as float32 values (``_F(...)``): in numba, float32 arithmetic with a
float64 constant would be promoted to float64.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_F = np.float32

# numpy/_core/include/numpy/npy_math.h: "Constants used in vector implementation of exp(x)".
_XMAX = _F(88.72283935546875)
_XMIN = _F(-103.97208404541015625)
_LOG2E = _F(1.442695040888963407359924681001892137)
_MAGIC = _F(12582912.0)  # 0x1.8p23: adding and subtracting it rounds to the nearest integer
_C1 = _F(-6.93145752e-1)
_C2 = _F(-1.42860677e-6)
_P0 = _F(9.999999999980870924916e-01)
_P1 = _F(7.257664613233124478488e-01)
_P2 = _F(2.473615434895520810817e-01)
_P3 = _F(5.114512081637298353406e-02)
_P4 = _F(6.757896990527504603057e-03)
_P5 = _F(5.082762527590693718096e-04)
_Q0 = _F(1.0)
_Q1 = _F(-2.742335390411667452936e-01)
_Q2 = _F(2.159509375685829852307e-02)
_ZERO = _F(0.0)
_ONE = _F(1.0)
_TWO = _F(2.0)
_THREE = _F(3.0)


@intrinsic
def fma32(typingctx, a, b, c):
    """Fused ``a * b + c`` in float32 with one rounding (LLVM's ``llvm.fma.f32``)."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        f32 = ir.FloatType()
        fn = builder.module.declare_intrinsic(
            "llvm.fma", [f32], ir.FunctionType(f32, [f32, f32, f32]))
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def select(typingctx, cond, a, b):
    """``a if cond else b`` as one LLVM ``select`` (no branch: a compiled function with array
    arguments and branches pays numba's reference counting of those arrays on every call)."""
    if not isinstance(cond, types.Boolean) or a != b:
        return None
    sig = a(cond, a, b)

    def codegen(context, builder, signature, args):
        c = context.cast(builder, args[0], signature.args[0], types.boolean)
        return builder.select(builder.trunc(c, ir.IntType(1)) if c.type != ir.IntType(1) else c,
                              args[1], args[2])

    return sig, codegen


@intrinsic
def _bits_to_f32(typingctx, i):
    """The float32 with bit pattern ``i`` (int32)."""
    sig = types.float32(types.int32)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.FloatType())

    return sig, codegen


@intrinsic
def _f32_to_bits(typingctx, x):
    """The bit pattern (int32) of the float32 ``x``."""
    sig = types.int32(types.float32)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(32))

    return sig, codegen


@njit(cache=True, nogil=True, error_model="numpy")
def _scale(poly, quadrant):  # pragma: no cover
    """``poly * 2**quadrant`` by adding to the exponent bits, as numpy's ``fma_scalef_ps``
    (results below the normal range through one division)."""
    if quadrant <= _F(-125.0):
        diff = np.int32(_F(-125.0) - quadrant)
        bits = _f32_to_bits(poly) + np.int32(-125 << 23)
        return _bits_to_f32(bits) / _F(np.int32(1) << diff)
    return _bits_to_f32(_f32_to_bits(poly) + (np.int32(quadrant) << np.int32(23)))


@njit(cache=True, nogil=True, error_model="numpy")
def exp32(x):  # pragma: no cover
    """``np.exp`` of a float32 (numpy's AVX2/AVX512F kernel), as float32."""
    if x != x:
        return x
    if x >= _XMAX:
        return _F(np.inf)
    if x <= _XMIN:
        return _ZERO
    quadrant = (x * _LOG2E + _MAGIC) - _MAGIC
    r = fma32(quadrant, _C1, x)
    r = fma32(quadrant, _C2, r)
    r = fma32(quadrant, _ZERO, r)
    num = fma32(_P5, r, _P4)
    num = fma32(num, r, _P3)
    num = fma32(num, r, _P2)
    num = fma32(num, r, _P1)
    num = fma32(num, r, _P0)
    den = fma32(_Q2, r, _Q1)
    den = fma32(den, r, _Q0)
    return _scale(num / den, quadrant)


@njit(cache=True, nogil=True, error_model="numpy")
def smoothstep32(e0, inv, x):  # pragma: no cover
    """:func:`._common.smoothstep` of a float32 ``x`` with ``inv = float32(1 / (e1 - e0))``
    (e0 != e1): ``t * t * (3 - 2 t)``, t = clip((x - e0) * inv, 0, 1)."""
    t = min(max((x - e0) * inv, _ZERO), _ONE)
    return t * t * (_THREE - _TWO * t)


@njit(cache=True, nogil=True, error_model="numpy")
def _exp_all(x, out):  # pragma: no cover
    for i in range(x.size):
        out[i] = exp32(x[i])


def exp32_matches_numpy(x: np.ndarray) -> bool:
    """Whether :func:`exp32` equals ``np.exp`` bit for bit on the float32 values ``x`` (N,)."""
    x = np.ascontiguousarray(x, dtype=np.float32)
    out = np.empty_like(x)
    _exp_all(x, out)
    with np.errstate(over="ignore", under="ignore"):
        want = np.exp(x)
    return bool(np.array_equal(out.view(np.int32), want.view(np.int32)))
