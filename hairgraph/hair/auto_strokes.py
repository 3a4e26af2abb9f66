"""Automatic strokes: root-to-tip polylines proposed from a photo's 2D orientation map.

The person who draws strokes for Retrieve (ALGORITHMS §3) outlines a few long, clear strand
paths spread over the hair. This module does the same from the orientation map alone:

1. **Field.** The map's double-angle field D = conf·(cos 2θ, sin 2θ) (§6.5), blurred by
   ``smoothing_px`` inside the mask. |D| is then the confidence *and* the local agreement of
   orientations, so tracing stops where orientations disagree as well as where they are weak.
   Optionally (``gravity`` > 0, with the head pose) a prior toward the head's down direction
   is added away from the projected scalp (:func:`gravity_field`): the lines follow D + prior
   but still stop where the map's own |D| is weak. It helps where the map follows a texture
   rather than the strand (the coil stripes of curly hair, tilted ~40° from the fall).
2. **Seeds.** The projected standard scalp roots that face the camera and fall on confident
   hair (hairline, parting, crown, sides), then a grid of confident hair pixels; one seed per
   ``seed_spacing_px`` cell, roots first.
3. **Streamlines.** From every seed both ways at once (numpy over seeds, a Python loop over
   steps only): RK2 midpoint steps of ``step_px`` along m = ±(cos θ, sin θ), the sign kept
   consistent with the previous step (the field is undirected). A line stops on leaving the
   image or the mask, where |D| < ``min_confidence``, at a turn sharper than ``max_turn_deg``
   per step or a hairpin (``HAIRPIN_PX``), or at ``max_length_px``.
4. **Root to tip.** Each line's root is the end nearer the projected scalp under the head
   pose: distance to the nearest projected root, plus ``CROWN_WEIGHT`` times the distance to
   the projected crown (both ends of a line over the scalp lie on it; the crown breaks the
   tie toward the parting/crown, the way hair falls from it).
5. **Selection.** Lines shorter than ``min_length_px`` or of mean |D| under
   ``min_mean_confidence`` are dropped; the rest are taken greedily by length x mean |D|
   / (1 + root distance to the projected scalp / ``ROOT_SCALE_PX``),
   skipping a line when more than ``MAX_OVERLAP`` of its points run within
   ``separation_px`` of a line already taken, until ``count`` are taken.

Coordinates are photo pixels (u right, v down, pixel centres at integers); arrays of images
are indexed [v, u]. The strokes returned are raw polylines (root first); the Strokes node
smooths and resamples them with :func:`hairgraph.hair.strokes.prepare_strokes`, exactly as it
does drawn strokes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial import cKDTree

from ..errors import DataError

#: A line stops when it has turned by more than 90 degrees over this many px (a hairpin:
#: max_turn alone allows a U-turn made of several small turns).
HAIRPIN_PX = 20.0
#: Weight of the distance to the projected crown in the root-end score (px per px).
CROWN_WEIGHT = 0.25
#: How far hair stands off the scalp over the top of the head (mm): a line end within it of
#: the projected scalp is on the scalp for choosing the root.
HAIR_MARGIN_MM = 30.0
#: A line is skipped when more than this fraction of its points lie near lines taken.
MAX_OVERLAP = 0.2
#: Lines are ranked by length x mean |D| / (1 + root distance to the scalp / this), px:
#: a person draws strokes from the roots, and Retrieve matches strands root first.
ROOT_SCALE_PX = 30.0
_REMAP_ROW = 4096


class AutoStrokesError(DataError):
    """The orientation map, mask or scalp cannot give automatic strokes."""


@dataclass(frozen=True)
class ScalpGuide:
    """The standard scalp as the photo's camera sees it.

    Attributes
    ----------
    uv : (R, 2) float64 px, every scalp root projected (front and back: the 2D scalp region).
    facing : (R,) bool, roots whose outward normal faces the camera (seed candidates).
    crown_uv : (2,) float64 px, the projected crown (the root nearest the top of the scalp).
    down : unit image direction (du, dv) of the head's down (frame H -y) at its crown.
    margin_px : HAIR_MARGIN_MM in px at the crown: an end this near the projected scalp
        counts as on it (hair stands that far off the scalp over the top of the head).
    """

    uv: np.ndarray
    facing: np.ndarray
    crown_uv: np.ndarray
    down: tuple[float, float] = (0.0, 1.0)
    margin_px: float = 0.0


@dataclass(frozen=True)
class TraceParams:
    """Tracing and selection settings (see the module docstring; lengths in px)."""

    count: int = 8
    step_px: float = 2.0
    smoothing_px: float = 4.0
    min_confidence: float = 0.05
    min_mean_confidence: float = 0.25
    min_length_px: float = 60.0
    max_length_px: float = 800.0
    max_turn_deg: float = 20.0
    separation_px: float = 40.0
    seed_spacing_px: float = 16.0
    gravity: float = 0.0
    gravity_ramp_px: float = 40.0


@dataclass(frozen=True)
class AutoStrokes:
    """Proposed strokes and what the proposal saw.

    Attributes
    ----------
    strokes : list of (m_k, 2) float32 px polylines, root first, best first.
    length_px : (K,) float64 arc length of each stroke.
    mean_confidence : (K,) float64 mean |D| along each stroke.
    seeds : number of seeds traced.
    candidates : number of lines that passed the length and confidence filters.
    longest_px : the longest line traced (px), for error messages.
    """

    strokes: list[np.ndarray]
    length_px: np.ndarray
    mean_confidence: np.ndarray
    seeds: int
    candidates: int
    longest_px: float


def scalp_guide(camera, positions: np.ndarray, normals: np.ndarray,
                scalp_uv: np.ndarray) -> ScalpGuide:
    """Project the scalp roots through ``camera`` (a :class:`~hairgraph.hair.camera.Camera`).

    Parameters
    ----------
    positions, normals : (R, 3) float, frame H (mm; unit outward normals).
    scalp_uv : (R, 2) scalp coordinates (phi, psi) rad; psi = 0 at the crown.
    """
    positions = np.asarray(positions, dtype=np.float64)
    uv, _ = camera.project(positions)
    toward = camera.view_direction_at(positions)
    facing = np.einsum("ij,ij->i", np.asarray(normals, np.float64), toward) > 0.0
    ok = np.isfinite(uv).all(axis=1)
    if not ok.any():
        raise AutoStrokesError("no scalp root projects into the camera's image plane")
    crown = int(np.argmin(np.where(ok, np.asarray(scalp_uv)[:, 1], np.inf)))
    top = positions[crown]
    ends, depth = camera.project(np.stack([top, top - [0.0, 100.0, 0.0]]))
    margin = float(HAIR_MARGIN_MM * np.asarray(camera.px_per_mm(depth[0])))
    down = ends[1] - ends[0]
    norm = np.linalg.norm(down)
    down = down / norm if np.isfinite(norm) and norm > 1e-9 else np.array([0.0, 1.0])
    return ScalpGuide(uv=uv[ok], facing=facing[ok], crown_uv=uv[crown].copy(),
                      down=(float(down[0]), float(down[1])),
                      margin_px=margin if np.isfinite(margin) else 0.0)


# ------------------------------------------------------------------------------------ field


def gravity_field(shape: tuple[int, int], guide: ScalpGuide, weight: float,
                  ramp_px: float) -> np.ndarray:
    """(H, W, 2) float32 double-angle prior: the head's down direction, of strength ``weight``
    away from the projected scalp that faces the camera, rising from 0 on it over ``ramp_px``
    (hair over the visible scalp parts and is left to the map; the rest hangs, also where it
    covers the projection of the scalp behind the head)."""
    h, w = shape
    on_scalp = np.full((h, w), 255, np.uint8)
    r = np.rint(guide.uv[guide.facing]).astype(np.intp)
    r = r[(r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)]
    on_scalp[r[:, 1], r[:, 0]] = 0
    on_scalp = cv2.erode(on_scalp, np.ones((5, 5), np.uint8))  # close the gaps between roots
    dist = cv2.distanceTransform(on_scalp, cv2.DIST_L2, 5)
    strength = weight * np.clip(dist / max(ramp_px, 1e-6), 0.0, 1.0)
    a2 = 2.0 * np.arctan2(guide.down[1], guide.down[0])
    return (strength[..., None] * np.array([np.cos(a2), np.sin(a2)])).astype(np.float32)


def smoothed_field(theta: np.ndarray, confidence: np.ndarray, mask: np.ndarray,
                   smoothing_px: float) -> np.ndarray:
    """(H, W, 2) float32 double-angle field conf·(cos 2θ, sin 2θ), Gaussian-blurred by
    ``smoothing_px`` (σ) as a mask-normalised average (hair outside the mask does not leak in),
    0 outside the mask."""
    m = mask.astype(np.float32)
    t2 = 2.0 * theta.astype(np.float32)
    d = np.stack([np.cos(t2), np.sin(t2)], axis=-1) * (confidence * m)[..., None]
    if smoothing_px > 0:
        blur = [cv2.GaussianBlur(a, (0, 0), smoothing_px) for a in (d[..., 0], d[..., 1], m)]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(blur[2] > 1e-3, 1.0 / blur[2], 0.0).astype(np.float32)
        d = np.stack([blur[0] * w, blur[1] * w], axis=-1)
    return np.ascontiguousarray(d * m[..., None], dtype=np.float32)


def sample_field(field: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Bilinear samples (N, C) float32 of ``field`` (H, W, C) float32 (C <= 4) at points ``p``
    (N, 2) px (u, v); 0 beyond the image (blended with 0 within a pixel of its edge). cv2.remap
    (1/32 px weights), its maps reshaped to rows of ``_REMAP_ROW`` (a map side must stay
    under 32767)."""
    n = len(p)
    rows = -(-n // _REMAP_ROW) if n > _REMAP_ROW else 1
    cols = _REMAP_ROW if n > _REMAP_ROW else max(n, 1)
    maps = np.zeros((2, rows * cols), np.float32)
    maps[:, :n] = p.T
    out = cv2.remap(field, maps[0].reshape(rows, cols), maps[1].reshape(rows, cols),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    return out.reshape(-1, field.shape[2])[:n]


def _direction(field: np.ndarray, p: np.ndarray, prev: np.ndarray):
    """Unit orientation at ``p`` (N, 2) with the sign of ``prev`` (N, 2), and the map's
    strength (N,): ``field`` is (H, W, 3), the double-angle field to follow (the map's, plus
    the prior) and the map's own |D|, which alone decides where lines stop.

    The half angle of D = |D|(cos 2θ, sin 2θ) without trigonometry: cos θ = sqrt((1 + cos 2θ)
    / 2), sin θ = sign(sin 2θ) sqrt((1 - cos 2θ) / 2) (θ in [0, π))."""
    d = sample_field(field, p)
    strength = d[:, 2]
    c2 = d[:, 0] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-12)
    m = np.empty((len(d), 2), np.float32)
    m[:, 0] = np.sqrt(np.clip(0.5 * (1.0 + c2), 0.0, 1.0))
    m[:, 1] = np.copysign(np.sqrt(np.clip(0.5 * (1.0 - c2), 0.0, 1.0)), d[:, 1])
    flip = (m[:, 0] * prev[:, 0] + m[:, 1] * prev[:, 1]) < 0
    m[flip] *= -1.0
    return m, strength


# ---------------------------------------------------------------------------------- tracing


def trace(field: np.ndarray, mask: np.ndarray, seeds: np.ndarray, start_dir: np.ndarray,
          p: TraceParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trace streamlines from ``seeds`` (N, 2) px, first step along ``start_dir`` (N, 2),
    through ``field`` (H, W, 3): the double-angle field followed and the map's |D|.

    Returns
    -------
    points : (N, S + 1, 2) float32 px, the seed first; S = max_length_px / step_px.
    strength : (N, S + 1) float32, |D| at each point (0 past the end).
    count : (N,) int, points before the line stopped (>= 1: the seed).
    """
    h, w = mask.shape
    steps = max(1, int(p.max_length_px / p.step_px))
    cos_turn = np.float32(np.cos(np.radians(p.max_turn_deg)))
    n = len(seeds)
    points = np.zeros((n, steps + 1, 2), np.float32)
    strength = np.zeros((n, steps + 1), np.float32)
    points[:, 0] = seeds
    count = np.ones(n, np.intp)
    pos = seeds.astype(np.float32)
    d, s0 = _direction(field, pos, start_dir.astype(np.float32))
    strength[:, 0] = s0
    keep = s0 >= p.min_confidence
    live, pos, d = np.flatnonzero(keep), pos[keep], d[keep]
    half, step = np.float32(0.5 * p.step_px), np.float32(p.step_px)
    window = max(1, int(round(HAIRPIN_PX / p.step_px)))
    for k in range(1, steps + 1):
        if live.size == 0:
            break
        m1, _ = _direction(field, pos + half * d, d)
        nxt = pos + step * m1
        m2, s = _direction(field, nxt, m1)
        iu, iv = np.rint(nxt[:, 0]).astype(np.intp), np.rint(nxt[:, 1]).astype(np.intp)
        ok = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
        ok[ok] = mask[iv[ok], iu[ok]]
        ok &= (s >= p.min_confidence) & ((m1 * d).sum(axis=1) >= cos_turn)
        if k > window:  # no hairpins: at most 90 degrees of turn over HAIRPIN_PX
            ok &= ((points[live, k - window] - points[live, k - window - 1]) * m1).sum(1) > 0
        live, pos, d = live[ok], nxt[ok], m2[ok]
        points[live, k], strength[live, k] = pos, s[ok]
        count[live] = k + 1
    return points, strength, count


def _seeds(field: np.ndarray, mask: np.ndarray, guide: ScalpGuide | None,
           p: TraceParams) -> np.ndarray:
    """(N, 2) float64 px: facing scalp roots, then grid pixels, on confident hair; at most one
    per ``seed_spacing_px`` cell (the first listed wins, so roots take precedence)."""
    h, w = mask.shape
    strength = field[..., 2]
    good = mask & (strength >= max(p.min_mean_confidence, p.min_confidence))
    cands = []
    if guide is not None:
        r = np.rint(guide.uv[guide.facing]).astype(np.intp)
        ok = (r[:, 0] >= 0) & (r[:, 0] < w) & (r[:, 1] >= 0) & (r[:, 1] < h)
        r = r[ok]
        cands.append(r[good[r[:, 1], r[:, 0]]])
    g = max(1, int(round(p.seed_spacing_px / 2)))
    vv, uu = np.mgrid[g // 2:h:g, g // 2:w:g]
    grid = np.stack([uu.ravel(), vv.ravel()], axis=1)
    cands.append(grid[good[grid[:, 1], grid[:, 0]]])
    c = np.concatenate(cands).astype(np.float64)
    cell = np.floor(c / p.seed_spacing_px).astype(np.int64)
    _, first = np.unique(cell[:, 0] * (w + 1) + cell[:, 1], return_index=True)
    return c[np.sort(first)]


def _join(back, sb, nb, fwd, sf, nf):
    """Both halves of each line as one polyline: reversed backward half, then forward half
    (the seed once), at most as many points as one half holds (``max_length_px``), the seed
    as central as the halves allow. Returns lists of (m, 2) float32 points, (m,) strengths."""
    total = back.shape[1]
    b = np.minimum(nb - 1, np.maximum(total // 2, total - nf))  # points kept behind the seed
    f = np.minimum(nf, total - b)
    lines, strengths = [], []
    for i in range(len(nb)):
        lines.append(np.concatenate([back[i, b[i]:0:-1], fwd[i, :f[i]]]))
        strengths.append(np.concatenate([sb[i, b[i]:0:-1], sf[i, :f[i]]]))
    return lines, strengths


def root_ends(lines: list[np.ndarray], guide: ScalpGuide | None):
    """Which end of each line is its root, and how far that root is from the scalp.

    The root is the end nearer the projected scalp: distance to the nearest projected root
    (less ``guide.margin_px``, at least 0) + CROWN_WEIGHT x distance to the projected
    crown. Without a guide it is the upper end (smaller v) and the distance is 0.

    Returns
    -------
    flip : (K,) bool, True where the root is the line's last point.
    root_px : (K,) float64, distance of the root to the nearest projected scalp root.
    """
    ends = np.array([[ln[0], ln[-1]] for ln in lines], np.float64).reshape(-1, 2, 2)
    if guide is None:
        return ends[:, 1, 1] < ends[:, 0, 1], np.zeros(len(lines))
    near, _ = cKDTree(guide.uv).query(ends.reshape(-1, 2))
    near = near.reshape(-1, 2)
    crown = np.linalg.norm(ends - guide.crown_uv, axis=2)
    score = np.maximum(near - guide.margin_px, 0.0) + CROWN_WEIGHT * crown
    flip = score[:, 1] < score[:, 0]
    return flip, np.where(flip, near[:, 1], near[:, 0])


def orient_root_first(lines: list[np.ndarray], guide: ScalpGuide | None) -> list[np.ndarray]:
    """The lines, each reversed if needed so that its first point is its root
    (:func:`root_ends`)."""
    if not lines:
        return []
    flip, _ = root_ends(lines, guide)
    return [ln[::-1].copy() if f else ln for ln, f in zip(lines, flip, strict=True)]


def _select(lines, strengths, root_px, shape, p: TraceParams):
    """Greedy choice of at most ``count`` long, confident, non-overlapping lines, rooted near
    the scalp: ranked by length x mean |D| / (1 + root distance / ROOT_SCALE_PX)."""
    length = np.array([p.step_px * (len(ln) - 1) for ln in lines])
    mean = np.array([float(s.mean()) for s in strengths])
    keep = np.flatnonzero((length >= p.min_length_px) & (mean >= p.min_mean_confidence))
    rank = length[keep] * mean[keep] / (1.0 + root_px[keep] / ROOT_SCALE_PX)
    order = keep[np.argsort(-rank, kind="stable")]
    claimed = np.zeros(shape, np.uint8)
    h, w = shape
    thick = max(1, int(round(2 * p.separation_px)))
    chosen = []
    for i in order:
        q = np.rint(lines[i]).astype(np.intp)
        q[:, 0], q[:, 1] = np.clip(q[:, 0], 0, w - 1), np.clip(q[:, 1], 0, h - 1)
        if claimed[q[:, 1], q[:, 0]].mean() > MAX_OVERLAP:
            continue
        chosen.append(i)
        cv2.polylines(claimed, [q.astype(np.int32)], False, 1, thick)
        if len(chosen) == p.count:
            break
    return chosen, length, mean, len(keep)


def propose_strokes(theta: np.ndarray, confidence: np.ndarray, mask: np.ndarray,
                    guide: ScalpGuide | None, params: TraceParams | None = None) -> AutoStrokes:
    """Propose up to ``params.count`` root-to-tip strokes from an orientation map.

    Parameters
    ----------
    theta : (H, W) float, radians, [0, π) from +u toward +v (the OrientationMap artifact).
    confidence : (H, W) float in [0, 1].
    mask : (H, W) bool, the hair region (lines never leave it).
    guide : the projected scalp (:func:`scalp_guide`); None orients lines top to bottom.
    params : :class:`TraceParams`.

    Returns
    -------
    :class:`AutoStrokes`; ``strokes`` may be empty (nothing passed the filters).
    """
    p = params or TraceParams()
    mask = np.asarray(mask, dtype=bool)
    theta, confidence = np.asarray(theta), np.asarray(confidence)
    if theta.shape != mask.shape or confidence.shape != mask.shape:
        raise AutoStrokesError(f"orientation map is {theta.shape[1]}x{theta.shape[0]} px, its "
                               f"confidence {confidence.shape[1]}x{confidence.shape[0]}, the "
                               f"mask {mask.shape[1]}x{mask.shape[0]}: they must match")
    if not mask.any():
        raise AutoStrokesError("the hair mask is empty")
    d = smoothed_field(theta, np.nan_to_num(confidence), mask, p.smoothing_px)
    strength = np.hypot(d[..., 0], d[..., 1])
    if guide is not None and p.gravity > 0:
        d = d + gravity_field(mask.shape, guide, p.gravity, p.gravity_ramp_px) * mask[..., None]
    field = np.ascontiguousarray(np.dstack([d, strength]), dtype=np.float32)
    seeds = _seeds(field, mask, guide, p)
    empty = AutoStrokes([], np.zeros(0), np.zeros(0), len(seeds), 0, 0.0)
    if len(seeds) == 0:
        return empty
    start, _ = _direction(field, seeds, np.tile([0.0, 1.0], (len(seeds), 1)))
    fwd, sf, nf = trace(field, mask, seeds, start, p)
    back, sb, nb = trace(field, mask, seeds, -start, p)
    lines, strengths = _join(back, sb, nb, fwd, sf, nf)
    flip, root_px = root_ends(lines, guide)
    chosen, length, mean, candidates = _select(lines, strengths, root_px, mask.shape, p)
    longest = float(length.max())
    strokes = [lines[i][::-1].copy() if flip[i] else lines[i] for i in chosen]
    return AutoStrokes(strokes=strokes, length_px=length[chosen], mean_confidence=mean[chosen],
                       seeds=len(seeds), candidates=candidates, longest_px=longest)
