"""Structure editing: the cutting tool and random length variation (ALGORITHMS §5, after
Chai et al. 2013; the trimming rule is [inferred]).

* :func:`cut_to_mask` trims every strand where it leaves the (dilated) hair mask of the photo.
  All samples are projected at once; a sample is *allowed* inside the dilated mask, outside the
  image (a cropped photo), or, unless hidden strands are cut too, hidden behind the head. The
  cut index j* is the first j >= 1 starting a run of >= 2 not-allowed samples (found with an
  ``argmax`` over a run-start mask); the exact crossing on the segment (j*-1, j*) is found by a
  few vectorised bisection steps against the signed distance of the dilated mask, and cut
  strands are resampled back to n samples uniform in arc length.
* :func:`vary_lengths` shortens each strand by a random fraction of its length, optionally
  correlated between neighbouring roots, never below a minimum length.

Both keep the layout of ALGORITHMS §0.2: ``points (S, n, 3) float32 mm`` with root first and a
fixed n; strand i still starts at root i; untouched strands are returned bit-identical.
Measured: 10,000 x 100 strands against a 1024 x 1024 mask take about 0.4 s (cut, every
strand cut) and 0.2 s (length variation, with or without k-NN smoothing) on one core of a
loaded machine; about a quarter of the cut is the exact distance transform, the rest is
projecting 10^6 samples and resampling.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from hairgraph.errors import DataError
from hairgraph.hair.resample import arc_lengths

#: Signed distance used where the mask has no pixel of one kind (empty or full mask), px.
_FAR_PX = 1.0e6


class CutError(DataError):
    """Inputs of the cutting tool or the length variation are inconsistent."""


@dataclass(frozen=True)
class CutReport:
    """What :func:`cut_to_mask` did.

    Attributes
    ----------
    strands : valid input strands.
    cut : valid input strands shortened by the mask (those then dropped as too short
        included).
    dropped : valid input strands made invalid (``dropped_short + dropped_root``).
    dropped_short : strands cut shorter than the minimum length.
    dropped_root : strands whose visible root lies outside the dilated mask
        (only with ``remove_outside_roots``).
    mean_length_before_mm : mean arc length of the valid input strands (0 if none).
    mean_length_after_mm : mean arc length of the valid output strands (0 if none).
    """

    strands: int
    cut: int
    dropped: int
    dropped_short: int
    dropped_root: int
    mean_length_before_mm: float
    mean_length_after_mm: float


# --------------------------------------------------------------------------------------------
# Mask geometry
# --------------------------------------------------------------------------------------------


def mask_signed_distance(mask: np.ndarray) -> np.ndarray:
    """Signed distance (px) to the boundary of a binary mask, negative inside.

    The boundary lies half-way between a mask pixel centre and its non-mask neighbour, so a
    pixel belongs to the mask dilated by r px iff ``sd <= r`` there (exact Euclidean
    distances, ``cv2.DIST_MASK_PRECISE``).

    Parameters
    ----------
    mask : (H, W) bool.

    Returns
    -------
    (H, W) float32, px.
    """
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    if not m.any():
        return np.full(m.shape, _FAR_PX, np.float32)
    if m.all():
        return np.full(m.shape, -_FAR_PX, np.float32)
    d_out = cv2.distanceTransform(1 - m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d_in = cv2.distanceTransform(m, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return np.where(m > 0, 0.5 - d_in, d_out - 0.5).astype(np.float32)


def _bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Sample ``img (H, W)`` at ``uv (..., 2)`` px (pixel centres at integers), clamped."""
    h, w = img.shape
    u = np.clip(uv[..., 0], 0.0, w - 1.0)
    v = np.clip(uv[..., 1], 0.0, h - 1.0)
    u0 = np.minimum(np.floor(u).astype(np.int64), max(w - 2, 0))
    v0 = np.minimum(np.floor(v).astype(np.int64), max(h - 2, 0))
    u1, v1 = np.minimum(u0 + 1, w - 1), np.minimum(v0 + 1, h - 1)
    fu, fv = u - u0, v - v0
    top = img[v0, u0] * (1 - fu) + img[v0, u1] * fu
    bot = img[v1, u0] * (1 - fu) + img[v1, u1] * fu
    return top * (1 - fv) + bot * fv


@dataclass(frozen=True)
class _Scorer:
    """Scores points: ``> 0`` not allowed (outside the dilated mask, visible, in the image)."""

    camera: object
    sd: np.ndarray  # (H, W) signed distance of the undilated mask, px
    tolerance: float
    occluder: np.ndarray | None
    hidden_allowed: bool
    eps: float

    def pixel_state(self, points: np.ndarray):
        """``(uv, inside image, hidden, flat nearest-pixel index)`` of ``points (..., 3)``."""
        uv, depth = self.camera.project(points)
        h, w = self.sd.shape
        with np.errstate(invalid="ignore"):
            iu, iv = np.rint(uv[..., 0]), np.rint(uv[..., 1])
            inside = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
        flat = np.where(inside, iv * w + iu, 0).astype(np.int64)
        hidden = np.zeros(inside.shape, bool)
        if self.occluder is not None:
            hidden = inside & (depth > self.occluder.reshape(-1)[flat] + self.eps)
        return uv, inside, hidden, flat

    def score(self, points: np.ndarray, exact: bool = True) -> np.ndarray:
        """(...,) float: distance (px) outside the dilated mask, or -1 where allowed anyway.
        ``exact`` interpolates the distance bilinearly, otherwise it is read at the nearest
        pixel (then ``<= 0`` is exactly membership of the pixel-dilated mask)."""
        uv, inside, hidden, flat = self.pixel_state(points)
        if exact:
            g = _bilinear(self.sd, np.where(inside[..., None], uv, 0.0))
        else:
            g = self.sd.reshape(-1)[flat]
        free = ~inside | (hidden if self.hidden_allowed else False)
        return np.where(free, -1.0, g - self.tolerance)


# --------------------------------------------------------------------------------------------
# Cutting
# --------------------------------------------------------------------------------------------


def first_cut_index(allowed: np.ndarray, min_run: int = 2) -> np.ndarray:
    """First j >= 1 starting a run of >= ``min_run`` consecutive not-allowed samples.

    Parameters
    ----------
    allowed : (S, n) bool.
    min_run : run length that triggers a cut (>= 1).

    Returns
    -------
    (S,) int64; n where a strand has no such run.
    """
    s, n = allowed.shape
    bad = ~allowed[:, 1:]  # column k is sample k + 1
    m = bad.shape[1] - min_run + 1
    if m <= 0:
        return np.full(s, n, np.int64)
    start = bad[:, :m].copy()
    for k in range(1, min_run):
        start &= bad[:, k : k + m]
    j = np.argmax(start, axis=1) + 1
    return np.where(start.any(axis=1), j, n).astype(np.int64)


def _bisect(scorer: _Scorer, a: np.ndarray, b: np.ndarray, steps: int) -> np.ndarray:
    """Last allowed point on segments a -> b (``a, b (C, 3)``) by bisection; returns (C, 3)."""
    lo = np.zeros(len(a))
    hi = np.ones(len(a))
    d = b.astype(np.float64) - a
    for _ in range(steps):
        t = 0.5 * (lo + hi)
        ok = scorer.score((a + t[:, None] * d).astype(a.dtype)) <= 0
        lo = np.where(ok, t, lo)
        hi = np.where(ok, hi, t)
    return (a + (0.5 * (lo + hi))[:, None] * d).astype(a.dtype)


def _truncate(points: np.ndarray, keep: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Keep samples ``< keep`` of each strand, end it at ``end`` and resample to n samples
    uniform in arc length (root and new tip exact).

    points : (C, n, 3); keep : (C,) int in [1, n]; end : (C, 3). Returns (C, n, 3) float32.
    Same result as :func:`~hairgraph.hair.resample.resample_fixed` of the truncated polyline,
    but the target-to-segment search is a per-row count (``bincount`` + ``cumsum``) rather
    than a global ``searchsorted``, which makes it several times faster.
    """
    c, n = points.shape[:2]
    tail = np.arange(n)[None, :] >= keep[:, None]
    p = np.where(tail[..., None], end[:, None, :], points).astype(np.float32)
    arc = arc_lengths(p)
    step = arc[:, -1] / (n - 1)
    pos = np.divide(arc, step[:, None], out=np.zeros_like(arc), where=step[:, None] > 0)
    # Sample j lies at or before target k iff k >= ceil(arc_j / step).
    first = np.minimum(np.ceil(pos - 1e-9), n).astype(np.int64)
    first[step <= 0] = n
    first[:, 0] = 0
    rows = np.arange(c)[:, None] * (n + 1)
    count = np.bincount((rows + first).ravel(), minlength=c * (n + 1))
    idx = np.clip(count.reshape(c, n + 1)[:, :n].cumsum(axis=1) - 1, 0, n - 2)
    flat = (np.arange(c)[:, None] * n + idx).ravel()
    a0 = pos.ravel().take(flat).reshape(c, n)
    a1 = pos.ravel().take(flat + 1).reshape(c, n)
    k = np.arange(n, dtype=np.float64)[None, :]
    t = np.clip(np.divide(k - a0, a1 - a0, out=np.zeros_like(a0), where=a1 > a0), 0.0, 1.0)
    t[:, -1] = np.where(step > 0, 1.0, 0.0)
    p0 = p.reshape(-1, 3).take(flat, axis=0)
    p1 = p.reshape(-1, 3).take(flat + 1, axis=0)
    out = p0 + t.reshape(-1, 1).astype(np.float32) * (p1 - p0)
    return out.reshape(c, n, 3)


def _check_inputs(points, valid, camera, mask):
    pts = np.asarray(points)
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[1] < 2:
        raise CutError(f"points must be (S, n >= 2, 3) mm, got shape {pts.shape}")
    val = np.asarray(valid, bool).reshape(-1)
    if val.shape != (pts.shape[0],):
        raise CutError(f"valid has {val.size} entries for {pts.shape[0]} strands")
    m = np.asarray(mask)
    if camera is not None and m.shape != (camera.height, camera.width):
        want = (camera.height, camera.width)
        raise CutError(f"mask shape {m.shape} != the camera's (height, width) {want}")
    return pts, val, m.astype(bool)


def cut_to_mask(
    points,
    valid,
    camera,
    mask,
    tolerance_px: float = 3.0,
    occluder_depth=None,
    cut_hidden: bool = False,
    remove_outside_roots: bool = False,
    *,
    min_length_mm: float = 2.0,
    hidden_eps_mm: float = 2.0,
    bisection_steps: int = 12,
    min_run: int = 2,
) -> tuple[np.ndarray, np.ndarray, CutReport]:
    """Trim strands to the hair mask of the photo (ALGORITHMS §5 "Cut").

    Parameters
    ----------
    points : (S, n, 3) float, mm, frame H, root first.
    valid : (S,) bool; invalid strands are passed through and not counted.
    camera : a :class:`~hairgraph.hair.camera.Camera` of the photo.
    mask : (H, W) bool hair mask, the camera's image size.
    tolerance_px : dilation radius of the mask, px.
    occluder_depth : (H, W) float mm head depth buffer
        (:func:`~hairgraph.hair.camera.head_depth_buffer`) or None.
    cut_hidden : if False, samples hidden behind the occluder (depth > buffer + eps) are
        allowed whatever the mask says; if True, hidden samples are cut like visible ones.
    remove_outside_roots : drop strands whose root lies in the image, outside the dilated
        mask and not hidden behind the occluder (it implies visible scalp).
    min_length_mm : strands cut shorter than this become invalid.
    hidden_eps_mm : depth tolerance of the hidden test (§2.4).
    bisection_steps : bisection steps on the crossing segment (error <= segment / 2**steps).
    min_run : consecutive not-allowed samples that trigger a cut.

    Returns
    -------
    points : (S, n, 3) float32; uncut strands bit-identical, cut ones resampled uniformly in
        arc length from their root to the crossing, dropped ones n copies of their root.
    valid : (S,) bool.
    report : :class:`CutReport`.
    """
    pts, val, m = _check_inputs(points, valid, camera, mask)
    occ = None if occluder_depth is None else np.asarray(occluder_depth, np.float32)
    if occ is not None and occ.shape != m.shape:
        raise CutError(f"occluder_depth shape {occ.shape} != the mask's {m.shape}")
    scorer = _Scorer(camera, mask_signed_distance(m), float(tolerance_px), occ,
                     not cut_hidden, float(hidden_eps_mm))
    out = np.array(pts, dtype=np.float32)
    n = out.shape[1]
    length0 = arc_lengths(out)[:, -1]
    idx = np.flatnonzero(val)
    j = first_cut_index(scorer.score(out[idx], exact=False) <= 0, min_run)
    cut = idx[j < n]
    jc = j[j < n]
    end = _bisect(scorer, out[cut, jc - 1], out[cut, jc], bisection_steps)
    out[cut] = _truncate(out[cut], jc, end)
    new_len = arc_lengths(out[cut])[:, -1] if cut.size else np.zeros(0)
    short = cut[new_len < min_length_mm]
    root_out = _outside_roots(scorer, out, idx) if remove_outside_roots else idx[:0]
    root_out = np.setdiff1d(root_out, short)
    val_out = val.copy()
    val_out[short] = False
    val_out[root_out] = False
    dropped = np.concatenate([short, root_out])
    out[dropped] = out[dropped, :1]
    report = _report(length0, val, out, val_out, cut, short, root_out)
    return out, val_out, report


def _outside_roots(scorer: _Scorer, points: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Indices (from ``idx``) of strands whose root is visible, in the image and outside the
    dilated mask."""
    roots = points[idx, 0]
    _, inside, hidden, flat = scorer.pixel_state(roots)
    return idx[inside & ~hidden & (scorer.sd.reshape(-1)[flat] > scorer.tolerance)]


def _report(length0, val, out, val_out, cut, short, root_out) -> CutReport:
    after = arc_lengths(out[val_out])[:, -1] if val_out.any() else np.zeros(0)
    before = length0[val]
    return CutReport(
        strands=int(val.sum()),
        cut=int(cut.size),
        dropped=int(short.size + root_out.size),
        dropped_short=int(short.size),
        dropped_root=int(root_out.size),
        mean_length_before_mm=float(before.mean()) if before.size else 0.0,
        mean_length_after_mm=float(after.mean()) if after.size else 0.0,
    )


# --------------------------------------------------------------------------------------------
# Random length variation
# --------------------------------------------------------------------------------------------


def smooth_over_roots(values: np.ndarray, roots: np.ndarray, k: int, steps: int = 3):
    """Jacobi smoothing of per-strand ``values (S,)`` over the k-NN graph of ``roots (S, 3)``:
    each step replaces a value by the mean over itself and its k nearest roots."""
    kk = min(int(k) + 1, len(roots))
    if kk < 2:
        return values.copy()
    _, nb = cKDTree(roots).query(roots, k=kk)
    v = values.copy()
    for _ in range(steps):
        v = v[nb].mean(axis=1)
    return v


def vary_lengths(
    points,
    valid,
    seed,
    max_fraction: float = 0.1,
    min_length_mm: float = 10.0,
    smooth_neighbours: int | None = None,
    *,
    smooth_steps: int = 3,
) -> np.ndarray:
    """Shorten each valid strand by a random fraction of its length (ALGORITHMS §5, [default]).

    Strand i loses ``rho_i ~ U(0, max_fraction)`` of its length, but never goes below
    ``min_length_mm`` (strands already shorter are left alone). With ``smooth_neighbours = k``
    the i.i.d. fractions are averaged over the k-NN graph of the valid roots
    (``smooth_steps`` Jacobi steps), which gives tapered ends per wisp.

    Parameters
    ----------
    points : (S, n, 3) float, mm, root first.
    valid : (S,) bool; invalid strands are returned unchanged.
    seed : anything :func:`numpy.random.default_rng` accepts (e.g. the example id).
    max_fraction : in [0, 1).
    min_length_mm : floor of the new lengths, mm.
    smooth_neighbours : k of the root k-NN graph, or None for independent fractions.

    Returns
    -------
    (S, n, 3) float32; shortened strands are resampled uniformly in arc length and keep their
    roots; unchanged strands are bit-identical.
    """
    pts, val, _ = _check_inputs(points, valid, None, np.zeros(0))
    if not 0.0 <= max_fraction < 1.0:
        raise CutError(f"max_fraction must be in [0, 1), got {max_fraction}")
    out = np.array(pts, dtype=np.float32)
    rho = np.random.default_rng(seed).uniform(0.0, max_fraction, size=len(out))
    idx = np.flatnonzero(val)
    if smooth_neighbours and idx.size:
        rho[idx] = smooth_over_roots(rho[idx], out[idx, 0].astype(np.float64),
                                     smooth_neighbours, smooth_steps)
    arc = arc_lengths(out[idx])
    length = arc[:, -1]
    target = np.maximum(length * (1.0 - rho[idx]), np.minimum(length, min_length_mm))
    sel = target < length
    idx, arc, target = idx[sel], arc[sel], target[sel]
    if idx.size == 0:
        return out
    p = out[idx]
    # Segment (k-1, k) holds the new tip: k = first sample with arc > target.
    k = np.clip(np.sum(arc <= target[:, None], axis=1), 1, out.shape[1] - 1)
    r = np.arange(idx.size)
    a0, a1 = arc[r, k - 1], arc[r, k]
    t = np.divide(target - a0, a1 - a0, out=np.zeros_like(target), where=a1 > a0)
    end = p[r, k - 1] + (t[:, None] * (p[r, k] - p[r, k - 1])).astype(np.float32)
    out[idx] = _truncate(p, k, end)
    return out
