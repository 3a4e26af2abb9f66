"""Photo-like rendering of hair strands with exact ground truth (ALGORITHMS §10.1).

:func:`render_hair_photo` draws strands (frame H, mm) through a photo camera
(:mod:`hairgraph.hair.camera`) with a numpy point-splat z-buffer:

1. Strands are projected and densified in the image (per-segment subdivision counts from the
   projected segment lengths, ``np.repeat``) to at most ``densify_px`` photo px per step.
2. The render runs at ``supersample`` x the photo resolution. Each sample lands on its nearest
   (fine) pixel and the nearest sample per pixel wins. This is the §10.1 ``np.lexsort`` on
   (depth, pixel) keeping the first entry per pixel, computed as a scatter-min
   (``np.minimum.at``) of packed ``int64`` keys ``quantised depth | segment | step``: the same
   winners, 50x faster than ``lexsort`` (0.06 s against 3.5 s for 8 M samples). Samples
   behind the head depth buffer (:func:`~hairgraph.hair.camera.head_depth_buffer`) are dropped
   first, so the head hides hair behind it while hair in front of the face is drawn.
3. Strand footprint: every sample also splats to the fine pixels within half of
   ``strand_width_px``, with a depth bias growing with the offset. Such a splat from pixel q
   to pixel p only matters through the nearest sample at q, so it is computed exactly as an
   image-space minimum over shifted copies of the centre z-buffer.
4. Kajiya–Kay shading of each visible sample with its 3D tangent, per-strand albedo and
   brightness jitter, ambient occlusion by depth layer, a Lambert-shaded head and a flat
   background; box-downsampled to the photo size, blurred and noised.

The ground truth (mask, orientation, direction, depth, strand id) comes from the centre
samples of the same z-buffer (no footprint): a sample falls in the photo pixel it rounds to, so
the nearest centre sample over a photo pixel's sub-pixels is exactly the §10.1 point-splat
z-buffer at photo resolution. Strands are thus ~1 px wide in the ground truth, whatever
``strand_width_px`` they are drawn with in the image.

Strand width and supersampling were chosen by the Gabor orientation error of
:func:`hairgraph.hair.orientation2d.orientation_map` against the ground truth (2,000 wavy
strands, 256 px, four views): 2x supersampling with a 1.2 px footprint gave 3.8-4.5 degrees,
1x with 1 px strands 4.0-5.8, 1x with 3 px strands 4.0-4.8; the per-strand brightness jitter
matters most (none: 6-21 degrees).

Conventions (§0.1): image arrays are indexed ``[v, u]`` (row = v down, column = u right),
pixel centres at integers; θ ∈ [0, π) is measured from +u toward +v, so the 2D unit direction
is ``(cos θ, sin θ)`` in (u, v). Colours are linear RGB in [0, 1], channel order R, G, B.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.ndimage import gaussian_filter1d

from hairgraph.hair.camera import Camera, PinholeCamera, WeakPerspectiveCamera, head_depth_buffer

#: Default light (camera frame, from the hair toward the light): upper left, near the camera.
_DEFAULT_LIGHT_CAMERA = np.array([-0.35, -0.55, -0.76])
_CHUNK_SAMPLES = 1 << 18  # densified samples per chunk (temporaries stay in cache)
_SENTINEL = np.iinfo(np.int64).max
_EDGE_SHADE = 0.8  # footprint (strand edge) pixels are darker, like a rounded strand
_CULL_RADIUS = 8  # fine px: window of the conservative per-segment head-occlusion test


@dataclass(frozen=True)
class RenderedPhoto:
    """A synthetic hair photo and its exact ground truth.

    Attributes
    ----------
    image : (H, W, 3) float32, linear RGB in [0, 1].
    mask : (H, W) bool, pixels where hair is the nearest surface, closed morphologically with
        a 3 px disk (§10.1). Pixels added by the closing take the ground truth of their
        nearest-depth 8-neighbour, so every field below is defined exactly where ``mask`` is.
    theta : (H, W) float32, radians in [0, π) from +u toward +v: the image tangent of the
        nearest hair point, mod π; 0 where ``mask`` is False.
    direction : (H, W, 2) float32, the directed (root -> tip) unit image tangent (du, dv);
        0 where ``mask`` is False.
    depth : (H, W) float32, mm, camera depth of the nearest hair point; inf where no hair.
    strand_id : (H, W) int32, index (into the input ``points``) of that strand; -1 where no hair.
    head_depth : (H, W) float32, mm, the head alone:
        :func:`~hairgraph.hair.camera.head_depth_buffer` at the photo resolution (whether or
        not hair covers the pixel); inf where there is no head.
    """

    image: np.ndarray
    mask: np.ndarray
    theta: np.ndarray
    direction: np.ndarray
    depth: np.ndarray
    strand_id: np.ndarray
    head_depth: np.ndarray


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------


def _check_strands(points, valid) -> tuple[np.ndarray, np.ndarray]:
    """``points`` as (S, n, 3) float32 and the usable-strand mask (S,) bool."""
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 3 or pts.shape[2] != 3 or pts.shape[1] < 2:
        raise ValueError(f"render_photo: points must be (S, n, 3) with n >= 2, got {pts.shape}")
    if valid is None:
        ok = np.ones(pts.shape[0], dtype=bool)
    else:
        ok = np.asarray(valid, dtype=bool).reshape(-1)
        if ok.shape != (pts.shape[0],):
            raise ValueError(f"render_photo: valid must be ({pts.shape[0]},), got {ok.shape}")
    return pts, ok & np.all(np.isfinite(pts), axis=(1, 2))


def _scaled_camera(camera: Camera, factor: int) -> Camera:
    """The same camera imaging onto a ``factor`` x finer pixel grid (same image extent).

    A photo pixel centre u maps to ``factor * (u + 0.5) - 0.5`` on the fine grid.
    """
    if factor == 1:
        return camera
    shift = 0.5 * (factor - 1)
    w, h = camera.width * factor, camera.height * factor
    if isinstance(camera, WeakPerspectiveCamera):
        s = camera.scale * factor
        return WeakPerspectiveCamera(
            camera.R, camera.t, s, camera.tu * factor + shift, camera.tv * factor + shift, w, h
        )
    if isinstance(camera, PinholeCamera):
        k = camera.K
        k[:2, :] *= factor
        k[:2, 2] += shift
        return PinholeCamera(k, camera.R, camera.t, w, h)
    raise ValueError(f"render_photo: supersampling needs a weak or pinhole camera, got {camera!r}")


def _unit(v: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (N, k) scaled to unit length (zero rows stay ~0)."""
    n2 = np.einsum("ij,ij->i", v, v)
    return v * (1.0 / np.sqrt(np.maximum(n2, 1e-24))).astype(v.dtype)[:, None]


def _vertex_tangents(a: np.ndarray) -> np.ndarray:
    """Unit tangents (S, n, k) float32 of polylines (S, n, k): central differences inside,
    one-sided at the ends."""
    d = np.empty(a.shape, dtype=np.float32)
    d[:, 1:-1] = a[:, 2:] - a[:, :-2]
    d[:, 0] = a[:, 1] - a[:, 0]
    d[:, -1] = a[:, -1] - a[:, -2]
    return _unit(d.reshape(-1, a.shape[2])).reshape(a.shape)


def _shift(a: np.ndarray, dy: int, dx: int, fill) -> np.ndarray:
    """``out[y, x] = a[y - dy, x - dx]`` (``fill`` where that is outside the image)."""
    h, w = a.shape
    out = np.full_like(a, fill)
    out[max(dy, 0) : h + min(dy, 0), max(dx, 0) : w + min(dx, 0)] = a[
        max(-dy, 0) : h + min(-dy, 0), max(-dx, 0) : w + min(-dx, 0)
    ]
    return out


# --------------------------------------------------------------------------------------------
# Point-splat z-buffer
# --------------------------------------------------------------------------------------------


@dataclass
class _Segments:
    """Densification plan of the segments that emit samples (compact, E entries)."""

    flat: np.ndarray  # (E,) int64 segment id s * (n - 1) + j over the drawn strands
    u0: np.ndarray  # (E,) float32 start u, fine px
    v0: np.ndarray
    du: np.ndarray  # (E,) float32 end - start
    dv: np.ndarray
    w0: np.ndarray  # (E,) float32 start depth (1/depth under pinhole), mm (1/mm)
    dw: np.ndarray
    divisions: np.ndarray  # (E,) int64 k: samples sit at f = i / k
    counts: np.ndarray  # (E,) int64 samples emitted: k, plus the end point on a strand's last


def _plan_segments(uv, z, zhead, head_eps, step, perspective) -> _Segments:
    """Per-segment subdivision counts from projected lengths (``step`` fine px per sample).

    Segments off the image, or certainly behind the head (their nearest depth is behind the
    farthest head depth in a window that contains all their samples), emit nothing.
    """
    height, width = zhead.shape
    a, b = uv[:, :-1], uv[:, 1:]
    za, zb = z[:, :-1], z[:, 1:]
    d = b - a
    length = np.hypot(d[..., 0], d[..., 1])
    with np.errstate(invalid="ignore"):
        good = np.isfinite(length) & np.isfinite(za) & np.isfinite(zb)
        if perspective:
            good &= (za > 0) & (zb > 0)
        m = 4.0  # px margin for the footprint
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        good &= (hi[..., 0] >= -m) & (lo[..., 0] <= width - 1 + m)
        good &= (hi[..., 1] >= -m) & (lo[..., 1] <= height - 1 + m)
    r = _CULL_RADIUS
    if np.isfinite(zhead).any():
        far = cv2.dilate(zhead, np.ones((2 * r + 1, 2 * r + 1), np.uint8))
        mid = np.rint(0.5 * (a + b))
        short = good & (0.5 * length + 1.0 <= r)
        iu = np.clip(np.where(short, mid[..., 0], 0), 0, width - 1).astype(np.intp)
        iv = np.clip(np.where(short, mid[..., 1], 0), 0, height - 1).astype(np.intp)
        good &= ~(short & (np.minimum(za, zb) > far[iv, iu] + head_eps))
    flat = np.flatnonzero(good)
    k = np.maximum(np.ceil(length.ravel()[flat] / step), 1).astype(np.int64)
    last = (flat % (uv.shape[1] - 1)) == uv.shape[1] - 2
    if perspective:
        w0, w1 = 1.0 / za.ravel()[flat], 1.0 / zb.ravel()[flat]
    else:
        w0, w1 = za.ravel()[flat], zb.ravel()[flat]
    f32 = np.float32
    return _Segments(
        flat=flat,
        u0=a[..., 0].ravel()[flat].astype(f32),
        v0=a[..., 1].ravel()[flat].astype(f32),
        du=d[..., 0].ravel()[flat].astype(f32),
        dv=d[..., 1].ravel()[flat].astype(f32),
        w0=w0.astype(f32),
        dw=(w1 - w0).astype(f32),
        divisions=k,
        counts=k + last,
    )


@dataclass
class _KeyLayout:
    """Bit layout of the packed z-buffer key: depth | segment | step (high to low)."""

    step_bits: int
    seg_bits: int
    depth_bits: int
    zmin: float
    qscale: float  # quantisation steps per mm

    @classmethod
    def make(cls, seg: _Segments, depth_range: tuple[float, float]) -> _KeyLayout:
        step_bits = max(1, int(seg.counts.max()).bit_length())
        seg_bits = max(1, int(seg.counts.size).bit_length())
        depth_bits = min(40, 63 - step_bits - seg_bits)
        if depth_bits < 16:
            raise ValueError("render_photo: too many segments or samples to pack z-buffer keys")
        zmin, zmax = depth_range
        qscale = ((1 << depth_bits) - 1) / max(zmax - zmin, 1e-6)
        return cls(step_bits, seg_bits, depth_bits, zmin, qscale)


def _splat_nearest(
    seg: _Segments, zhead: np.ndarray, head_eps: float, layout: _KeyLayout, perspective: bool
) -> np.ndarray:
    """Nearest visible sample per fine pixel: (H * W,) int64 packed keys (``_SENTINEL``: none).

    The minimum key is the nearest sample; ties go to the lower segment (nearer the root).
    Works in chunks of ``_CHUNK_SAMPLES`` samples, which keeps the temporaries in cache.
    """
    height, width = zhead.shape
    buf = np.full(width * height, _SENTINEL, dtype=np.int64)
    zflat = zhead.ravel()
    cum = np.cumsum(seg.counts)
    starts = cum - seg.counts
    inv_k = (1.0 / seg.divisions).astype(np.float32)
    seg_key = np.arange(seg.counts.size, dtype=np.int64) << layout.step_bits
    shift_depth = layout.step_bits + layout.seg_bits
    dmax = (1 << layout.depth_bits) - 1
    eps, zmin = np.float32(head_eps), np.float32(layout.zmin)
    e0, n_seg = 0, seg.counts.size
    while e0 < n_seg:
        e1 = int(np.searchsorted(cum, starts[e0] + _CHUNK_SAMPLES, side="right"))
        sl = slice(e0, min(max(e1, e0 + 1), n_seg))
        e0 = sl.stop
        c = seg.counts[sl]
        step = np.arange(int(cum[sl.stop - 1] - starts[sl.start]), dtype=np.int64)
        step -= np.repeat(starts[sl] - starts[sl.start], c)
        f = step.astype(np.float32)
        f *= np.repeat(inv_k[sl], c)
        u = np.repeat(seg.du[sl], c)
        u *= f
        u += np.repeat(seg.u0[sl], c) + np.float32(0.5)
        v = np.repeat(seg.dv[sl], c)
        v *= f
        v += np.repeat(seg.v0[sl], c) + np.float32(0.5)
        ok = (u >= 0) & (u < width) & (v >= 0) & (v < height)
        pix = v.astype(np.intp)
        pix *= width
        pix += u.astype(np.intp)
        pix[~ok] = 0
        depth = np.repeat(seg.dw[sl], c)
        depth *= f
        depth += np.repeat(seg.w0[sl], c)
        if perspective:
            np.reciprocal(depth, out=depth)
        ok &= depth <= zflat[pix] + eps
        idx = np.flatnonzero(ok)
        dq = (depth[idx] - zmin).astype(np.float64)
        dq *= layout.qscale
        key = dq.astype(np.int64)
        np.clip(key, 0, dmax, out=key)
        key <<= shift_depth
        key |= np.repeat(seg_key[sl], c)[idx]
        key |= step[idx]
        np.minimum.at(buf, pix[idx], key)
    return buf


@dataclass
class _Winners:
    """Visible samples (one per fine pixel of the centre z-buffer), compact arrays (N,)."""

    strand: np.ndarray  # int64 row into the drawn-strand arrays
    vertex: np.ndarray  # int64 segment start vertex j
    f: np.ndarray  # float32 image-space fraction along the segment
    depth: np.ndarray  # float32 mm


def _decode(buf: np.ndarray, seg: _Segments, layout: _KeyLayout, n: int, perspective: bool):
    """Winner pixel ids (N,) and their :class:`_Winners` from the packed z-buffer."""
    pix = np.flatnonzero(buf != _SENTINEL)
    key = buf[pix]
    step = key & ((1 << layout.step_bits) - 1)
    e = (key >> layout.step_bits) & ((1 << layout.seg_bits) - 1)
    f = step.astype(np.float32) / seg.divisions[e].astype(np.float32)
    w = seg.w0[e] + f * seg.dw[e]
    depth = (1.0 / w if perspective else w).astype(np.float32)
    strand, vertex = np.divmod(seg.flat[e], n - 1)
    return pix, _Winners(strand=strand, vertex=vertex, f=f, depth=depth)


def _footprint_offsets(radius: float) -> list[tuple[int, int, float]]:
    """Integer offsets (dy, dx, |d|) with 0 < |d| <= radius (fine px)."""
    r = int(np.floor(radius + 1e-6))
    out = []
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            d = float(np.hypot(dy, dx))
            if 0 < d <= radius + 1e-6:
                out.append((dy, dx, d))
    return out


def _apply_footprint(zc, rec, offsets, bias_mm_per_px):
    """Splat every pixel's nearest sample to its footprint offsets, with a depth bias.

    Returns the biased z-test depth (H, W) float32, the winning record (H, W) int32 (-1: none)
    and a bool image of the pixels won by a footprint (not a centre) splat.
    """
    zb = zc.copy()
    out = rec.copy()
    spread = np.zeros(zc.shape, dtype=bool)
    for dy, dx, d in offsets:
        cand = _shift(zc, dy, dx, np.inf)
        cand += np.float32(d * bias_mm_per_px)
        better = cand < zb
        zb[better] = cand[better]
        out[better] = _shift(rec, dy, dx, -1)[better]
        spread |= better
    return zb, out, spread


def _zbuffer(sub, uv, z, zhead, head_eps, step, perspective):
    """Centre z-buffer of the drawn strands: depth (H, W) float32 (inf: none), record
    (H, W) int32 into the returned :class:`_Winners` (-1: none)."""
    height, width = zhead.shape
    zc = np.full(height * width, np.inf, dtype=np.float32)
    rec = np.full(height * width, -1, dtype=np.int32)
    empty = _Winners(*(np.zeros(0, t) for t in (np.int64, np.int64, np.float32, np.float32)))
    if sub.shape[0] == 0:
        return zc.reshape(height, width), rec.reshape(height, width), empty
    seg = _plan_segments(uv, z, zhead, head_eps, step, perspective)
    if seg.counts.size == 0:
        return zc.reshape(height, width), rec.reshape(height, width), empty
    zfin = z[np.isfinite(z)]
    layout = _KeyLayout.make(seg, (float(zfin.min()), float(zfin.max())))
    buf = _splat_nearest(seg, zhead, head_eps, layout, perspective)
    pix, win = _decode(buf, seg, layout, sub.shape[1], perspective)
    zc[pix] = win.depth
    rec[pix] = np.arange(pix.size, dtype=np.int32)
    return zc.reshape(height, width), rec.reshape(height, width), win


# --------------------------------------------------------------------------------------------
# Shading
# --------------------------------------------------------------------------------------------


def _winner_geometry(sub, uv, win: _Winners):
    """3D position (N, 3), unit 3D tangent (N, 3) and unit image tangent (N, 2), float32, of
    each winner, interpolated along its segment."""
    n = sub.shape[1]
    i0 = win.strand * n + win.vertex
    f = win.f[:, None]
    flat = sub.reshape(-1, 3)
    p3 = flat[i0] + f * (flat[i0 + 1] - flat[i0])
    t3v = _vertex_tangents(sub).reshape(-1, 3)
    t3 = _unit(t3v[i0] + f * (t3v[i0 + 1] - t3v[i0]))
    t2v = _vertex_tangents(np.where(np.isfinite(uv), uv, 0.0)).reshape(-1, 2)
    t2 = _unit(t2v[i0] + f * (t2v[i0 + 1] - t2v[i0]))
    return p3, t3, t2


def _kajiya_kay(t, light, view, normal, albedo, brightness):
    """Linear RGB (N, 3) float32 of hair samples.

    Diffuse sqrt(1 - (t.l)^2); a white primary highlight sqrt(1 - (t1.h)^2)^60 and a weaker,
    wider, albedo-tinted secondary one, the tangent tilted along the approximate surface
    normal in opposite directions (Marschner-style R / TRT shifts). ``view`` is (3,) or (N, 3).
    """
    f32 = np.float32
    light = light.astype(f32)
    h = light + view.astype(f32)
    h = _unit(h[None] if h.ndim == 1 else h)
    tl = t @ light
    diffuse = np.sqrt(np.clip(1.0 - tl * tl, 0.0, 1.0))
    t1 = _unit(t - f32(0.08) * normal)
    t2 = _unit(t + f32(0.12) * normal)
    th1 = np.einsum("ij,ij->i", t1, np.broadcast_to(h, t1.shape))
    th2 = np.einsum("ij,ij->i", t2, np.broadcast_to(h, t2.shape))
    spec1 = np.clip(1.0 - th1 * th1, 0.0, 1.0) ** 30  # = sqrt(1 - (t.h)^2) ** 60
    spec2 = np.clip(1.0 - th2 * th2, 0.0, 1.0) ** 10
    rgb = albedo * (f32(0.15) + f32(0.85) * diffuse[:, None])
    rgb += f32(0.3) * spec1[:, None] + f32(0.6) * albedo * spec2[:, None]
    return (rgb * brightness[:, None]).astype(f32)


def _depth_layer_occlusion(z: np.ndarray, radius_px: int, falloff_mm: float) -> np.ndarray:
    """Ambient occlusion (H, W) float32 in (0, 1]: darker the deeper a visible sample lies
    below the local outer surface of the hair (its minimum depth within ``radius_px``)."""
    k = np.ones((2 * radius_px + 1, 2 * radius_px + 1), np.uint8)
    finite = np.isfinite(z)
    zz = np.where(finite, z, np.float32(3e38)).astype(np.float32)
    below = np.where(finite, zz - cv2.erode(zz, k), np.float32(0.0))
    return (0.35 + 0.65 * np.exp(below * np.float32(-1.0 / falloff_mm))).astype(np.float32)


def _shade_head(zhead, where, camera: Camera, light_c, skin) -> np.ndarray:
    """Lambert-shaded head colours (N, 3) at the pixels ``where`` (N,) flat indices, from
    screen-space normals of the head depth buffer."""
    h, w = zhead.shape
    z = np.where(np.isfinite(zhead), zhead, np.nan).astype(np.float32)
    iv, iu = np.divmod(where, w)
    zp = np.pad(z, 1, mode="edge")
    gu = 0.5 * (zp[iv + 1, iu + 2] - zp[iv + 1, iu])
    gv = 0.5 * (zp[iv + 2, iu + 1] - zp[iv, iu + 1])
    # One-sided differences where a neighbour is off the head.
    gu = np.where(np.isfinite(gu), gu, zp[iv + 1, iu + 2] - zp[iv + 1, iu + 1])
    gu = np.where(np.isfinite(gu), gu, zp[iv + 1, iu + 1] - zp[iv + 1, iu])
    gv = np.where(np.isfinite(gv), gv, zp[iv + 2, iu + 1] - zp[iv + 1, iu + 1])
    gv = np.where(np.isfinite(gv), gv, zp[iv + 1, iu + 1] - zp[iv, iu + 1])
    ppm = np.asarray(camera.px_per_mm(zp[iv + 1, iu + 1]), dtype=np.float32)
    nx = np.clip(np.nan_to_num(gu * ppm), -20, 20)
    ny = np.clip(np.nan_to_num(gv * ppm), -20, 20)
    n = _unit(np.stack([nx, ny, -np.ones_like(nx)], -1))
    lam = np.clip(n @ light_c.astype(np.float32), 0.0, 1.0)
    return np.asarray(skin, np.float32)[None] * (0.3 + 0.8 * lam[:, None])


# --------------------------------------------------------------------------------------------
# Ground truth at photo resolution
# --------------------------------------------------------------------------------------------


def _pick_subpixel(z: np.ndarray, rec: np.ndarray, factor: int):
    """Per photo pixel, depth and record of the nearest of its ``factor``² sub-pixels."""
    if factor == 1:
        return z, rec
    h, w = z.shape[0] // factor, z.shape[1] // factor
    zz = z.reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    rr = rec.reshape(h, factor, w, factor).transpose(0, 2, 1, 3).reshape(h, w, -1)
    k = np.argmin(zz, axis=2)[..., None]
    return np.take_along_axis(zz, k, 2)[..., 0], np.take_along_axis(rr, k, 2)[..., 0]


def _close_and_fill(z: np.ndarray, rec: np.ndarray):
    """Close the hair mask with a 3 px disk; new pixels take their nearest-depth 8-neighbour."""
    hair = rec >= 0
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    mask = cv2.morphologyEx(hair.astype(np.uint8), cv2.MORPH_CLOSE, disk).astype(bool) | hair
    z, rec = z.copy(), rec.copy()
    for _ in range(3):
        todo = mask & (rec < 0)
        if not todo.any():
            break
        best_z = np.full(z.shape, np.inf, dtype=np.float32)
        best_r = np.full(z.shape, -1, dtype=rec.dtype)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dy or dx:
                    sz = _shift(z, dy, dx, np.inf)
                    take = todo & (sz < best_z)
                    best_z[take] = sz[take]
                    best_r[take] = _shift(rec, dy, dx, -1)[take]
        z[todo], rec[todo] = best_z[todo], best_r[todo]
    return mask & (rec >= 0), z, rec


# --------------------------------------------------------------------------------------------
# Public API
# --------------------------------------------------------------------------------------------


def render_hair_photo(
    camera: Camera,
    points: np.ndarray,
    valid: np.ndarray | None = None,
    head_vertices: np.ndarray | None = None,
    head_faces: np.ndarray | None = None,
    seed: int = 0,
    strand_width_px: float = 1.2,
    light_dir: np.ndarray | None = None,
    hair_albedo=(0.23, 0.14, 0.08),
    skin_albedo=(0.56, 0.37, 0.28),
    background=(0.30, 0.32, 0.35),
    noise_sigma: float = 0.02,
    blur_sigma_px: float = 0.7,
    densify_px: float = 0.5,
    supersample: int = 2,
    albedo_jitter: float = 0.15,
    brightness_jitter: float = 0.6,
    head_eps_mm: float = 1.0,
    occlusion_radius_px: int = 4,
    occlusion_falloff_mm: float = 6.0,
) -> RenderedPhoto:
    """Render a photo-like image of hair strands with exact ground truth (§10.1).

    Parameters
    ----------
    camera : photo camera (:class:`WeakPerspectiveCamera` or :class:`PinholeCamera`).
    points : (S, n, 3) float32, mm, frame H, root first.
    valid : (S,) bool or None (all valid); invalid strands are not drawn.
    head_vertices, head_faces : (V, 3) mm and (F, 3) int head mesh, or None (no head). The
        head hides hair behind it; hair within ``head_eps_mm`` of its surface counts as in
        front.
    seed : seeds the per-strand jitter and the image noise (the output is deterministic).
    strand_width_px : strand footprint width, photo px.
    light_dir : (3,) frame-H direction from the hair toward the light; default upper left of
        the camera, close to the view direction.
    hair_albedo, skin_albedo, background : linear RGB in [0, 1].
    noise_sigma : std of the additive Gaussian image noise.
    blur_sigma_px : Gaussian blur σ, photo px, applied before the noise.
    densify_px : maximum image step between splatted samples, photo px.
    supersample : render at this integer factor and box-downsample the image.
    albedo_jitter : per-strand, per-channel relative albedo jitter (uniform ±).
    brightness_jitter : per-strand relative brightness jitter (uniform ±), the strand-scale
        contrast the orientation filter needs.
    head_eps_mm : depth tolerance of the hair-versus-head test, mm.
    occlusion_radius_px, occlusion_falloff_mm : ambient occlusion by depth layer: a sample
        d mm behind the nearest hair within the radius (photo px) is darkened by
        ~exp(-d / falloff).

    Returns
    -------
    RenderedPhoto
    """
    if supersample < 1 or int(supersample) != supersample:
        raise ValueError(f"render_photo: supersample must be a positive integer, {supersample}")
    if not densify_px > 0:
        raise ValueError(f"render_photo: densify_px must be > 0, got {densify_px}")
    ss = int(supersample)
    pts, ok = _check_strands(points, valid)
    rng = np.random.default_rng(seed)
    jitter = rng.uniform(-albedo_jitter, albedo_jitter, (pts.shape[0], 3)).astype(np.float32)
    bright = rng.uniform(-brightness_jitter, brightness_jitter, pts.shape[0]).astype(np.float32)
    noise_rng = np.random.default_rng(rng.integers(2**63))

    cam = _scaled_camera(camera, ss)
    perspective = camera.model == "pinhole"
    if head_vertices is not None and head_faces is not None:
        zhead = head_depth_buffer(cam, head_vertices, head_faces)
        centre = np.asarray(head_vertices, dtype=np.float64).mean(axis=0)
    else:
        zhead = np.full((cam.height, cam.width), np.inf, dtype=np.float32)
        centre = pts[ok, 0].mean(axis=0) if ok.any() else np.zeros(3)

    rows = np.flatnonzero(ok)
    sub = pts[rows]
    uv, z = cam.project(sub)
    zc, rec, win = _zbuffer(sub, uv, z, zhead, head_eps_mm, densify_px * ss, perspective)

    if light_dir is None:
        light = camera.R.T @ _DEFAULT_LIGHT_CAMERA
    else:
        light = np.asarray(light_dir, dtype=np.float64).reshape(3)
    light = light / np.linalg.norm(light)
    p3, t3, t2 = _winner_geometry(sub, uv, win)
    orig = rows[win.strand]
    view = camera.view_direction_at(p3) if perspective else camera.view_direction
    normal = _unit((p3 - centre.astype(np.float32)).astype(np.float32))
    albedo = np.clip(np.asarray(hair_albedo, np.float32)[None] * (1 + jitter[orig]), 0, 1)
    colour = _kajiya_kay(t3, light, view, normal, albedo, 1 + bright[orig])

    image = _compose(
        cam, zc, rec, win.depth, colour, zhead, head_eps_mm, strand_width_px * ss,
        camera.R @ light, skin_albedo, background, occlusion_radius_px * ss, occlusion_falloff_mm,
    )
    image = _to_photo(image, (camera.width, camera.height), blur_sigma_px, noise_sigma, noise_rng)
    mask, theta, direction, depth, strand_id = _ground_truth(zc, rec, ss, t2, orig)
    if ss > 1 and np.isfinite(zhead).any():
        head_depth = head_depth_buffer(camera, head_vertices, head_faces)
    else:
        head_depth = np.ascontiguousarray(zhead[::ss, ::ss])  # all inf when ss > 1
    return RenderedPhoto(image, mask, theta, direction, depth, strand_id, head_depth)


def _compose(
    cam, zc, rec, win_depth, colour, zhead, head_eps, width_fine, light_c, skin, background,
    occlusion_radius, occlusion_falloff,
) -> np.ndarray:
    """Fine-resolution linear RGB (H, W, 3): the strand footprint splatted over the centre
    z-buffer, hair (with ambient occlusion) over the Lambert head over the background."""
    ref_depth = float(np.median(win_depth)) if win_depth.size else 1000.0
    mm_per_px = 1.0 / float(np.asarray(cam.px_per_mm(ref_depth)))  # footprint depth bias
    offsets = _footprint_offsets(0.5 * width_fine)
    zb, rec_img, spread = _apply_footprint(zc, rec, offsets, mm_per_px)
    rec_img[(rec_img >= 0) & (zb > zhead + np.float32(head_eps))] = -1
    hair = rec_img >= 0
    image = np.empty(zc.shape + (3,), dtype=np.float32)
    image[:] = np.asarray(background, dtype=np.float32)
    flat = image.reshape(-1, 3)
    head_px = np.flatnonzero((np.isfinite(zhead) & ~hair).ravel())
    if head_px.size:
        flat[head_px] = _shade_head(zhead, head_px, cam, light_c, skin)
    if hair.any():
        ztrue = np.full(zc.shape, np.inf, dtype=np.float32)
        ztrue[hair] = win_depth[rec_img[hair]]
        ao = _depth_layer_occlusion(ztrue, max(1, round(occlusion_radius)), occlusion_falloff)
        ao[spread & hair] *= np.float32(_EDGE_SHADE)
        hp = np.flatnonzero(hair.ravel())
        flat[hp] = colour[rec_img.ravel()[hp]] * ao.ravel()[hp, None]
    return image


def _to_photo(image, size, blur_sigma, noise_sigma, rng) -> np.ndarray:
    """Box-downsample to ``size`` (W, H), blur (σ px), add Gaussian noise, clip to [0, 1]."""
    if image.shape[1::-1] != tuple(size):
        image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    if blur_sigma > 0:
        image = cv2.GaussianBlur(image, (0, 0), blur_sigma)
    if noise_sigma > 0:
        image += np.float32(noise_sigma) * rng.standard_normal(image.shape, np.float32)
    return np.clip(image, 0.0, 1.0, out=image).astype(np.float32, copy=False)


def _ground_truth(zc, rec, ss, t2, orig):
    """Photo-resolution mask, θ, direction, depth and strand id from the centre samples.

    A sample's photo pixel is the one it rounds to, so the nearest centre sample over a
    pixel's sub-pixels is exactly the §10.1 point-splat z-buffer at the photo resolution.
    """
    zpix, rpix = _pick_subpixel(zc, rec, ss)
    mask, zpix, rpix = _close_and_fill(zpix, rpix)
    theta = np.zeros(mask.shape, dtype=np.float32)
    direction = np.zeros(mask.shape + (2,), dtype=np.float32)
    depth = np.full(mask.shape, np.inf, dtype=np.float32)
    strand_id = np.full(mask.shape, -1, dtype=np.int32)
    r = rpix[mask]
    direction[mask] = t2[r]
    th = np.mod(np.arctan2(t2[r, 1], t2[r, 0]), np.float32(np.pi)).astype(np.float32)
    th[th >= np.float32(np.pi)] = 0.0
    theta[mask] = th
    depth[mask] = zpix[mask]
    strand_id[mask] = orig[r].astype(np.int32)
    return mask, theta, direction, depth, strand_id


def linear_to_display(image: np.ndarray) -> np.ndarray:
    """Encode linear RGB in [0, 1] (values outside are clipped) as 8-bit sRGB, same shape."""
    c = np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    return np.round(srgb * 255.0).astype(np.uint8)


# --------------------------------------------------------------------------------------------
# Synthetic strokes (§10.1 step 4)
# --------------------------------------------------------------------------------------------


def _visible(uv: np.ndarray, z: np.ndarray, front: np.ndarray, eps: float) -> np.ndarray:
    """Points (..., 2) px at depth (...) mm that are within ``eps`` of the nearest surface
    ``front`` (H, W) at their rounded pixel (and inside the image)."""
    h, w = front.shape
    with np.errstate(invalid="ignore"):
        iu, iv = np.rint(uv[..., 0]), np.rint(uv[..., 1])
        inside = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h) & np.isfinite(z)
    iu = np.where(inside, iu, 0).astype(np.intp)
    iv = np.where(inside, iv, 0).astype(np.intp)
    return inside & (np.where(inside, z, np.inf) <= front[iv, iu] + eps)


def _visible_prefix(vis: np.ndarray, arc: np.ndarray, max_gap_px: float) -> np.ndarray:
    """Index (...,) of the last visible point before the strand first stays hidden for more
    than ``max_gap_px`` of arc length (px), counting from the root as if it were seen (a root
    whose strand emerges within ``max_gap_px`` counts as visible); -1 if there is none.

    Parameters
    ----------
    vis : (..., m) bool per point, root first.   arc : (..., m) cumulative image arc length.
    """
    seen = vis.copy()
    seen[..., 0] = True
    last_seen = np.maximum.accumulate(np.where(seen, arc, -np.inf), axis=-1)
    broken = ~vis & (arc - last_seen > max_gap_px)
    m = vis.shape[-1]
    first_break = np.where(broken.any(-1), broken.argmax(-1), m)
    good = vis & (np.arange(m) < first_break[..., None])
    return np.where(good.any(-1), m - 1 - np.argmax(good[..., ::-1], axis=-1), -1)


def _arc(uv: np.ndarray) -> np.ndarray:
    """Cumulative image arc length (..., m) of polylines (..., m, 2), px."""
    d = np.diff(uv, axis=-2)
    out = np.zeros(uv.shape[:-1], dtype=np.float64)
    np.cumsum(np.hypot(d[..., 0], d[..., 1]), axis=-1, out=out[..., 1:])
    return out


def _resample_polyline(uv: np.ndarray, spacing: float, length: float | None = None):
    """Points uniform in arc length, ``spacing`` px apart (the last gap is adjusted), from the
    start to arc length ``length`` (default: the whole polyline). Returns (m, 2) float64."""
    s = _arc(uv)
    total = s[-1] if length is None else min(float(length), s[-1])
    m = max(2, int(round(total / spacing)) + 1)
    t = np.linspace(0.0, total, m)
    return np.stack([np.interp(t, s, uv[:, 0]), np.interp(t, s, uv[:, 1])], axis=-1)


def _dense_visible_polyline(camera, strand, front, eps, max_gap_px) -> np.ndarray:
    """Visible root part (m, 2) px of one strand (n, 3) mm, densified to <= 0.5 px steps."""
    uv, _ = camera.project(strand.astype(np.float64))
    seg = np.hypot(*np.diff(uv, axis=0).T)
    k = np.maximum(np.ceil(np.nan_to_num(seg) / 0.5), 1).astype(np.int64)
    j = np.repeat(np.arange(len(k)), k)
    f = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.repeat(k, k)
    dense = strand[j] + f[:, None] * (strand[j + 1] - strand[j])
    dense = np.vstack([dense, strand[-1:]])
    duv, dz = camera.project(dense)
    last = int(_visible_prefix(_visible(duv, dz, front, eps), _arc(duv), max_gap_px))
    return duv[: last + 1]


def _perturb(uv, rng, tip_trim, noise_px, correlation_px, spacing_px) -> np.ndarray:
    """Trim the tip by U(tip_trim) of the length, add smooth noise, resample (§10.1)."""
    length = _arc(uv)[-1] * (1.0 - rng.uniform(*tip_trim))
    dense = _resample_polyline(uv, 1.0, length)
    if noise_px > 0:
        white = rng.standard_normal(dense.shape)
        if correlation_px > 0:
            smooth = gaussian_filter1d(white, correlation_px, axis=0, mode="reflect")
            # Filtered unit white noise has variance 1 / (2 sqrt(pi) sigma): renormalise.
            smooth *= np.sqrt(2.0 * np.sqrt(np.pi) * correlation_px)
        else:
            smooth = white
        dense = dense + noise_px * smooth
    return _resample_polyline(dense, spacing_px).astype(np.float32)


#: How far :func:`trace_strokes` relaxes when too few strands qualify: the visibility depth
#: tolerance and the hidden gap (x the given ones), then the shortest stroke (x the given one).
RELAX_VISIBILITY = 3.0
RELAX_GAP = 6.0
RELAX_LENGTHS = (1.0, 0.5, 0.25)
#: The shortest stroke any relaxation allows, px.
MIN_RELAXED_LENGTH_PX = 15.0


def _relaxation_ladder(eps: float, gap: float, length: float):
    """(visibility mm, gap px, min length px) levels, strict first: the given ones, then a
    looser visibility (wavy and curly strands weave in and out of the surface layer, so few
    stay strictly on top for long), then shorter strokes at that visibility (short hair has
    no long visible strand)."""
    yield eps, gap, length
    for f in RELAX_LENGTHS:
        yield eps * RELAX_VISIBILITY, gap * RELAX_GAP, max(min(length, MIN_RELAXED_LENGTH_PX),
                                                           length * f)


def _qualifying(uv, z, arc, ok, front, count: int, levels):
    """The strands that qualify at the first of ``levels`` -- (visibility mm, gap px, min
    length px) -- with ``count`` of them, else at the level with the most (the first among
    equals): (candidate strand indices, visible length px per strand, the level)."""
    best = None
    for eps, gap, length in levels:
        last = _visible_prefix(_visible(uv, z, front, eps), arc, gap)
        at = np.take_along_axis(arc, np.maximum(last, 0)[:, None], axis=1)[:, 0]
        seen = np.where(last >= 0, at, 0.0)
        cand = np.flatnonzero(ok & (seen >= length))
        if best is None or cand.size > best[0].size:
            best = cand, seen, (eps, gap, length)
        if cand.size >= count:
            break
    return best


def trace_strokes(
    rendered: RenderedPhoto,
    camera: Camera,
    points: np.ndarray,
    valid: np.ndarray | None = None,
    count: int = 5,
    min_length_px: float = 80.0,
    seed: int = 0,
    tip_trim: tuple[float, float] = (0.0, 0.2),
    noise_px: float = 3.0,
    correlation_px: float = 30.0,
    spacing_px: float = 5.0,
    visibility_eps_mm: float = 2.0,
    max_gap_px: float = 4.0,
    return_strand_ids: bool = False,
):
    """Synthetic user strokes traced root -> tip along visible strands (§10.1 step 4).

    A point of a strand is visible when its depth is within ``visibility_eps_mm`` of the
    nearest hair-or-head surface of ``rendered`` at its pixel (it, or a strand just next to
    it, is what the photo shows there). The visible part of a strand starts at its root,
    which must be visible or emerge within ``max_gap_px`` of image arc length, and ends
    where the strand first goes behind other hair or the head for more than ``max_gap_px``.
    A strand qualifies when its visible part is at least ``min_length_px`` long. ``count``
    strands are spread over the image by farthest-point sampling on the midpoints of their
    visible parts (the first one drawn at random). Each stroke is the visible part, its tip
    trimmed by a fraction drawn from U(tip_trim), plus smooth noise (white noise filtered by a
    Gaussian of σ = ``correlation_px`` px of arc length, scaled to a std of ``noise_px`` px
    per coordinate), resampled uniformly every ``spacing_px`` px.

    When fewer than ``count`` strands qualify, the tracer relaxes as a person tracing the
    photo would (:func:`_relaxation_ladder`): first the visibility (x ``RELAX_VISIBILITY`` in
    depth, x ``RELAX_GAP`` in hidden gap: wavy and curly strands weave through the surface
    layer), then the length (short hair). It keeps the first level with ``count``
    candidates, else the one with the most (the strictest among equals).

    Parameters
    ----------
    rendered : the photo of these strands from :func:`render_hair_photo` with ``camera``.
    camera : the photo camera.
    points : (S, n, 3) float32, mm, frame H; valid : (S,) bool or None.
    seed : seeds the choice, the trims and the noise (deterministic).

    Returns
    -------
    list of (m, 2) float32 px strokes, root first (fewer than ``count`` if not enough strands
    qualify); with ``return_strand_ids`` also the (k,) int64 strand index of each stroke.
    """
    pts, ok = _check_strands(points, valid)
    if rendered.depth.shape != (camera.height, camera.width):
        raise ValueError(
            f"trace_strokes: rendered size {rendered.depth.shape[::-1]} != camera image size "
            f"{(camera.width, camera.height)}"
        )
    rng = np.random.default_rng(seed)
    front = np.minimum(rendered.depth, rendered.head_depth)
    uv, z = camera.project(pts)
    arc = _arc(uv)
    cand, seen, (eps, gap, length) = _qualifying(
        uv, z, arc, ok, front, count,
        _relaxation_ladder(visibility_eps_mm, max_gap_px, min_length_px))
    strokes: list[np.ndarray] = []
    ids: list[int] = []
    if cand.size and count > 0:
        half = np.argmax(arc[cand] >= 0.5 * seen[cand, None], axis=1)
        mids = uv[cand, half]
        nearest = np.full(cand.size, np.inf)
        free = np.ones(cand.size, dtype=bool)
        pick = int(rng.integers(cand.size))
        while len(strokes) < count:
            free[pick] = False
            s = int(cand[pick])
            poly = _dense_visible_polyline(camera, pts[s], front, eps, gap)
            if len(poly) >= 2 and _arc(poly)[-1] >= length:
                strokes.append(
                    _perturb(poly, rng, tip_trim, noise_px, correlation_px, spacing_px)
                )
                ids.append(s)
                nearest = np.minimum(nearest, np.hypot(*(mids - mids[pick]).T))
            if not free.any():
                break
            if ids:
                pick = int(np.argmax(np.where(free, nearest, -1.0)))
            else:
                pick = int(rng.choice(np.flatnonzero(free)))
    if return_strand_ids:
        return strokes, np.asarray(ids, dtype=np.int64)
    return strokes
