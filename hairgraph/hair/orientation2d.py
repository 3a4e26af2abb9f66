"""Dense 2D orientation map of a hair photo (ALGORITHMS.md §6).

An oriented filter bank (even Gabor, Chai et al. 2012 parameters, or the HairSketch DoG line
filter) is applied to a grayscale image, one orientation at a time (one forward FFT, then one
inverse FFT per orientation); the per-pixel arg-max with parabolic sub-bin refinement gives the
orientation and the streaming-exact Paris variance gives the confidence. The confidence map is
re-filtered a few times (iterative refinement) and low-confidence pixels are finally smoothed in
the double-angle domain.

Responses are rectified as max(G_k * I, 0) by default, as both public lineages do (Chai's
``HairImage.cpp`` clamps negative responses, HairSketch keeps the signed maximum clamped at 0):
the confidence map then has one ridge per bright strand, which is what the refinement passes
re-filter. ``rectify="abs"`` gives |G_k * I| (§6.2) and is only reliable with ``passes=1``.

Convention (§0.1): θ ∈ [0, π) is measured from +u (right) toward +v (down), so the hair
direction is m = (cos θ, sin θ) in (u, v) pixels and θ grows clockwise on screen. Pixel centres
are at integer coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.fft as sfft
from numba import njit

_WORKERS = 2
_SPECTRUM_CACHE_BYTES = 400 * 2**20  # keep the K filter spectra across passes below this size


@dataclass(frozen=True)
class OrientationMap:
    """A dense 2D orientation map.

    Attributes
    ----------
    theta : (H, W) float32, radians in [0, π), from +u toward +v.
    confidence : (H, W) float32 in [0, 1]; 0 outside ``mask``.
    mask : (H, W) bool, the hair region the map was computed in.
    """

    theta: np.ndarray
    confidence: np.ndarray
    mask: np.ndarray

    def double_angle(self) -> np.ndarray:
        """(H, W, 2) float32 field conf·(cos 2θ, sin 2θ), safe to interpolate."""
        return double_angle(self.theta, self.confidence)


# ----------------------------------------------------------------------------------------------
# Filter bank
# ----------------------------------------------------------------------------------------------


def filter_angles(num_orientations: int) -> np.ndarray:
    """(K,) float64 filter angles θ_k = kπ/K, radians."""
    return np.arange(num_orientations, dtype=np.float64) * (np.pi / num_orientations)


def gabor_kernel(
    theta: float,
    sigma_u: float = 1.8,
    sigma_v: float = 2.4,
    wavelength: float = 4.0,
    size: int = 17,
) -> np.ndarray:
    """Zero-DC even (cosine) Gabor kernel, (size, size) float32, rows = v, columns = u.

    The cosine oscillates along (cos θ, sin θ) in (u, v), so the kernel responds to stripes
    running perpendicular to θ (§6.2). The kernel is point-symmetric, so correlation and
    convolution with it are the same.
    """
    half = size // 2
    v, u = np.mgrid[-half : half + 1, -half : half + 1].astype(np.float64)
    c, s = np.cos(theta), np.sin(theta)
    xt = u * c + v * s
    yt = -u * s + v * c
    k = np.exp(-(xt**2) / (2 * sigma_u**2) - yt**2 / (2 * sigma_v**2)) * np.cos(
        2 * np.pi * xt / wavelength
    )
    k -= k.mean()
    return k.astype(np.float32)


class _SpectralBank:
    """Filters one image with K oriented filters via one forward and K inverse real FFTs.

    The image is reflect-padded (like cv2.BORDER_REFLECT_101) by ``pad`` pixels and the FFT
    size rounded up to a fast length, so the circular convolution equals the linear one on the
    image area. Filter spectra are real (point-symmetric kernels), stored as float32.
    """

    def __init__(self, shape: tuple[int, int], pad: int):
        self.shape = shape
        self.pad = pad
        h, w = shape
        self.fft_shape = (
            sfft.next_fast_len(h + 2 * pad, real=True),
            sfft.next_fast_len(w + 2 * pad, real=True),
        )
        self._dft_basis: dict[int, tuple[np.ndarray, ...]] = {}

    def transform(self, image: np.ndarray) -> np.ndarray:
        p = self.pad
        padded = cv2.copyMakeBorder(image, p, p, p, p, cv2.BORDER_REFLECT_101)
        spec = sfft.rfft2(padded, s=self.fft_shape, workers=_WORKERS)
        return spec.astype(np.complex64, copy=False)

    def _basis(self, half: int) -> tuple[np.ndarray, ...]:
        """cos/sin DFT matrices for taps -half..half on both FFT axes (cached)."""
        if half not in self._dft_basis:
            taps = np.arange(-half, half + 1, dtype=np.float64)
            hf, wf = self.fft_shape
            av = 2 * np.pi * np.outer(np.arange(hf), taps) / hf
            au = 2 * np.pi * np.outer(np.arange(wf // 2 + 1), taps) / wf
            self._dft_basis[half] = tuple(
                m.astype(np.float32) for m in (np.cos(av), np.sin(av), np.cos(au), np.sin(au))
            )
        return self._dft_basis[half]

    def kernel_spectrum(self, kernel: np.ndarray) -> np.ndarray:
        """Real spectrum, (Hf, Wf//2+1) float32, of a centred point-symmetric odd-sized kernel.

        Computed as Re(E_v k E_uᵀ) = C_v k C_uᵀ − S_v k S_uᵀ with small DFT matrices, which is
        cheaper than an FFT of the zero-padded kernel.
        """
        cv_, sv, cu, su = self._basis(kernel.shape[0] // 2)
        k = kernel.astype(np.float32)
        return (cv_ @ k) @ cu.T - (sv @ k) @ su.T

    def dog_spectrum(self, theta: float, sigma_h: float, sigma_l: float, sigma_y: float):
        """HairSketch DoG line filter for strands along θ, (Hf, Wf//2+1) float32 (§6.2)."""
        fv = sfft.fftfreq(self.fft_shape[0]).astype(np.float32)[:, None]
        fu = sfft.rfftfreq(self.fft_shape[1]).astype(np.float32)[None, :]
        c, s = np.float32(np.cos(theta)), np.float32(np.sin(theta))
        along = fu * c + fv * s
        across = -fu * s + fv * c
        k = np.float32(-2 * np.pi**2)
        a2 = np.float32(sigma_y**2) * along * along
        c2 = across * across
        return np.exp(k * (np.float32(sigma_h**2) * c2 + a2)) - np.exp(
            k * (np.float32(sigma_l**2) * c2 + a2)
        )

    def apply(self, image_spec: np.ndarray, filter_spec: np.ndarray) -> np.ndarray:
        """(H, W) float32 view of the filtered image."""
        full = sfft.irfft2(image_spec * filter_spec, s=self.fft_shape, workers=_WORKERS)
        p = self.pad
        h, w = self.shape
        return full[p : p + h, p : p + w]


@dataclass
class _PassResult:
    filter_theta: np.ndarray  # (H, W) float32, refined angle of the best filter, radians
    weight: np.ndarray  # (H, W) float32, unnormalised Paris variance confidence w
    peak: np.ndarray  # (H, W) float32, maximum response F_max


def _bank_pass(
    image: np.ndarray,
    bank: _SpectralBank,
    filter_specs,
    num_orientations: int,
    rectify: str,
) -> _PassResult:
    """One sweep over the K orientations: arg-max, sub-bin refinement, variance confidence.

    Streams over k and keeps only per-pixel accumulators (never a (K, H, W) stack). Masked
    updates use cv2.compare/cv2.copyTo, which are ~10x faster than numpy boolean indexing.
    """
    k_total = num_orientations
    angles = filter_angles(k_total)
    img_spec = bank.transform(image)
    shape = image.shape
    f_max = np.full(shape, -np.inf, dtype=np.float32)
    arg = np.zeros(shape, dtype=np.float32)  # best bin index, stored as float for cv2
    left = np.zeros(shape, dtype=np.float32)  # response at bin arg - 1
    right = np.zeros(shape, dtype=np.float32)  # response at bin arg + 1
    # Moments for the streaming-exact variance: Σr, Σr cos2θ, Σr sin2θ, Σr², Σr² cos2θ, Σr² sin2θ
    s0, sc, ss, q0, qc, qs = (np.zeros(shape, dtype=np.float32) for _ in range(6))
    r2 = np.empty(shape, dtype=np.float32)
    bin_value = np.empty(shape, dtype=np.float32)
    buffers = [np.empty(shape, dtype=np.float32) for _ in range(3)]  # first, and two alternating
    first = buffers[0]
    prev = None
    for k in range(k_total):
        r = first if k == 0 else buffers[1 + k % 2]
        filtered = bank.apply(img_spec, filter_specs(k))
        if rectify == "abs":
            np.abs(filtered, out=r)
        else:
            np.maximum(filtered, 0.0, out=r)
        c2, s2 = float(np.cos(2 * angles[k])), float(np.sin(2 * angles[k]))
        cv2.accumulate(r, s0)
        cv2.scaleAdd(r, c2, sc, dst=sc)
        cv2.scaleAdd(r, s2, ss, dst=ss)
        np.multiply(r, r, out=r2)
        cv2.accumulate(r2, q0)
        cv2.scaleAdd(r2, c2, qc, dst=qc)
        cv2.scaleAdd(r2, s2, qs, dst=qs)
        if k > 0:
            cv2.copyTo(r, cv2.compare(arg, float(k - 1), cv2.CMP_EQ), right)
        better = cv2.compare(r, f_max, cv2.CMP_GT)
        np.maximum(f_max, r, out=f_max)
        bin_value.fill(k)
        cv2.copyTo(bin_value, better, arg)
        if prev is not None:
            cv2.copyTo(prev, better, left)
        prev = r
    # Circular neighbours of the first and last bins.
    cv2.copyTo(first, cv2.compare(arg, float(k_total - 1), cv2.CMP_EQ), right)
    cv2.copyTo(prev, cv2.compare(arg, 0.0, cv2.CMP_EQ), left)

    denom = left - 2.0 * f_max + right
    with np.errstate(divide="ignore", invalid="ignore"):
        delta = np.where(denom < 0, 0.5 * (left - right) / denom, 0.0)
    delta = np.clip(delta, -0.5, 0.5).astype(np.float32)
    a = (arg + delta) * np.float32(np.pi / k_total)

    # w² = (Q0 − 2fS0 + Kf²) − (Qc − 2fSc) cos2a − (Qs − 2fSs) sin2a   (§6.3)
    f = f_max
    w2 = q0 - 2.0 * f * s0 + np.float32(k_total) * f * f
    w2 -= (qc - 2.0 * f * sc) * np.cos(2.0 * a)
    w2 -= (qs - 2.0 * f * ss) * np.sin(2.0 * a)
    np.maximum(w2, 0.0, out=w2)
    return _PassResult(filter_theta=a, weight=np.sqrt(w2), peak=f_max)


def _spectrum_source(make, bank: _SpectralBank, num_orientations: int, passes: int):
    """k -> filter spectrum; memoised across passes when the K spectra fit the cache budget."""
    hf, wf = bank.fft_shape
    nbytes = num_orientations * hf * (wf // 2 + 1) * 4
    if passes == 1 or nbytes > _SPECTRUM_CACHE_BYTES:
        return make
    cache: dict[int, np.ndarray] = {}

    def cached(k: int) -> np.ndarray:
        if k not in cache:
            cache[k] = make(k)
        return cache[k]

    return cached


def _normalise(weight: np.ndarray, mask: np.ndarray, percentile: float, floor: float) -> np.ndarray:
    """Divide by the given percentile of ``weight`` inside ``mask``, clamp to [0, 1], 0 outside.

    A percentile at or below ``floor`` (the FFT round-off level of the pass input) means there is
    no oriented structure at all, and the confidence is 0 everywhere.
    """
    inside = weight[mask]
    scale = float(np.percentile(inside, percentile)) if inside.size else 0.0
    if not np.isfinite(scale) or scale <= floor:
        return np.zeros_like(weight, dtype=np.float32)
    conf = np.clip(weight / np.float32(scale), 0.0, 1.0).astype(np.float32)
    conf[~mask] = 0.0
    return conf


# ----------------------------------------------------------------------------------------------
# Double-angle field, diffusion, sampling
# ----------------------------------------------------------------------------------------------


def double_angle(theta: np.ndarray, conf: np.ndarray) -> np.ndarray:
    """Double-angle field D = conf·(cos 2θ, sin 2θ).

    Parameters
    ----------
    theta : (H, W) float, radians (any π-periodic representative).
    conf : (H, W) float in [0, 1].

    Returns
    -------
    (H, W, 2) float32. θ and θ + π map to the same vector, so D can be averaged/interpolated.
    """
    t2 = 2.0 * np.asarray(theta, dtype=np.float32)
    c = np.asarray(conf, dtype=np.float32)
    return np.stack([c * np.cos(t2), c * np.sin(t2)], axis=-1).astype(np.float32)


def from_double_angle(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert :func:`double_angle`: (..., 2) → θ in [0, π) and conf = ‖D‖ (float32 each)."""
    d = np.asarray(d, dtype=np.float32)
    theta = (0.5 * np.arctan2(d[..., 1], d[..., 0])).astype(np.float32)
    theta = np.mod(theta, np.float32(np.pi))
    theta[theta >= np.float32(np.pi)] = 0.0  # float32 rounding of mod at exactly π
    conf = np.hypot(d[..., 0], d[..., 1]).astype(np.float32)
    return theta, conf


def diffuse_low_confidence(
    theta: np.ndarray,
    conf: np.ndarray,
    mask: np.ndarray,
    iterations: int = 20,
    sigma: float = 2.0,
    keep_above: float = 0.5,
) -> tuple[np.ndarray, np.ndarray]:
    """Smooth low-confidence pixels of the double-angle field inside the mask (§6.4).

    Each iteration blurs D with a Gaussian (σ in px) by normalised convolution inside the mask,
    then resets pixels with conf > ``keep_above`` to their original D.

    Returns
    -------
    theta : (H, W) float32 in [0, π); conf : (H, W) float32 in [0, 1], 0 outside the mask.
    """
    d0 = double_angle(theta, conf)
    m = mask.astype(np.float32)
    d0 *= m[..., None]
    keep = ((conf > keep_above) & mask).astype(np.uint8)
    ksize = (0, 0)
    weight = cv2.GaussianBlur(m, ksize, sigma, borderType=cv2.BORDER_CONSTANT)
    inv_w = np.where(weight > 1e-6, 1.0 / np.maximum(weight, 1e-6), 0.0).astype(np.float32)
    scale = np.ascontiguousarray((inv_w * m)[..., None])
    d = d0.copy()
    for _ in range(iterations):
        d = cv2.GaussianBlur(d, ksize, sigma, borderType=cv2.BORDER_CONSTANT)
        d *= scale
        cv2.copyTo(d0, keep, d)
    out_theta, out_conf = from_double_angle(d)
    np.clip(out_conf, 0.0, 1.0, out=out_conf)
    out_conf[~mask] = 0.0
    return out_theta, out_conf


def _check_sampling(name: str, dmap: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, ...]:
    """(dmap, uv) as the samplers need them: C-contiguous float32 (H, W, 2) and (N, 2)."""
    dmap = np.ascontiguousarray(dmap, dtype=np.float32)
    if dmap.ndim != 3 or dmap.shape[2] != 2:
        raise ValueError(f"{name}: dmap must be (H, W, 2), got {dmap.shape}")
    uv = np.ascontiguousarray(uv, dtype=np.float32)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"{name}: uv must be (N, 2), got {uv.shape}")
    return dmap, uv


def interpolate_double_angle(dmap: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """D bilinearly interpolated at pixel positions, exactly as cv2.remap gives it (§6.5).

    ``cv2.remap(dmap, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
    borderValue=0)`` of a 2-channel float32 map rounds each coordinate to 1/32 px (half to
    even) and weighs the four neighbours with float32 tabulated weights, neighbours outside
    the image counting as 0 (so samples blend toward 0 within 1 px of the border and are 0
    beyond; NaN positions give 0). This compiled gather does the same point by point (no
    query grid, no limit on the number of points) and is the one interpolation behind
    :func:`sample_orientation`, :func:`sample_directions` and
    :func:`sample_segment_directions`.

    Parameters
    ----------
    dmap : (H, W, 2) float, D = conf·(cos 2θ, sin 2θ); uv : (N, 2) float, px.

    Returns
    -------
    (N, 2) float32.
    """
    dmap, uv = _check_sampling("interpolate_double_angle", dmap, uv)
    out = np.empty(uv.shape, np.float32)
    _interpolate(dmap, uv, out)
    return out


def sample_orientation(dmap: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinearly sample a double-angle map at pixel positions (§6.5), as an angle.

    Parameters
    ----------
    dmap : (H, W, 2) float, D = conf·(cos 2θ, sin 2θ) (see :func:`double_angle`).
    uv : (N, 2) float, pixel coordinates (u right, v down, centres at integers).

    Returns
    -------
    theta : (N,) float32 in [0, π), atan2(D_v, D_u)/2 as :func:`from_double_angle` gives it
    (also where D = 0: 0, or π/2 for D = (−0, ±0)); conf : (N,) float32 = ‖D‖ at the sample.
    D is :func:`interpolate_double_angle`'s (cv2.remap's bilinear lookup: sub-pixel offsets
    quantised to 1/32 px, samples outside the image blend toward 0, conf → 0).
    :func:`sample_directions` gives the unit direction instead of θ.
    """
    dmap, uv = _check_sampling("sample_orientation", dmap, uv)
    theta = np.empty(uv.shape[0], np.float32)
    conf = np.empty(uv.shape[0], np.float32)
    _sample_angles(dmap, uv, theta, conf)
    return theta, conf


def sample_directions(dmap: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinearly sample a double-angle map at pixel positions (§6.5), as unit directions.

    The lookup of :func:`sample_orientation` (one interpolation, two outputs) without any
    angle: D interpolated at uv gives c = ‖D‖ and the half angle m̂ = (cos θ, sin θ) as
    (D_v, c − D_u) = 2c sin θ (cos θ, sin θ) over its norm (computed in float64 from float32
    D: < 1e-7 rad off; θ ∈ [0, π), so sin θ >= 0).

    Parameters
    ----------
    dmap : (H, W, 2) float, D = conf·(cos 2θ, sin 2θ) (see :func:`double_angle`).
    uv : (N, 2) float, pixel coordinates (u right, v down, centres at integers).

    Returns
    -------
    m : (N, 2) float32 unit vectors (cos θ, sin θ) of :func:`sample_orientation`'s θ (also
    where D = 0: θ = atan2(±0, ±0)/2); conf : (N,) float32 = ‖D‖, :func:`sample_orientation`'s.
    """
    dmap, uv = _check_sampling("sample_directions", dmap, uv)
    m = np.empty(uv.shape, np.float32)
    conf = np.empty(uv.shape[0], np.float32)
    _sample_directions(dmap, uv, m, conf)
    return m, conf


def sample_segment_directions(
    dmap: np.ndarray, points: np.ndarray, m: np.ndarray, conf: np.ndarray, start: int = 0
) -> None:
    """:func:`sample_directions` at the segment midpoints of many polylines, into buffers.

    The map lookup of Deform2D's iterations (§7.3): the midpoints are not stored, the
    buffers are the caller's (reused, and small enough for a range of polylines to stay in
    cache for the caller's next pass), and the kernel releases the GIL (threads may sample
    disjoint ranges at once).

    Parameters
    ----------
    dmap : (H, W, 2) float32, C-contiguous, D = conf·(cos 2θ, sin 2θ).
    points : (n, S, 2) float, C-contiguous, px: sample i of polyline j is ``points[i, j]``
        (n >= 2).
    m : (2, n − 1, K) float32, C-contiguous, out: for polyline ``start + k``, (m[0, i, k],
        m[1, i, k]) is :func:`sample_directions`'s m̂ at the midpoint of its segment i,
        float32(points[i] + (points[i + 1] − points[i]) / 2).
    conf : (n − 1, K) float32, C-contiguous, out: ‖D‖ there.
    start : the first of the K polylines sampled (start + K <= S).
    """
    n, s = points.shape[:2]
    k = conf.shape[-1]
    if (dmap.dtype != np.float32 or dmap.ndim != 3 or dmap.shape[2] != 2
            or not dmap.flags.c_contiguous):
        raise ValueError("sample_segment_directions: dmap must be C-contiguous float32 "
                         f"(H, W, 2), got {dmap.dtype} {dmap.shape}")
    if points.ndim != 3 or points.shape[2] != 2 or n < 2 or not points.flags.c_contiguous:
        raise ValueError("sample_segment_directions: points must be C-contiguous "
                         f"(n >= 2, S, 2), got {points.shape}")
    if m.shape != (2, n - 1, k) or conf.shape != (n - 1, k) or not 0 <= start <= s - k:
        raise ValueError(f"sample_segment_directions: m and conf must be (2, {n - 1}, K) and "
                         f"({n - 1}, K) with {start} + K <= {s}, got {m.shape} and "
                         f"{conf.shape}")
    _segment_directions(dmap, points, m, conf, start)


_TAB = np.float32(32.0)  # cv2's INTER_TAB_SIZE: sub-pixel positions per pixel
_INV_TAB = np.float32(1.0 / 32.0)
_FAR = np.float32(2.0**30)  # |32 u| beyond this is far outside any image (and fits int64)
_ROW = 256  # points per pass of the compiled samplers: gather a row, then convert it


@njit(cache=True, nogil=True, inline="always")
def _lookup(dmap, u, v):  # pragma: no cover - compiled
    """(D_u, D_v) float32 of ``dmap`` (H, W, 2) float32 at float32 (u, v), as cv2.remap."""
    fu, fv = np.rint(u * _TAB), np.rint(v * _TAB)
    if not (abs(fu) < _FAR and abs(fv) < _FAR):  # also NaN
        return np.float32(0.0), np.float32(0.0)
    iu, iv = np.int64(fu), np.int64(fv)
    x, y = iu >> 5, iv >> 5
    h, w = dmap.shape[0], dmap.shape[1]
    if x >= w or y >= h or x < -1 or y < -1:
        return np.float32(0.0), np.float32(0.0)
    ax, ay = np.float32(iu & 31) * _INV_TAB, np.float32(iv & 31) * _INV_TAB
    bx, by = np.float32(1.0) - ax, np.float32(1.0) - ay
    w00, w01, w10, w11 = by * bx, by * ax, ay * bx, ay * ax
    if 0 <= x < w - 1 and 0 <= y < h - 1:
        du = ((dmap[y, x, 0] * w00 + dmap[y, x + 1, 0] * w01) + dmap[y + 1, x, 0] * w10
              ) + dmap[y + 1, x + 1, 0] * w11
        dv = ((dmap[y, x, 1] * w00 + dmap[y, x + 1, 1] * w01) + dmap[y + 1, x, 1] * w10
              ) + dmap[y + 1, x + 1, 1] * w11
        return du, dv
    return _lookup_border(dmap, x, y, (w00, w01, w10, w11))


@njit(cache=True, nogil=True)
def _lookup_border(dmap, x, y, weights):  # pragma: no cover - compiled
    """:func:`_lookup` for a 2×2 neighbourhood that leaves the image (outside counts 0)."""
    h, w = dmap.shape[0], dmap.shape[1]
    du, dv = np.float32(0.0), np.float32(0.0)
    for k in range(4):
        yy, xx = y + k // 2, x + k % 2
        if 0 <= xx < w and 0 <= yy < h:
            du += dmap[yy, xx, 0] * weights[k]
            dv += dmap[yy, xx, 1] * weights[k]
    return du, dv


@njit(cache=True, nogil=True, inline="always")
def _half_angle(du, dv):  # pragma: no cover - compiled
    """(cos θ, sin θ, c) of D = c (cos 2θ, sin 2θ) with θ ∈ [0, π), without an angle.

    (D_v, c − D_u) = 2c sin θ (cos θ, sin θ) with sin θ >= 0, so m̂ is that vector over its
    norm. In float64 from float32 D the cancellation in c − D_u costs < 1e-7 rad. Where the
    vector vanishes (θ = 0 exactly, or D = 0) m̂ is that of atan2's θ: (0, 1) for
    D = (−0, ±0) (atan2(±0, −0) = ±π), else (1, 0). Two square roots, one division, selects
    and no branch."""
    u, v = np.float64(du), np.float64(dv)
    c = np.sqrt(u * u + v * v)
    w = c - u
    n2 = v * v + w * w
    r = 1.0 / np.sqrt(max(n2, 1e-300))
    flat = 0.0 if math.copysign(1.0, u) < 0.0 else 1.0
    cs = v * r if n2 > 0.0 else flat
    sn = w * r if n2 > 0.0 else 1.0 - flat
    return cs, sn, c


@njit(cache=True, nogil=True)
def _interpolate(dmap, uv, out):  # pragma: no cover - compiled
    for k in range(uv.shape[0]):
        out[k, 0], out[k, 1] = _lookup(dmap, uv[k, 0], uv[k, 1])


@njit(cache=True, nogil=True)
def _sample_angles(dmap, uv, theta, conf):  # pragma: no cover - compiled
    """θ = atan2(D_v, D_u)/2 in [0, π) and ‖D‖ (float32, as :func:`from_double_angle`); a
    row of gathers (D_v kept in ``theta``), then the row's angles."""
    pi = np.float32(np.pi)
    for k0 in range(0, uv.shape[0], _ROW):
        k1 = min(uv.shape[0], k0 + _ROW)
        for k in range(k0, k1):
            conf[k], theta[k] = _lookup(dmap, uv[k, 0], uv[k, 1])
        for k in range(k0, k1):
            du, dv = conf[k], theta[k]
            t = np.float32(0.5) * np.arctan2(dv, du)
            if t < 0.0:
                t += pi
            theta[k] = t if t < pi else np.float32(0.0)
            conf[k] = np.sqrt(np.float64(du) * du + np.float64(dv) * dv)


@njit(cache=True, nogil=True)
def _sample_directions(dmap, uv, m, conf):  # pragma: no cover - compiled
    """A row of gathers into ``m``, then the row's half angles in place (the gathers wait
    on memory, the square roots on the divider: apart, each loop keeps more in flight)."""
    for k0 in range(0, uv.shape[0], _ROW):
        k1 = min(uv.shape[0], k0 + _ROW)
        for k in range(k0, k1):
            m[k, 0], m[k, 1] = _lookup(dmap, uv[k, 0], uv[k, 1])
        for k in range(k0, k1):
            m[k, 0], m[k, 1], conf[k] = _half_angle(m[k, 0], m[k, 1])


@njit(cache=True, nogil=True)
def _segment_directions(dmap, p, m, conf, j0):  # pragma: no cover - compiled
    """:func:`sample_segment_directions`, one segment index at a time: the row's gathers
    into a buffer, then its half angles (a loop the compiler vectorises)."""
    k = conf.shape[1]
    du, dv = np.empty(k, np.float32), np.empty(k, np.float32)
    for i in range(p.shape[0] - 1):
        for j in range(k):
            a, b = p[i, j0 + j], p[i + 1, j0 + j]
            du[j], dv[j] = _lookup(dmap, np.float32(a[0] + 0.5 * (b[0] - a[0])),
                                   np.float32(a[1] + 0.5 * (b[1] - a[1])))
        cs, sn, c = m[0, i], m[1, i], conf[i]
        for j in range(k):
            cs[j], sn[j], c[j] = _half_angle(du[j], dv[j])


def orientation_to_rgb(theta: np.ndarray, conf: np.ndarray) -> np.ndarray:
    """Visualisation: hue = orientation (a full hue turn over [0, π)), value = confidence.

    Returns
    -------
    (H, W, 3) uint8 RGB.
    """
    hue = np.mod(np.asarray(theta, dtype=np.float64), np.pi) * (180.0 / np.pi)
    hsv = np.empty(np.shape(theta) + (3,), dtype=np.uint8)
    hsv[..., 0] = np.clip(np.round(hue), 0, 179.0).astype(np.uint8) % 180
    hsv[..., 1] = 255
    hsv[..., 2] = np.round(np.clip(np.asarray(conf, dtype=np.float64), 0.0, 1.0) * 255.0)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)


# ----------------------------------------------------------------------------------------------
# Public entry point
# ----------------------------------------------------------------------------------------------


def _check_inputs(gray: np.ndarray, mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.shape[0] < 2 or gray.shape[1] < 2:
        raise ValueError(f"orientation_map: gray must be a 2D image, got shape {gray.shape}")
    gray = np.ascontiguousarray(gray, dtype=np.float32)
    if not np.isfinite(gray).all():
        raise ValueError("orientation_map: gray contains NaN or infinite values")
    if mask is None:
        mask = np.ones(gray.shape, dtype=bool)
    else:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != gray.shape:
            raise ValueError(
                f"orientation_map: mask shape {mask.shape} differs from image shape {gray.shape}"
            )
    return gray, mask


def _check_settings(num_orientations: int, rectify: str, passes: int) -> None:
    if num_orientations < 3:
        raise ValueError(f"orientation_map: num_orientations must be >= 3, got {num_orientations}")
    if rectify not in ("positive", "abs"):
        raise ValueError(f"orientation_map: rectify must be 'positive' or 'abs', got {rectify!r}")
    if passes < 1:
        raise ValueError(f"orientation_map: passes must be >= 1, got {passes}")


def _gabor_bank(shape, angles, sigma_u, sigma_v, wavelength, kernel_size):
    """The even-Gabor filter bank: (bank, spectrum of filter k, angle offset to the strand)."""
    if kernel_size < 3 or kernel_size % 2 == 0:
        raise ValueError(f"orientation_map: kernel_size must be odd >= 3, got {kernel_size}")
    bank = _SpectralBank(shape, pad=kernel_size // 2)

    def make_spectrum(k: int) -> np.ndarray:
        kern = gabor_kernel(angles[k], sigma_u, sigma_v, wavelength, kernel_size)
        return bank.kernel_spectrum(kern)

    return bank, make_spectrum, np.float32(np.pi / 2)  # Gabor responds across the strand


def _dog_bank(shape, angles, dog_sigmas):
    """The HairSketch DoG bank: (bank, spectrum of filter k, angle offset 0)."""
    sigma_h, sigma_l, sigma_y = dog_sigmas
    bank = _SpectralBank(shape, pad=int(np.ceil(3 * max(sigma_l, sigma_y))))

    def make_spectrum(k: int) -> np.ndarray:
        return bank.dog_spectrum(angles[k], sigma_h, sigma_l, sigma_y)

    return bank, make_spectrum, np.float32(0.0)


def orientation_map(
    gray: np.ndarray,
    mask: np.ndarray | None = None,
    num_orientations: int = 32,
    method: str = "gabor",
    sigma_u: float = 1.8,
    sigma_v: float = 2.4,
    wavelength: float = 4.0,
    kernel_size: int = 17,
    passes: int = 3,
    diffusion_iterations: int = 20,
    diffusion_sigma: float = 2.0,
    diffusion_keep: float = 0.5,
    percentile: float = 99.0,
    dog_sigmas: tuple[float, float, float] = (0.5, 1.0, 4.0),
    rectify: str = "positive",
) -> OrientationMap:
    """Dense hair orientation map of a grayscale photo (§6.2–6.4).

    Parameters
    ----------
    gray : (H, W) float32 in [0, 1], luma; strands ideally 1–3 px wide.
    mask : (H, W) bool hair mask, or None for the whole image. Outside it, confidence is 0.
    num_orientations : K, filter angles θ_k = kπ/K.
    method : "gabor" (even Gabor, σ_u, σ_v, λ in px, kernel_size² taps) or "dog" (HairSketch
        difference of anisotropic Gaussians, ``dog_sigmas`` = (σ_h, σ_l, σ_along) in px).
    passes : total filter sweeps; passes after the first re-filter the confidence map.
    diffusion_iterations, diffusion_sigma, diffusion_keep : final low-confidence smoothing
        (iterations, Gaussian σ in px, confidence above which pixels are kept).
    percentile : confidence is normalised by this percentile of w inside the mask.
    rectify : "positive" (F_k = max(G_k * I, 0), as in Chai's HairImage.cpp and HairSketch) or
        "abs" (F_k = |G_k * I|). With "abs" a bright and a dark strand both give ridges, so the
        confidence map has twice the strand frequency and the refinement passes, which
        re-filter that map, lose the orientation on regular strand patterns; use ``passes=1``
        with "abs".

    Returns
    -------
    OrientationMap with θ in [0, π) from +u toward +v and confidence in [0, 1].
    """
    gray, mask = _check_inputs(gray, mask)
    _check_settings(num_orientations, rectify, passes)
    angles = filter_angles(num_orientations)
    if method == "gabor":
        bank, make_spectrum, hair_offset = _gabor_bank(gray.shape, angles, sigma_u, sigma_v,
                                                       wavelength, kernel_size)
    elif method == "dog":
        bank, make_spectrum, hair_offset = _dog_bank(gray.shape, angles, dog_sigmas)
    else:
        raise ValueError(f"orientation_map: unknown method {method!r} (use 'gabor' or 'dog')")
    filter_specs = _spectrum_source(make_spectrum, bank, num_orientations, passes)

    image = gray
    conf = None
    result = None
    for _ in range(passes):
        result = _bank_pass(image, bank, filter_specs, num_orientations, rectify)
        floor = 1e-5 * np.sqrt(num_orientations) * float(np.abs(image).max())
        conf = _normalise(result.weight, mask, percentile, floor)
        peak = float(conf.max())
        image = conf / np.float32(peak) if peak > 0 else conf

    theta = np.mod(result.filter_theta + hair_offset, np.float32(np.pi)).astype(np.float32)
    theta[theta >= np.float32(np.pi)] = 0.0
    if diffusion_iterations > 0:
        theta, conf = diffuse_low_confidence(
            theta, conf, mask, diffusion_iterations, diffusion_sigma, diffusion_keep
        )
    theta[~mask] = 0.0
    return OrientationMap(theta=theta, confidence=conf, mask=mask)
