"""Depth of a strand from piecewise helices fitted to its 2D projection (ALGORITHMS §8, §9.2).

The paper (§5.2) fits the projected centre strand of each cluster with a piecewise helix
(Cherin, Cordier & Melkemi 2014) and keeps its depth. This module is ALGORITHMS §8.4, with
the additions marked [default]:

1. **Segmentation** (§8.4a). The projection is resampled uniformly in 2D arc length and cut
   into pieces of ``max(30 px, L_2D / 6)`` -- at most about two turns of the curl seen in
   the 2D curvature extrema [default] -- with the cuts on curvature extrema of the smoothed
   curve (where the 3D tangent leaves the image plane most, which is what tells a piece's
   mirror image from its neighbour's). Pieces fitted worse than 1 px are halved at an
   extremum while halves of 15 px remain [default]; then neighbours merge greedily (lowest
   error first) while one helix still fits both within 1 px RMS (up to 6 turns; a union
   whose halves already bound its error above 1 px is not tried).
2. **Per-piece fit** (§8.4b). A dictionary of 14,500 unit helices (pitch angle, turns,
   start phase, axis tilt, *both handednesses*) viewed orthographically and similarity-
   normalised gives three initial guesses per piece (the best match for an axis toward the
   camera, oblique, and across it: a short arc can be any of them); Levenberg-Marquardt
   refines each against the piece's 2D samples, and the best goes on. A merged piece starts
   from its two halves' helices run over the union instead. A piece is a helix element
   (:func:`hairgraph.hair.helix.helix_element`): start point, start frame, curvature, signed
   torsion and length, so straight lines, circles and both handednesses are one family.
3. **Chaining** (§8.4c). Each piece has two mirror images (z -> -z) with the same
   projection and, short pieces especially, other interpretations; its neighbours' helices
   continued into it are fitted as alternatives [default]. A Viterbi over the pieces of
   each strand picks interpretation and mirror image from the 2D fit, tangent continuity
   at joints of curly pieces and the 3D strand's own depth as a prior (which also fixes the
   global mirror). Where two curly pieces change handedness the boundary is moved (up to 8
   grid steps) to where their helices meet best [default]. A joint Levenberg-Marquardt then
   trades the 2D fit against G1 and C0 at the joints (block-tridiagonal normal equations,
   one 9-parameter block per piece) with a weak depth prior.
4. **Fallback** (§8.4d, §8.5). Pieces that are not curly (under half a turn, steeper than
   80 deg, or wider than 20 mm in radius [default]), fitted worse than 2 px, or seen within
   15 deg of their axis take the prior's depth: theirs is not observable.
5. **Output** (§8.4e): S_f = (q, z) -- every input sample keeps its line of sight and gets
   the depth of the helices (the running sum of their depth steps, C0 by construction),
   translated so the root is the strand's root and resampled to the input's sample count.

**Ambiguity.** A helix and its mirror image through any plane parallel to the image plane
project identically (and have opposite handedness); so does a whole strand. Tangent
continuity fixes each piece's mirror image relative to its neighbours where the joint
tangent leaves the image plane, and the depth prior the global one; with a flat prior the
depth is determined only up to ``z -> -z`` about the root. A helix seen along its axis
projects to a circle whatever its pitch, and a straight or planar piece can tilt freely:
their depth is the prior's. The fitted depth's course drifts where pieces' small errors
add up along the strand; the non-rigid ICP of §9.3 bends S_f's course onto S_c and keeps
the curls.

**Frames.** Work is in the camera frame relative to each root (x right, y down, z depth),
each sample back-projected at the prior's depth (ALGORITHMS §8.3; for weak perspective
``(uv - t) / s``). Each piece is fitted in its own view frame whose +z is the line of sight
through its middle (the optical axis for weak perspective), and its 2D residual is the
distance from the model point to the sample's own line of sight at the model's depth, which
is exact for a pinhole; pieces seen over more than 3 deg are split. Thresholds are in px.

**Course** [default]. :func:`on_prior_course` keeps only the curls of the fit: each curly
piece's depth relative to the chord between its ends, with the ends at the prior's depth
(HelixFit's ``course: structure``). The axis of a stretched helix leaves the image plane at
an angle the projection hardly shows, and the ICP cannot bend back a course no longer than a
few of the curl's own periods.

Every stage is batched over all pieces of all strands; the per-piece model and
Levenberg-Marquardt loops are compiled (:mod:`hairgraph.hair.helix_kernels`) and run on two
threads. ``benchmarks/helix_fit.py`` measures 300 centre strands of curly catalogue styles.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from hairgraph.hair import helix_kernels as kernels
from hairgraph.hair.helix import helix_element, helix_element_shape
from hairgraph.hair.resample import resample_fixed, resample_with_values

__all__ = [
    "HelixDictionary",
    "HelixFit",
    "HelixFitParams",
    "HelixPieces",
    "build_dictionary",
    "fit_helices",
    "fit_orthographic",
    "on_prior_course",
    "reprojection_error",
]

_WORKERS = 2
_POOL = ThreadPoolExecutor(max_workers=_WORKERS, thread_name_prefix="helix_fit")
_MIN_CHORD = 0.2  # a piece's 2D chord must be >= this fraction of its 2D length
_MIN_STEPS = 4  # grid steps per piece, at least


@dataclass(frozen=True)
class HelixFitParams:
    """Parameters of the fit (ALGORITHMS §8.4; [default] values where the paper is silent).

    Attributes
    ----------
    min_piece_px : shortest initial piece, px (``l0 = max(min_piece_px, L_2D / pieces)``).
    pieces : initial pieces of a long strand.
    split_px : initial pieces fitted worse than ``merge_rms_px`` are halved while the halves
        are at least this long, px (curls around a bending strand are helices only locally).
    merge_rms_px : neighbours merge while one helix fits both within this RMS, px (epsilon).
    max_turns : a merged piece spans at most this many turns (merges start from the
        halves' own helices, so this is not bound to the dictionary's 3 turns).
    max_view_deg : under a pinhole, a piece is fitted orthographically along the ray
        through its middle; pieces whose rays spread more than this from it are split and
        never merged, degrees.
    fallback_rms_px : a piece fitted worse than this takes the prior's depth, px.
    axial_deg : a piece whose axis is within this angle of the view direction takes the
        prior's depth (its projection is nearly a circle), degrees.
    prior_sigma_mm, prior_weight : the depth prior ``lambda_z * mean((z - z_prior)^2) /
        sigma_z^2`` per piece that picks the mirror images (Viterbi), mm and dimensionless.
    curl_turns, curl_pitch_deg, curl_radius_mm : a piece is curly if it spans at least
        ``curl_turns`` turns with a pitch angle up to ``curl_pitch_deg`` (a straight line may
        "turn" about itself) and a radius up to ``curl_radius_mm``; the depth of other pieces
        is the prior's. A straight or planar piece can tilt freely, so its depth is hardly
        observable. A bend wider than any curl (a bun's coil, a swept fringe, a flick; curls
        are 2-12 mm, growing by up to half toward the tip, HAIRSTYLES.md) is the hair's
        course, which the structure already carries in 3D: a helix through its projection is
        one guess among many, and one that is 50 mm off in depth turns its whole cluster.
    joint_prior_weight : lambda_z of the prior for curly pieces in the joint fit, against 2D
        residuals in px: small, so that it does not bend observable depth toward the prior.
    g1_weight : weight of the tangent jump at a joint in the joint fit (per unit of
        ``|T_end - T_start|``, against 2D residuals in px).
    c0_weight : weight of the position gap at a joint (and of the root), per px.
    samples : 2D samples per piece (the dictionary's shape length).
    probe_iterations : every start of a piece gets this many LM iterations; only the best
        one goes on to ``piece_iterations``.
    piece_iterations, joint_iterations : Levenberg-Marquardt iterations.
    """

    min_piece_px: float = 30.0
    pieces: int = 6
    split_px: float = 15.0
    merge_rms_px: float = 1.0
    max_turns: float = 6.0
    max_view_deg: float = 3.0
    fallback_rms_px: float = 2.0
    axial_deg: float = 15.0
    prior_sigma_mm: float = 20.0
    prior_weight: float = 1.0
    curl_turns: float = 0.5
    curl_pitch_deg: float = 80.0
    curl_radius_mm: float = 20.0
    joint_prior_weight: float = 0.01
    g1_weight: float = 30.0
    c0_weight: float = 10.0
    samples: int = 32
    probe_iterations: int = 4
    piece_iterations: int = 18
    joint_iterations: int = 8


# ----------------------------------------------------------------------------------------------
# Small batched geometry
# ----------------------------------------------------------------------------------------------


def _rotation(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (B, 3, 3) of rotation vectors ``v (B, 3)`` (Rodrigues, stable at 0)."""
    th = np.sqrt(np.einsum("bi,bi->b", v, v))
    a = np.sinc(th / np.pi)[:, None, None]
    b = (0.5 * np.sinc(th / (2 * np.pi)) ** 2)[:, None, None]
    k = np.zeros(v.shape[:1] + (3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return np.eye(3) + a * k + b * (k @ k)


def _rot(axis: str, angle: np.ndarray) -> np.ndarray:
    """(B, 3, 3) rotations by ``angle (B,)`` rad about +x (the dictionary's axis tilt) or +z
    (in the image plane)."""
    return Rotation.from_euler(axis, np.asarray(angle, dtype=np.float64).reshape(-1, 1)).as_matrix()


def _normalise_shapes(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Similarity normalisation of 2D shapes (§8.4b): start at 0, chord on +x, chord length 1.

    Parameters
    ----------
    xy : (B, M, 2).

    Returns
    -------
    shapes : (B, M, 2).  chord : (B,) length.  angle : (B,) rad, direction of the chord.
    """
    d = xy - xy[:, :1]
    chord_vec = d[:, -1]
    chord = np.hypot(chord_vec[:, 0], chord_vec[:, 1])
    angle = np.arctan2(chord_vec[:, 1], chord_vec[:, 0])
    c, s = np.cos(angle)[:, None], np.sin(angle)[:, None]
    inv = 1.0 / np.maximum(chord, 1e-300)[:, None]
    x = (c * d[..., 0] + s * d[..., 1]) * inv
    y = (-s * d[..., 0] + c * d[..., 1]) * inv
    return np.stack([x, y], axis=-1), chord, angle


# ----------------------------------------------------------------------------------------------
# Pieces: constants, parameters and the compiled kernels (hairgraph.hair.helix_kernels)
# ----------------------------------------------------------------------------------------------


@dataclass
class _PieceData:
    """Constants of B pieces (mm unless stated); parameters are in helix_kernels' layout.

    Every piece lives in its own *view frame*: ``view (B, 3, 3)`` rotates the strands'
    common frame (camera axes, relative to the root) so that the piece's line of sight is
    +z -- the ray through its middle for a pinhole, the optical axis for weak perspective
    (identity) -- and the piece is orthographic in it. Everything else is in that frame.

    q : (B, M, 2) the piece's 2D samples (seen at the prior's depth), uniform in 2D arc
    length.  zp : (B, M) prior depth.  slope : (B, M, 2) ``(dx/dz, dy/dz)`` of each
    sample's line of sight (0 for parallel views).  ell : (B,) 2D length.  spx : (B,) px
    per mm.  origin : (B, 3) the first sample at the prior's depth.  base : (B, 3, 3)
    frames.  view : (B, 3, 3).
    """

    q: np.ndarray
    zp: np.ndarray
    slope: np.ndarray
    ell: np.ndarray
    spx: np.ndarray
    origin: np.ndarray
    base: np.ndarray
    view: np.ndarray

    def samples(self) -> np.ndarray:
        """(B, M, 5) rows ``(x, y, zp, sx, sy)`` for helix_kernels."""
        return np.concatenate([self.q, self.zp[..., None], self.slope], axis=2)

    def take(self, rows: np.ndarray) -> _PieceData:
        return _PieceData(*(getattr(self, f)[rows] for f in _PieceData.__dataclass_fields__))

    def put(self, rows: np.ndarray, other: _PieceData) -> None:
        """Overwrite pieces ``rows`` with ``other``'s."""
        for f in _PieceData.__dataclass_fields__:
            getattr(self, f)[rows] = getattr(other, f)

    def common(self, v: np.ndarray) -> np.ndarray:
        """Vectors ``(B, 3)`` or Jacobians ``(B, 3, k)`` from the view frames to the common
        frame (``view^T v``)."""
        if v.ndim == 2:
            return np.einsum("bji,bj->bi", self.view, v)
        return np.einsum("bji,bjk->bik", self.view, v)


def _dense(x: np.ndarray) -> np.ndarray:
    """(B,) int64 model samples per piece: 32 per turn plus 16, within [24, 224]."""
    return np.clip(np.ceil(32.0 * _turns(x)) + 16, 24, 224).astype(np.int64)


def _turns(x: np.ndarray) -> np.ndarray:
    """(B,) turns spanned by pieces x (B, 9): ``omega * length / 2 pi``."""
    return np.hypot(x[:, 6], x[:, 7]) * np.exp(np.clip(x[:, 8], -20, 20)) / (2 * np.pi)


def _threads(kernel, n: int, *args) -> None:
    """Run ``kernel(*args, lo, hi)`` over ``0:n`` split between the pool's threads."""
    if n == 0:
        return
    if n < 64:
        kernel(*args, 0, n)
        return
    cut = np.linspace(0, n, _WORKERS + 1).astype(np.int64)
    futures = [_POOL.submit(kernel, *args, int(a), int(b)) for a, b in zip(cut[:-1], cut[1:],
                                                                          strict=True)]
    for f in futures:
        f.result()


def _lm_fit(data: _PieceData, x: np.ndarray, free, iterations: int) -> np.ndarray:
    """Levenberg-Marquardt of the pieces against their 2D samples, in place on ``x`` and
    ``data.base`` (the rotation is folded into the base frames); returns the RMS 2D error
    (B,) px."""
    rms = np.empty(len(x))
    _threads(kernels.fit_pieces, len(x), x, data.base, data.ell, data.origin, _dense(x),
             data.samples(), data.spx, np.asarray(free, dtype=np.int64), iterations, rms)
    return rms


def _terms(data: _PieceData, x: np.ndarray, with_jac: bool):
    """Per-piece terms (P, 3M + 12) and, if asked, their Jacobians (P, 3M + 12, 9): see
    ``helix_kernels.piece_terms``."""
    m = data.q.shape[1]
    terms = np.empty((len(x), 3 * m + 12))
    jac = np.empty((len(x), 3 * m + 12, 9) if with_jac else (1, 1, 1))
    _threads(kernels.piece_terms, len(x), x, data.base, data.ell, data.origin, _dense(x),
             data.samples(), data.spx, with_jac, terms, jac)
    return terms, (jac if with_jac else None)


def _points_at(data: _PieceData, x: np.ndarray, fractions: np.ndarray, count=None) -> np.ndarray:
    """(B, G, 3) points of the pieces at 2D-length ``fractions (B, G)`` (sorted)."""
    fr = np.ascontiguousarray(np.broadcast_to(fractions, (len(x), np.shape(fractions)[-1])))
    cnt = np.full(len(x), fr.shape[1], np.int64) if count is None else count
    out = np.zeros(fr.shape + (3,))
    _threads(kernels.piece_points, len(x), x, data.base, data.ell, data.origin, _dense(x), fr,
             cnt, out)
    return out


def _frames(x: np.ndarray, data: _PieceData) -> np.ndarray:
    """(B, 3, 3) start frames (columns N, B, T) of pieces x."""
    return _rotation(x[:, 3:6]) @ data.base


def _curly(x: np.ndarray, ell: np.ndarray, params: HelixFitParams) -> np.ndarray:
    """(B,) bool: pieces spanning ``curl_turns`` turns or more at a pitch angle up to
    ``curl_pitch_deg`` and of radius up to ``curl_radius_mm`` (``ell`` (B,): the pieces' 2D
    lengths, mm, the unit of ``x``'s curvature and torsion)."""
    k, t = np.abs(x[:, 6]), np.abs(x[:, 7])
    steep = t > np.tan(np.radians(params.curl_pitch_deg)) * k
    # r = kappa / (kappa^2 + tau^2) with kappa = k / ell, tau = t / ell
    wide = k * ell > params.curl_radius_mm * (k * k + t * t)
    return (_turns(x) >= params.curl_turns) & ~steep & ~wide


def _rms(r2d: np.ndarray) -> np.ndarray:
    """(B,) RMS point distance of 2D residuals (B, 2M)."""
    r = r2d.reshape(len(r2d), -1, 2)
    return np.sqrt(np.mean(np.sum(r * r, axis=2), axis=1))


# ----------------------------------------------------------------------------------------------
# Dictionary (§8.4b)
# ----------------------------------------------------------------------------------------------

#: Tilt classes of the dictionary starts: |beta| below 35 deg, 35-65, above 65 (a short arc
#: can be a circle seen along its axis or a coil seen from the side; one start each).
_TILT_CLASSES = np.radians([0.0, 35.0, 65.0, 91.0])
_DICTIONARY_AXES = 20  # principal axes of the dictionary shapes used for matching
_PHASES = 6  # start phases of the dictionary (§8.4b has 12; the LM refines the phase)


@dataclass(frozen=True)
class HelixDictionary:
    """Unit-radius helices viewed orthographically, similarity-normalised (ALGORITHMS §8.4b).

    Attributes
    ----------
    shapes : (E, 2M) float32, the normalised 2D shapes (x0, y0, x1, y1, ...), M samples
        uniform in 2D arc length.
    mean : (2M,) float32 and basis : (2M, 20) float32, the shapes' principal axes; matching
        uses the coordinates in them (they keep all but ~0.03 % of the shapes' variance).
    coords : (E, 21) float32, the shapes in that basis as ``(-2 c, |c|^2)``, so that one
        product with a query's ``(q, 1)`` is its squared distance up to ``|q|^2``.
    pitch_angle, turns, phase, tilt : (E,) float64; rad, turns, rad, rad (tilt beta of the
        axis from the view direction about +x: 0 = axis toward the camera).
    handedness : (E,) int8, +1 right, -1 left.
    chord, chord_angle : (E,) length (unit radius) and direction (rad) of the projection's
        chord before normalisation.
    classes : (C + 1,) int64, entries ``classes[c]:classes[c + 1]`` are tilt class c
        (|tilt| < 35, 35-65, > 65 deg).
    """

    shapes: np.ndarray
    mean: np.ndarray
    basis: np.ndarray
    coords: np.ndarray
    pitch_angle: np.ndarray
    turns: np.ndarray
    phase: np.ndarray
    tilt: np.ndarray
    handedness: np.ndarray
    chord: np.ndarray
    chord_angle: np.ndarray
    classes: np.ndarray

    def match(self, queries: np.ndarray, chunk: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Nearest entries (B, C) to normalised queries ``(B, 2M)`` by sum of squared
        distances, one per tilt class (|tilt| < 35, 35-65, >= 65 deg), and their distances
        up to a constant per query (B, C)."""
        q = (np.asarray(queries, dtype=np.float32) - self.mean) @ self.basis
        q = np.concatenate([q, np.ones((len(q), 1), dtype=np.float32)], axis=1)
        out = np.empty((len(q), len(self.classes) - 1), dtype=np.int64)
        dist = np.empty(out.shape, dtype=np.float32)
        for a in range(0, len(q), chunk):
            d = q[a : a + chunk] @ self.coords.T
            for c, (lo, hi) in enumerate(zip(self.classes[:-1], self.classes[1:], strict=True)):
                out[a : a + chunk, c] = lo + np.argmin(d[:, lo:hi], axis=1)
                dist[a : a + chunk, c] = np.take_along_axis(d, out[a : a + chunk, c : c + 1],
                                                            axis=1)[:, 0]
        return out, dist


def _canonical_frames(alpha, phase, hand) -> np.ndarray:
    """Start frames ``[N B T]`` (E, 3, 3) of unit helices ``(cos(p + t), h sin(p + t),
    t tan(alpha))`` about +z at ``t = 0``."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    cp, sp = np.cos(phase), np.sin(phase)
    t = np.stack([-ca * sp, hand * ca * cp, sa], axis=-1)
    n = np.stack([-cp, -hand * sp, np.zeros_like(cp)], axis=-1)
    return np.stack([n, np.cross(t, n), t], axis=-1)


def _unit_helix_params(alpha, turns, hand) -> np.ndarray:
    """Piece parameters (E, 9) of unit-radius helices at ell = 1."""
    x = np.zeros(alpha.shape + (9,))
    ca = np.cos(alpha)
    x[:, 6] = ca * ca
    x[:, 7] = hand * np.sin(alpha) * ca
    x[:, 8] = np.log(2 * np.pi * turns / ca)
    return x


def build_dictionary(samples: int = 32) -> HelixDictionary:
    """The §8.4b dictionary: pitch angle 5..85 deg (11), turns {0.25 .. 3} (7), start phase
    (6; §8.4b has 12, but the LM refines the phase and matching costs half), axis tilt
    -85..85 deg (18), both handednesses: 16,632 helices, minus those whose projection nearly
    closes (chord < 0.2 of its 2D length). Built once per process (cached), in about 0.5 s.
    """
    return _dictionary(int(samples))


@lru_cache(maxsize=4)
def _dictionary(samples: int) -> HelixDictionary:
    grids = np.meshgrid(
        np.radians(np.arange(5.0, 86.0, 8.0)),
        np.array([0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0]),
        np.arange(_PHASES) * (2 * np.pi / _PHASES),
        np.radians(np.arange(-85.0, 86.0, 10.0)),
        np.array([1.0, -1.0]),
        indexing="ij",
    )
    alpha, turns, phase, tilt, hand = (g.ravel() for g in grids)
    n = alpha.size
    data = _PieceData(q=np.zeros((n, samples, 2)), zp=np.zeros((n, samples)),
                      slope=np.zeros((n, samples, 2)), ell=np.ones(n), spx=np.ones(n),
                      origin=np.zeros((n, 3)),
                      base=_rot("x", tilt) @ _canonical_frames(alpha, phase, hand),
                      view=np.broadcast_to(np.eye(3), (n, 3, 3)))
    x = _unit_helix_params(alpha, turns, hand)
    fine = _points_at(data, x, np.linspace(0.0, 1.0, 4 * samples - 3))[..., :2]
    length = np.sum(np.linalg.norm(np.diff(fine, axis=1), axis=2), axis=1)
    shp, chord, angle = _normalise_shapes(fine[:, ::4])
    cls = np.digitize(np.abs(tilt), _TILT_CLASSES[1:-1])
    k = np.flatnonzero(chord >= _MIN_CHORD * length)
    k = k[np.argsort(cls[k], kind="stable")]  # each tilt class one contiguous run
    sh = shp.reshape(n, -1)[k]
    mean = sh.mean(axis=0)
    basis = np.linalg.svd(sh - mean, full_matrices=False)[2][:_DICTIONARY_AXES].T
    c = (sh - mean) @ basis
    coords = np.concatenate([-2.0 * c, np.sum(c * c, axis=1, keepdims=True)], axis=1)
    return HelixDictionary(
        shapes=sh.astype(np.float32), mean=mean.astype(np.float32),
        basis=basis.astype(np.float32), coords=coords.astype(np.float32),
        pitch_angle=alpha[k], turns=turns[k],
        phase=phase[k], tilt=tilt[k], handedness=hand[k].astype(np.int8), chord=chord[k],
        chord_angle=angle[k],
        classes=np.searchsorted(cls[k], np.arange(_TILT_CLASSES.size - 1 + 1)).astype(np.int64),
    )


def _dictionary_starts(data: _PieceData, dictionary: HelixDictionary, best_only: bool = False):
    """Dictionary initialisations of pieces: a list of (base frames (B, 3, 3), parameters
    (B, 9)), one per tilt class (or only the nearest entry of all)."""
    shp, chord, angle = _normalise_shapes(data.q)
    best, dist = dictionary.match(shp.reshape(len(shp), -1))
    if best_only:
        best = np.take_along_axis(best, np.argmin(dist, axis=1)[:, None], axis=1)
    starts = []
    for e in best.T:
        r = chord / dictionary.chord[e]  # radius, mm
        alpha, hand = dictionary.pitch_angle[e], dictionary.handedness[e].astype(np.float64)
        base = (_rot("z", angle - dictionary.chord_angle[e]) @ _rot("x", dictionary.tilt[e])
                @ _canonical_frames(alpha, dictionary.phase[e], hand))
        x = _unit_helix_params(alpha, dictionary.turns[e], hand)
        x[:, 6:8] *= (data.ell / r)[:, None]
        x[:, 8] += np.log(r / data.ell)
        starts.append((base, x))
    return starts


# ----------------------------------------------------------------------------------------------
# Fitting pieces
# ----------------------------------------------------------------------------------------------


@dataclass
class _Curves:
    """The working curves of S strands in the common frame (camera axes, relative to each
    root), uniform in 2D arc length.

    xy : (S, m, 2) mm, ``xy[:, 0] = 0`` (the root).  zp : (S, m) prior depth, mm.
    step : (S,) mm between samples.  spx : (S,) px per mm.  eye : (S, 3) mm, the roots as
    seen from the camera centre (camera frame) for a pinhole; None for parallel views.
    """

    xy: np.ndarray
    zp: np.ndarray
    step: np.ndarray
    spx: np.ndarray
    eye: np.ndarray | None = None


def _span_data(curves: _Curves, spans: np.ndarray, samples: int) -> _PieceData:
    """Pieces ``spans (B, 3)`` = (strand, first, last) grid indices -> their constants, in
    their view frames."""
    s, i0, i1 = spans[:, 0], spans[:, 1], spans[:, 2]
    pos = i0[:, None] + (i1 - i0)[:, None] * np.linspace(0.0, 1.0, samples)[None, :]
    j = np.minimum(np.floor(pos).astype(np.int64), curves.xy.shape[1] - 2)
    w = pos - j
    xy = curves.xy[s[:, None], j] * (1 - w[..., None]) + curves.xy[s[:, None], j + 1] * w[..., None]
    zp = curves.zp[s[:, None], j] * (1 - w) + curves.zp[s[:, None], j + 1] * w
    pts = np.concatenate([xy, zp[..., None]], axis=2)
    view = _views(curves, s, pts)
    local = pts @ np.swapaxes(view, 1, 2)
    slope = np.zeros(local.shape[:2] + (2,))
    if curves.eye is not None:  # lines of sight from the camera centre, in the view frame
        ray = (curves.eye[s, None] + pts) @ np.swapaxes(view, 1, 2)
        slope = ray[..., :2] / ray[..., 2:3]
    return _PieceData(q=local[..., :2], zp=local[..., 2], slope=slope,
                      ell=(i1 - i0) * curves.step[s], spx=curves.spx[s],
                      origin=local[:, 0].copy(),
                      base=np.broadcast_to(np.eye(3), (len(s), 3, 3)).copy(), view=view)


def _view_spread(curves: _Curves, spans: np.ndarray) -> np.ndarray:
    """(B,) deg: how far the rays through a span's first, middle and last samples turn from
    the ray through their mean (0 without an eye)."""
    if curves.eye is None or len(spans) == 0:
        return np.zeros(len(spans))
    s = spans[:, 0]
    at = np.stack([spans[:, 1], (spans[:, 1] + spans[:, 2]) // 2, spans[:, 2]], axis=1)
    pts = curves.eye[s, None] + np.concatenate(
        [curves.xy[s[:, None], at], curves.zp[s[:, None], at, None]], axis=2)
    rays = pts / np.linalg.norm(pts, axis=2, keepdims=True)
    mean = rays.mean(axis=1)
    mean /= np.linalg.norm(mean, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.einsum("bki,bi->bk", rays, mean), -1, 1))).max(1)


def _views(curves: _Curves, strand: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(B, 3, 3) view frames of pieces with common-frame samples ``pts (B, M, 3)``: the
    minimal rotation taking the ray through their mean to +z (identity without an eye)."""
    b = len(strand)
    if curves.eye is None:
        return np.broadcast_to(np.eye(3), (b, 3, 3)).copy()
    ray = curves.eye[strand] + pts.mean(axis=1)
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    axis = np.cross(ray, [0.0, 0.0, 1.0])  # rotate by the angle between ray and +z about it
    sin = np.linalg.norm(axis, axis=1, keepdims=True)
    angle = np.arctan2(sin[:, 0], ray[:, 2])
    return _rotation(axis / np.maximum(sin, 1e-300) * angle[:, None])


_FREE_2D = (0, 1, 3, 4, 5, 6, 7, 8)  # everything but the start depth, which 2D cannot see


def _best_of(data: _PieceData, starts, params: HelixFitParams, give_up: float = np.inf):
    """Fit the starts of every piece (one batch) for ``probe_iterations``, then only the
    best of each piece on to ``piece_iterations`` -- unless that is still worse than
    ``give_up`` px (a candidate that cannot be used anyway).

    Returns
    -------
    base : (B, 3, 3).  x : (B, 9).  rms : (B,) px.
    """
    b, k = len(data.q), len(starts)
    batch = data.take(np.tile(np.arange(b), k))
    batch.base = np.concatenate([st[0] for st in starts])
    x = np.concatenate([st[1] for st in starts])
    x[:, 2] = 0.0
    rms = _lm_fit(batch, x, _FREE_2D, params.probe_iterations).reshape(k, b)
    pick = np.argmin(np.where(np.isfinite(rms), rms, np.inf), axis=0)
    sel = pick * b + np.arange(b)
    best, x, rms = batch.take(sel), x[sel], rms[pick, np.arange(b)]
    go = np.flatnonzero(rms <= give_up)
    more = best.take(go)
    y = x[go]
    rms[go] = _lm_fit(more, y, _FREE_2D, params.piece_iterations - params.probe_iterations)
    x[go], best.base[go] = y, more.base
    return best.base, x, rms


def _continued(target: _PieceData, src: _PieceData, x: np.ndarray, offset, length):
    """Starts for ``target`` pieces from the helices of ``src`` pieces ``x``, run over arc
    lengths ``offset .. offset + length`` (mm, (B,) each; offset < 0 runs back before the
    source's start, offset = its length starts at its end).

    Returns (frames (B, 3, 3), parameters (B, 9)) in the target pieces' view frames and
    scaling.
    """
    frame = _frames(x, src)
    k, t = x[:, 6] / src.ell, x[:, 7] / src.ell
    loc, _ = helix_element(offset, k, t)
    start = src.origin + src.ell[:, None] * x[:, :3] + np.einsum("bij,bj->bi", frame, loc)
    frame = frame @ _rotation(np.stack([0 * k, k * offset, t * offset], axis=1))
    move = target.view @ np.swapaxes(src.view, 1, 2)  # source view -> target view
    start, frame = np.einsum("bij,bj->bi", move, start), move @ frame
    y = np.zeros_like(x)
    y[:, :3] = (start - target.origin) / target.ell[:, None]
    y[:, 6], y[:, 7] = k * target.ell, t * target.ell
    y[:, 8] = np.log(np.maximum(length, 1e-9) / target.ell)
    return frame, y


def _respan(target: _PieceData, src: _PieceData, x: np.ndarray, shift) -> tuple:
    """Starts for ``target`` pieces from the helices of ``src`` pieces ``x`` moved ``shift``
    (B,) mm of 2D length along them and spanning the target's 2D length (at the source's 3D
    per 2D length)."""
    per_2d = _length(x, src) / src.ell
    return _continued(target, src, x, shift * per_2d, target.ell * per_2d)


def _length(x: np.ndarray, data: _PieceData) -> np.ndarray:
    """(B,) arc length of pieces, mm."""
    return data.ell * np.exp(np.clip(x[:, 8], -20, 20))


def _extension_starts(data: _PieceData, fa, fb):
    """Starts for the unions of neighbours a, b (``data``: the unions): a's helix run on
    over b, and b's run back over a, each at its own 3D per 2D length. ``fa``, ``fb``:
    (data, x) of the halves."""
    (da, xa), (db, xb) = fa, fb
    la, lb = _length(xa, da), _length(xb, db)
    ua, ub = la * data.ell / da.ell, lb * data.ell / db.ell
    return [_continued(data, da, xa, 0.0 * la, ua), _continued(data, db, xb, lb - ub, ub)]


class _FitStore:
    """Single-helix fits of spans (strand, first, last), computed in batches and kept."""

    def __init__(self, curves: _Curves, params: HelixFitParams):
        self.curves, self.params = curves, params
        self.row: dict[tuple[int, int, int], int] = {}
        self.base = np.zeros((0, 3, 3))
        self.x = np.zeros((0, 9))
        self.rms = np.zeros(0)
        self.turns = np.zeros(0)

    def fit(self, spans: list[tuple[int, int, int]], halves=None, parents=None) -> None:
        """Fit the spans not yet known, in one batch: from the dictionary (one start per
        tilt class); for unions of two known neighbours (``halves[span]`` = their spans)
        from their helices; for the halves of a known piece (``parents[span]``) from its
        helix and the nearest dictionary entry."""
        todo = sorted({s for s in spans if s not in self.row})
        if not todo:
            return
        p = self.params
        spans_arr = np.array(todo, dtype=np.int64)
        data = _span_data(self.curves, spans_arr, p.samples)
        give_up = np.inf
        if halves is not None:  # a union: its halves' helices, run over it
            parts = [halves[s] for s in todo]
            starts = _extension_starts(data, self.data([a for a, _ in parts]),
                                       self.data([b for _, b in parts]))
            give_up = 3.0 * p.merge_rms_px  # it merges only below merge_rms_px
        elif parents is not None:
            up = [parents[s] for s in todo]
            shift = (spans_arr[:, 1] - np.array([u[1] for u in up])) * self.curves.step[
                spans_arr[:, 0]]
            starts = [_respan(data, *self.data(up), shift)]
            starts += _dictionary_starts(data, build_dictionary(p.samples), best_only=True)
        else:
            starts = _dictionary_starts(data, build_dictionary(p.samples))
        base, x, rms = _best_of(data, starts, p, give_up)
        for i, key in enumerate(todo):
            self.row[key] = len(self.rms) + i
        self.base = np.concatenate([self.base, base])
        self.x = np.concatenate([self.x, x])
        self.rms = np.concatenate([self.rms, rms])
        self.turns = np.concatenate([self.turns, _turns(x)])

    def data(self, spans) -> tuple[_PieceData, np.ndarray]:
        """(piece data with fitted frames, parameters) of known spans."""
        rows = np.array([self.row[s] for s in spans], dtype=np.int64)
        d = _span_data(self.curves, np.array(spans, dtype=np.int64).reshape(-1, 3),
                       self.params.samples)
        d.base = self.base[rows]
        return d, self.x[rows]

    def union_bound(self, a: tuple[int, int, int], b: tuple[int, int, int]) -> float:
        """Lower bound (px) of the RMS of one helix over neighbours a and b: restricted to
        either half it is a helix on that half, so no better than the half's own fit."""
        ea, eb = self.rms[self.row[a]], self.rms[self.row[b]]
        la, lb = a[2] - a[1], b[2] - b[1]
        return float(np.sqrt((la * ea * ea + lb * eb * eb) / (la + lb)))

    def merge_cost(self, key: tuple[int, int, int]) -> float:
        """RMS (px) of one helix over a span: inf if unknown or it spans too many turns."""
        i = self.row.get(key)
        if i is None or self.turns[i] > self.params.max_turns:
            return np.inf
        return float(self.rms[i])


# ----------------------------------------------------------------------------------------------
# Segmentation (§8.4a)
# ----------------------------------------------------------------------------------------------


def _curvature_extrema(xy: np.ndarray, sigma: float) -> np.ndarray:
    """Indices of local maxima of |curvature| of a smoothed polyline ``xy (m, 2)``."""
    sm = gaussian_filter1d(xy, sigma, axis=0, mode="nearest")
    d1 = np.gradient(sm, axis=0)
    d2 = np.gradient(d1, axis=0)
    k = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.maximum(
        np.sum(d1 * d1, axis=1) ** 1.5, 1e-300)
    inner = (k[1:-1] >= k[:-2]) & (k[1:-1] > k[2:])
    return np.flatnonzero(inner) + 1


def _snap(cuts: np.ndarray, extrema: np.ndarray, window: float, last: int) -> np.ndarray:
    """Move interior cuts to the nearest extremum within ``window`` grid steps, keeping at
    least ``_MIN_STEPS`` steps between cuts."""
    out = cuts.copy()
    for i in range(1, len(cuts) - 1):
        if extrema.size:
            e = extrema[np.argmin(np.abs(extrema - cuts[i]))]
            if abs(e - cuts[i]) <= window:
                out[i] = e
        out[i] = min(max(out[i], out[i - 1] + _MIN_STEPS), last - _MIN_STEPS)
    return np.unique(out)


def _split_closed(xy: np.ndarray, cuts: list[int]) -> list[int]:
    """Halve pieces whose 2D chord is below ``_MIN_CHORD`` of their length (nearly closed
    loops cannot be similarity-normalised)."""
    out = [cuts[0]]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        chord = np.linalg.norm(xy[b] - xy[a])
        length = np.sum(np.linalg.norm(np.diff(xy[a : b + 1], axis=0), axis=1))
        if chord < _MIN_CHORD * length and b - a >= 2 * _MIN_STEPS:
            out.extend(_split_closed(xy, [a, (a + b) // 2, b])[1:])
        else:
            out.append(b)
    return out


def _initial_cuts(xy: np.ndarray, extrema: np.ndarray, step_px: float,
                  params: HelixFitParams) -> list[int]:
    """Initial cut indices (first 0, last m - 1) of one strand's 2D grid curve.

    Pieces are ``max(min_piece_px, L_2D / pieces)`` long (§8.4a), or about two turns of the
    curl where the curvature extrema are closer (4 x their median spacing); the cuts move
    onto the curvature ``extrema`` where possible (there the 3D tangent leaves the image
    plane most, which is what tells a piece's mirror image from its neighbour's)."""
    last = len(xy) - 1
    length = last * step_px
    piece = length / params.pieces
    if extrema.size >= 3:  # about two turns of a curl (two extrema per turn)
        piece = min(piece, 4.0 * np.median(np.diff(extrema)) * step_px)
    piece = max(params.min_piece_px, piece)
    count = max(1, int(round(length / piece)))
    cuts = np.round(np.linspace(0, last, count + 1)).astype(np.int64)
    if count > 1:
        cuts = _snap(cuts, extrema, 0.25 * last / count, last)
    return _split_closed(xy, [int(c) for c in cuts])


def _split_point(extrema: np.ndarray, a: int, b: int, least: float) -> int | None:
    """Where to halve the piece a..b: the curvature extremum nearest its middle within the
    middle half, else the middle; None if a half would be shorter than ``least`` steps."""
    mid = (a + b) // 2
    inner = extrema[(extrema >= a + (b - a) / 4) & (extrema <= b - (b - a) / 4)]
    if inner.size:
        mid = int(inner[np.argmin(np.abs(inner - mid))])
    return mid if min(mid - a, b - mid) >= least else None


def _split_round(store: _FitStore, pieces: list[list[tuple[int, int]]], extrema) -> bool:
    """Halve every piece fitted worse than epsilon (or seen over more than
    ``max_view_deg``) whose halves are at least ``split_px`` long (at a curvature extremum
    where possible), in every strand at once; fit the halves. True if anything was split."""
    p = store.params
    todo, parents = [], {}
    for s, piece in enumerate(pieces):
        out = []
        least = max(p.split_px / (store.curves.step[s] * store.curves.spx[s]), _MIN_STEPS)
        spans = np.array([(s, a, b) for a, b in piece], dtype=np.int64).reshape(-1, 3)
        wide = _view_spread(store.curves, spans) > p.max_view_deg
        for (a, b), too_wide in zip(piece, wide, strict=True):
            mid = None
            if too_wide or store.rms[store.row[(s, a, b)]] > p.merge_rms_px:
                mid = _split_point(extrema[s], a, b, least)
            if mid is None:
                out.append((a, b))
                continue
            out += [(a, mid), (mid, b)]
            todo += [(s, a, mid), (s, mid, b)]
            parents[(s, a, mid)] = parents[(s, mid, b)] = (s, a, b)
        pieces[s] = out
    store.fit(todo, parents=parents)
    return bool(todo)


def _merge_round(store: _FitStore, pieces: list[list[tuple[int, int]]]) -> bool:
    """One round of greedy merging, in every strand at once: each neighbour pair whose
    merged fit is below epsilon and lower than both its neighbouring pairs' merges."""
    eps = store.params.merge_rms_px
    halves = {(s, p[i][0], p[i + 1][1]): ((s, *p[i]), (s, *p[i + 1]))
              for s, p in enumerate(pieces) for i in range(len(p) - 1)}
    halves = {u: h for u, h in halves.items() if store.union_bound(*h) < eps}
    if halves and store.curves.eye is not None:
        wide = _view_spread(store.curves, np.array(list(halves), dtype=np.int64))
        halves = {u: h for (u, h), w in zip(halves.items(), wide, strict=True)
                  if w <= store.params.max_view_deg}
    store.fit(list(halves), halves)
    merged = False
    for s, p in enumerate(pieces):
        cost = [store.merge_cost((s, p[i][0], p[i + 1][1])) for i in range(len(p) - 1)]
        out, i = [], 0
        while i < len(p):
            c = cost[i] if i < len(cost) else np.inf
            left = cost[i - 1] if i >= 1 else np.inf
            right = cost[i + 1] if i + 1 < len(cost) else np.inf
            if c < eps and c < left and c <= right:
                out.append((p[i][0], p[i + 1][1]))
                i += 2
                merged = True
            else:
                out.append(p[i])
                i += 1
        pieces[s] = out
    return merged


def _segment(curves: _Curves, params: HelixFitParams, ok: np.ndarray):
    """Pieces of every strand with ``ok``, and their fits.

    Returns
    -------
    spans : (P, 3) int64 (strand, first, last) grid indices, strand-major and root first.
    data : _PieceData with the fitted frames.  x : (P, 9).  rms : (P,) px.
    """
    pieces, extrema = [], []
    for s in range(len(curves.xy)):
        step_px = curves.step[s] * curves.spx[s]
        extrema.append(_curvature_extrema(curves.xy[s], sigma=max(1.0, 2.0 / max(step_px, 1e-9))))
        if not ok[s]:
            pieces.append([])
            continue
        cuts = _initial_cuts(curves.xy[s], extrema[s], step_px, params)
        pieces.append(list(zip(cuts[:-1], cuts[1:], strict=True)))
    store = _FitStore(curves, params)
    store.fit([(s, a, b) for s, p in enumerate(pieces) for a, b in p])
    while _split_round(store, pieces, extrema):
        pass
    while _merge_round(store, pieces):
        pass
    keys = [(s, a, b) for s, p in enumerate(pieces) for a, b in p]
    spans = np.array(keys, dtype=np.int64).reshape(-1, 3)
    data, x = store.data(keys)
    return spans, data, x.copy(), store.rms[[store.row[k] for k in keys]]


# ----------------------------------------------------------------------------------------------
# Chaining (§8.4c)
# ----------------------------------------------------------------------------------------------


@dataclass
class _Chain:
    """The pieces of all strands, flat (P,) and as a padded table.

    spans : (P, 3) (strand, first, last).  table : (S, K) flat piece index or -1.
    data : _PieceData of the pieces.  x : (P, 9) parameters.  curly : (P,) bool, pieces
    that are curly (:func:`_curly`; the others take the prior's depth).
    """

    spans: np.ndarray
    table: np.ndarray
    data: _PieceData
    x: np.ndarray
    curly: np.ndarray | None = None  # set once the interpretations are chosen

    @property
    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Flat indices (a, b) of consecutive pieces of the same strand."""
        a, b = self.table[:, :-1].ravel(), self.table[:, 1:].ravel()
        keep = (a >= 0) & (b >= 0)
        return a[keep], b[keep]


def _piece_table(spans: np.ndarray, strands: int) -> np.ndarray:
    """(S, K) padded table of flat piece indices (root first), -1 for no piece."""
    counts = np.bincount(spans[:, 0], minlength=strands)
    table = np.full((strands, max(1, counts.max(initial=0))), -1, dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    slot = np.arange(len(spans)) - start[spans[:, 0]]
    table[spans[:, 0], slot] = np.arange(len(spans))
    return table


@dataclass
class _Terms:
    """Split view of ``helix_kernels.piece_terms`` rows: r2d (P, 2M) px, z (P, M) mm,
    start, end, t_start, t_end (P, 3); each with a trailing (..., 9) Jacobian if given."""

    r2d: np.ndarray
    z: np.ndarray
    start: np.ndarray
    end: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray

    @classmethod
    def split(cls, rows: np.ndarray, m: int) -> _Terms:
        o = 3 * m
        return cls(rows[:, : 2 * m], rows[:, 2 * m : o], rows[:, o : o + 3],
                   rows[:, o + 3 : o + 6], rows[:, o + 6 : o + 9], rows[:, o + 9 : o + 12])

    def common(self, data: _PieceData) -> _Terms:
        """The points and tangents (or their Jacobians) in the common frame."""
        return replace(self, **{f: data.common(getattr(self, f))
                                for f in ("start", "end", "t_start", "t_end")})


def _mirrored(data: _PieceData, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mirror images of pieces through the plane z = their start depth: (frames, x)."""
    frame = _frames(x, data)
    # M F p(kappa, tau) = (M F D) p(kappa, -tau), M = diag(1, 1, -1), D = diag(1, -1, 1).
    y = x.copy()
    y[:, 3:6] = 0.0
    y[:, 7] *= -1.0
    return np.diag([1.0, 1.0, -1.0]) @ frame @ np.diag([1.0, -1.0, 1.0]), y


@dataclass
class _Candidates:
    """Interpretations of every piece: its own fit, its predecessor's helix continued into
    it, its successor's continued back over it. base (C, P, 3, 3), x (C, P, 9), rms (C, P)
    px (inf where there is no such neighbour)."""

    base: np.ndarray
    x: np.ndarray
    rms: np.ndarray


def _alternatives(chain: _Chain, rms: np.ndarray, params: HelixFitParams) -> _Candidates:
    """Fit the neighbours' continuations of every piece (2D, one batch) next to its own."""
    d, x = chain.data, chain.x
    length = _length(x, d)
    a, b = chain.pairs
    # a's helix on into b; b's helix back over a (each at its own 3D per 2D length).
    lb, la = length[a] * d.ell[b] / d.ell[a], length[b] * d.ell[a] / d.ell[b]
    fwd = _continued(d.take(b), d.take(a), x[a], length[a], lb)
    back = _continued(d.take(a), d.take(b), x[b], -la, la)
    target = np.concatenate([b, a])
    data = d.take(target)
    start = (np.concatenate([fwd[0], back[0]]), np.concatenate([fwd[1], back[1]]))
    base_c, y, fit = _best_of(data, [start], params, give_up=params.fallback_rms_px)
    data.base = base_c
    c = len(a)
    base = np.broadcast_to(d.base, (3,) + d.base.shape).copy()
    xs = np.broadcast_to(x, (3,) + x.shape).copy()
    r = np.full((3, len(x)), np.inf)
    r[0] = rms
    for k, rows in ((1, slice(0, c)), (2, slice(c, 2 * c))):
        base[k, target[rows]] = data.base[rows]
        xs[k, target[rows]] = y[rows]
        r[k, target[rows]] = fit[rows]
    return _Candidates(base, xs, r)


def _state_terms(chain: _Chain, cand: _Candidates, params: HelixFitParams):
    """Per piece and state (candidate c, mirror m; state 2c + m): unary cost (P, 2C) and
    start / end tangents (P, 2C, 3), and whether the state is curly (P, 2C)."""
    n_c, p = cand.rms.shape
    m = chain.data.q.shape[1]
    dzp = chain.data.zp - chain.data.zp[:, :1]
    eps2 = max(params.merge_rms_px, 1e-3) ** 2
    unary = np.empty((p, 2 * n_c))
    ts, te = np.empty((p, 2 * n_c, 3)), np.empty((p, 2 * n_c, 3))
    curly = np.empty((p, 2 * n_c), dtype=bool)
    best = np.min(cand.rms, axis=0) ** 2
    for c in range(n_c):
        data = replace(chain.data, base=cand.base[c])
        rows, _ = _terms(data, cand.x[c], False)
        tm = _Terms.split(rows, m)
        z = tm.z - tm.start[:, 2:3]
        for k, sign in enumerate((1.0, -1.0)):
            prior = np.mean((sign * z - dzp) ** 2, axis=1) / params.prior_sigma_mm**2
            fit = (cand.rms[c] ** 2 - best) / eps2
            unary[:, 2 * c + k] = np.where(np.isfinite(fit), fit + params.prior_weight * prior,
                                           np.inf)
            ts[:, 2 * c + k] = data.common(tm.t_start * [1.0, 1.0, sign])
            te[:, 2 * c + k] = data.common(tm.t_end * [1.0, 1.0, sign])
            curly[:, 2 * c + k] = _curly(cand.x[c], chain.data.ell, params)
    return unary, ts, te, curly


def _choose_states(chain: _Chain, cand: _Candidates, params: HelixFitParams) -> np.ndarray:
    """Viterbi over the pieces of each strand (§8.4c, with interpretations): the state
    (P,) of each piece minimising the unary costs (2D fit above the best interpretation's,
    in epsilon^2; the depth prior ``lambda_z mean (z - z_prior)^2 / sigma_z^2`` on depths
    relative to the piece start) plus the tangent angle (rad) at every joint of two curly
    pieces."""
    unary, ts, te, curly = _state_terms(chain, cand, params)
    t = chain.table
    cost = unary[t[:, 0]]
    back = np.zeros(t.shape + (unary.shape[1],), dtype=np.int64)
    for j in range(1, t.shape[1]):
        a, b = t[:, j - 1], t[:, j]
        live = b >= 0
        cosang = np.clip(np.einsum("sai,sbi->sab", te[a], ts[b]), -1.0, 1.0)
        both = curly[a][:, :, None] & curly[b][:, None, :]
        total = cost[:, :, None] + np.where(both, np.arccos(cosang), 0.0)  # (S, from, to)
        back[:, j] = np.argmin(total, axis=1)
        cost = np.where(live[:, None], np.min(total, axis=1) + unary[b], cost)
    return _backtrack(cost, back, t)


def _backtrack(cost: np.ndarray, back: np.ndarray, table: np.ndarray) -> np.ndarray:
    """State per flat piece from the Viterbi tables."""
    states = np.zeros(int(table.max(initial=-1)) + 1, dtype=np.int64)
    state = np.argmin(cost, axis=1)
    count = np.sum(table >= 0, axis=1)
    rows = np.arange(len(table))
    for j in range(table.shape[1] - 1, -1, -1):
        live = j < count
        states[table[live, j]] = state[live]
        state = np.where(live & (j > 0), back[rows, j, state], state)
    return states


def _apply_states(chain: _Chain, cand: _Candidates, states: np.ndarray) -> None:
    """Set every piece to its chosen interpretation and mirror image."""
    idx = np.arange(len(states))
    c, flip = states // 2, states % 2 == 1
    chain.data.base = cand.base[c, idx].copy()
    chain.x = cand.x[c, idx].copy()
    f = np.flatnonzero(flip)
    base, x = _mirrored(chain.data.take(f), chain.x[f])
    chain.data.base[f], chain.x[f] = base, x


_SHIFTS = (-8, -4, -2, 0, 2, 4, 8)  # grid steps tried for a boundary between two hands


def _refine_boundaries(chain: _Chain, curves: _Curves, params: HelixFitParams) -> None:
    """Move the boundaries where two curly pieces change handedness to where their helices
    meet best (in place).

    The 2D fit alone cannot place such a boundary (a few px of the other hand are absorbed
    by either piece), but tangent continuity can: for each shift in ``_SHIFTS`` both pieces
    are refitted from their own helices, and the shift with the smallest angle between
    the end tangent of one and the start tangent of the next (the better of the two mirror
    images) plus the 2D misfit ``(rms_a^2 + rms_b^2) / epsilon^2`` wins.
    """
    a, b = chain.pairs
    sel = chain.curly[a] & chain.curly[b] & (chain.x[a, 7] * chain.x[b, 7] < 0)
    a, b = a[sel], b[sel]
    if a.size == 0:
        return
    cut = chain.spans[b, 1].copy()
    shifts = np.array(_SHIFTS)
    score = np.full((shifts.size, a.size), np.inf)
    for i, c in enumerate(cut[None, :] + shifts[:, None]):
        ok = (c - chain.spans[a, 1] >= _MIN_STEPS) & (chain.spans[b, 2] - c >= _MIN_STEPS)
        score[i, ok] = _shifted(chain, curves, a[ok], b[ok], c[ok], params)[4]
    best = cut + shifts[np.argmin(score, axis=0)]
    da, xa, db, xb, _ = _shifted(chain, curves, a, b, best, params)
    chain.spans[a, 2] = chain.spans[b, 1] = best
    chain.data.put(a, da)
    chain.data.put(b, db)
    chain.x[a], chain.x[b] = xa, xb


def _shifted(chain: _Chain, curves: _Curves, a, b, cut, params: HelixFitParams):
    """Neighbours a, b refitted with their boundary at grid indices ``cut``, each from its
    own helix re-spanned (a keeps its start; b's start moves along its helix).

    Returns (data_a, x_a, data_b, x_b, score (J,)), the score as in
    :func:`_refine_boundaries`.
    """
    d, s = chain.data, chain.spans[a, 0]
    eps2 = max(params.merge_rms_px, 1e-3) ** 2
    fits, misfit = [], 0.0
    for src, spans in ((a, np.stack([s, chain.spans[a, 1], cut], axis=1)),
                       (b, np.stack([s, cut, chain.spans[b, 2]], axis=1))):
        target = _span_data(curves, spans, params.samples)
        shift = (spans[:, 1] - chain.spans[src, 1]) * curves.step[s]
        start = _respan(target, d.take(src), chain.x[src], shift)
        target.base, x, rms = _best_of(target, [start], params)
        fits.append((target, x))
        misfit = misfit + rms**2 / eps2
    (da, xa), (db, xb) = fits
    te = _Terms.split(_terms(da, xa, False)[0], params.samples).t_end
    ts = _Terms.split(_terms(db, xb, False)[0], params.samples).t_start
    cos = np.maximum(np.sum(te * ts, axis=1), np.sum(te * ts * [1.0, 1.0, -1.0], axis=1))
    return da, xa, db, xb, np.arccos(np.clip(cos, -1.0, 1.0)) + misfit


def _chain_depths(chain: _Chain) -> None:
    """C0 in depth: each piece starts at the previous piece's end depth (in its own view),
    the first at the prior's."""
    t = chain.table
    m = chain.data.q.shape[1]
    chain.x[t[t[:, 0] >= 0, 0], 2] = 0.0  # the first sample of a strand is its root: 0
    for j in range(1, t.shape[1]):
        p = t[:, j]
        live = p >= 0
        prev, cur = t[live, j - 1], p[live]
        rows, _ = _terms(chain.data.take(prev), chain.x[prev], False)
        end = chain.data.take(prev).common(_Terms.split(rows, m).end)
        here = chain.data.take(cur)
        z = np.einsum("bj,bj->b", here.view[:, 2], end)  # the end's depth in this view
        chain.x[cur, 2] = (z - here.origin[:, 2]) / here.ell


# ----------------------------------------------------------------------------------------------
# Joint refinement of the chains (§8.4c)
# ----------------------------------------------------------------------------------------------


def _joint_rows(chain: _Chain, x, params: HelixFitParams, with_jac: bool):
    """Piece rows (2D fit in px, depth prior) and the joint quantities of the chain.

    Returns
    -------
    piece : (P, 3M) residuals (each piece in its view frame).  ends : _Terms of the values
    (points and tangents in the common frame).  jp : (P, 3M, 9) and jends (_Terms of
    Jacobians) when ``with_jac``, else None.
    """
    m = chain.data.q.shape[1]
    rows, jac = _terms(chain.data, x, with_jac)
    weight = np.where(chain.curly, params.joint_prior_weight, params.prior_weight)
    wz = (np.sqrt(weight / m) / params.prior_sigma_mm)[:, None]
    val = _Terms.split(rows, m)
    piece = np.concatenate([val.r2d, wz * (val.z - chain.data.zp)], axis=1)
    if not with_jac:
        return piece, val.common(chain.data), None, None
    d = _Terms.split(jac, m)
    jp = np.concatenate([d.r2d, wz[..., None] * d.z], axis=1)
    return piece, val.common(chain.data), jp, d.common(chain.data)


def _pair_rows(val: _Terms, d: _Terms | None, chain: _Chain, params: HelixFitParams):
    """Residuals (J, 6) at the joints a -> b (``chain.pairs``): C0 gap (px) and tangent
    jump; with Jacobians (J, 6, 9) by the parameters of a and of b when ``d`` is given.
    A joint with a piece that is not curly keeps only its 2D gap (that piece's depth and
    tangent out of the image plane are the prior's, not its helix's)."""
    a, b = chain.pairs
    both = (chain.curly[a] & chain.curly[b]).astype(np.float64)[:, None]
    wc = params.c0_weight * chain.data.spx[a, None] * np.concatenate(
        [np.ones_like(both), np.ones_like(both), both], axis=1)
    g1 = params.g1_weight * both
    r = np.concatenate([wc * (val.end[a] - val.start[b]), g1 * (val.t_end[a] - val.t_start[b])],
                       axis=1)
    if d is None:
        return r, None, None
    ja = np.concatenate([wc[..., None] * d.end[a], g1[..., None] * d.t_end[a]], axis=1)
    jb = -np.concatenate([wc[..., None] * d.start[b], g1[..., None] * d.t_start[b]], axis=1)
    return r, ja, jb


def _joint_cost(chain: _Chain, x, params) -> np.ndarray:
    """(S,) total joint cost of each strand."""
    piece, val, _, _ = _joint_rows(chain, x, params, False)
    cost = np.zeros(len(chain.table))
    strand = chain.spans[:, 0]
    np.add.at(cost, strand, np.einsum("pr,pr->p", piece, piece))
    a, _ = chain.pairs
    r, _, _ = _pair_rows(val, None, chain, params)
    np.add.at(cost, strand[a], np.einsum("jr,jr->j", r, r))
    first = chain.table[:, 0]
    root = params.c0_weight * chain.data.spx[first, None] * val.start[first]
    return cost + np.where(first >= 0, np.einsum("si,si->s", root, root), 0.0)


def _normal_equations(chain: _Chain, x, params: HelixFitParams):
    """Block-tridiagonal normal equations of every strand (9 x 9 blocks per piece).

    Returns
    -------
    diag : (S, K, 9, 9).  upper : (S, K - 1, 9, 9), block (k, k + 1).  g : (S, K, 9).
    Padding slots get identity diagonal blocks and zeros.
    """
    piece, val, jp, d = _joint_rows(chain, x, params, True)
    t = chain.table
    s_count, k = t.shape
    live = t >= 0
    slot = np.zeros(len(chain.spans), dtype=np.int64)
    slot[t[live]] = np.nonzero(live)[1]
    strand = chain.spans[:, 0]
    diag = np.zeros((s_count, k, 9, 9))
    upper = np.zeros((s_count, max(k - 1, 0), 9, 9))
    g = np.zeros((s_count, k, 9))
    diag[strand, slot] += _gram(jp, jp)
    g[strand, slot] += _gram(jp, piece[..., None])[..., 0]
    a, b = chain.pairs
    r, ja, jb = _pair_rows(val, d, chain, params)
    sa, ka, kb = strand[a], slot[a], slot[b]
    diag[sa, ka] += _gram(ja, ja)
    diag[sa, kb] += _gram(jb, jb)
    upper[sa, ka] = _gram(ja, jb)
    g[sa, ka] += _gram(ja, r[..., None])[..., 0]
    g[sa, kb] += _gram(jb, r[..., None])[..., 0]
    first = t[live[:, 0], 0]
    wc = (params.c0_weight * chain.data.spx[first])[:, None]
    jr = wc[..., None] * d.start[first]
    diag[live[:, 0], 0] += _gram(jr, jr)
    g[live[:, 0], 0] += _gram(jr, (wc * val.start[first])[..., None])[..., 0]
    diag[~live] = np.eye(9)
    return diag, upper, g


def _gram(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Stacked ``a^T b``: (n, r, i), (n, r, j) -> (n, i, j)."""
    return np.swapaxes(a, 1, 2) @ b


def _block_tridiagonal_step(diag, upper, g, lam, count=None) -> np.ndarray:
    """Marquardt step ``-(A + lam diag(A) + eps I)^-1 g`` of block-tridiagonal symmetric
    positive (semi-)definite systems, batched over strands: block LDL^T (block Thomas)
    elimination, (S, K, 9) -> (S, K, 9). ``count (S,)``: blocks actually used per strand
    (the rest is padding, left at 0; default all)."""
    s_count, k = diag.shape[:2]
    count = np.full(s_count, k) if count is None else count
    dg = np.einsum("skii->ski", diag)
    eps = 1e-12 * np.maximum(dg.max(axis=(1, 2)), 1e-300)
    dm = diag.copy()
    idx = np.arange(9)
    dm[:, :, idx, idx] += lam[:, None, None] * dg + eps[:, None, None]
    y = -g.copy()
    for j in range(1, k):
        r = np.flatnonzero(count > j)  # strands with a block j
        # L = U_{j-1}^T D'_{j-1}^{-1};  D'_j -= L U_{j-1};  y_j -= L y_{j-1}
        rhs = np.concatenate([upper[r, j - 1], y[r, j - 1, :, None]], axis=2)
        sol = np.linalg.solve(dm[r, j - 1], rhs)
        ut = np.swapaxes(upper[r, j - 1], 1, 2)
        dm[r, j] -= ut @ sol[:, :, :9]
        y[r, j] -= (ut @ sol[:, :, 9:])[..., 0]
    out = np.zeros_like(y)
    for j in range(k - 1, -1, -1):
        r = np.flatnonzero(count > j)
        rhs = y[r, j]
        if j < k - 1:
            rhs = rhs - (upper[r, j] @ out[r, j + 1, :, None])[..., 0]
        out[r, j] = np.linalg.solve(dm[r, j], rhs[..., None])[..., 0]
    return out


def _refine_chains(chain: _Chain, params: HelixFitParams) -> None:
    """Joint Levenberg-Marquardt over all pieces of every strand (in place on chain.x)."""
    t = chain.table
    live = t >= 0
    cost = _joint_cost(chain, chain.x, params)
    lam = np.full(len(t), 1e-3)
    for _ in range(params.joint_iterations):
        chain.data.base = _frames(chain.x, chain.data)  # derivatives at the identity rotation
        chain.x[:, 3:6] = 0.0
        step = _block_tridiagonal_step(*_normal_equations(chain, chain.x, params), lam,
                                       np.sum(live, axis=1))
        xn = chain.x.copy()
        xn[t[live]] += step[live]
        cn = _joint_cost(chain, xn, params)
        better = cn < cost
        take = better[chain.spans[:, 0]]
        chain.x[take] = xn[take]
        gain = (cost - cn) / np.maximum(cost, 1e-300)
        cost = np.where(better, cn, cost)
        lam = np.where(better, np.maximum(lam / 5.0, 1e-9), lam * 5.0)
        if np.all(~better | (gain < 1e-6)):
            break


# ----------------------------------------------------------------------------------------------
# Assembly (§8.4d, e)
# ----------------------------------------------------------------------------------------------


def _piece_fallback(chain: _Chain, rms: np.ndarray, params: HelixFitParams) -> np.ndarray:
    """(P,) bool: pieces whose depth is the prior's: not curly (§8.5), fitted worse than
    ``fallback_rms_px`` or seen nearly along their axis (§8.4d)."""
    axis = _piece_axes(chain.x, chain.data)
    axial = np.abs(axis[:, 2]) > np.cos(np.radians(params.axial_deg))
    return ~chain.curly | (rms > params.fallback_rms_px) | axial


def _piece_axes(x, data: _PieceData) -> np.ndarray:
    """(P, 3) unit axes in the view frames (the direction each helix advances along; the
    tangent if straight)."""
    frame = _frames(x, data)
    k, t = x[:, 6], x[:, 7]
    w = np.hypot(k, t)
    darboux = (k[:, None] * frame[:, :, 1] + t[:, None] * frame[:, :, 2]) / np.maximum(
        w, 1e-300)[:, None]
    darboux *= np.where(t < 0, -1.0, 1.0)[:, None]
    return np.where((w > 1e-12)[:, None], darboux, frame[:, :, 2])


def _assemble(curves: _Curves, chain: _Chain, fallback: np.ndarray) -> np.ndarray:
    """The fitted strands on the 2D grid, (S, m, 3) mm in the common frame, root at 0
    (§8.4e: S_f = (q, z)).

    The depth is the running sum of the depth steps of each grid step's piece (of the prior,
    for a fallback piece), so it is C0 by construction; each sample keeps its own line of
    sight, moved to that depth (for a parallel view: the input 2D point itself).
    """
    inc = np.zeros(curves.zp.shape)
    inc[:, 1:] = np.diff(curves.zp, axis=1)
    fit = np.flatnonzero(~fallback)
    if fit.size:
        s, i0, i1 = chain.spans[fit].T
        span = i1 - i0
        g = np.arange(span.max() + 1)
        fr = np.minimum(g[None, :] / span[:, None], 1.0)
        data = chain.data.take(fit)
        at = _points_at(data, chain.x[fit], fr, span + 1) @ data.view  # common frame
        d = np.diff(at[..., 2], axis=1)  # (F, G - 1) depth steps along each piece
        step = g[None, :-1] < span[:, None]
        rows = np.broadcast_to(s[:, None], step.shape)[step]
        cols = (i0[:, None] + 1 + g[None, :-1])[step]
        inc[rows, cols] = d[step]
    z = np.cumsum(inc, axis=1)
    xy = curves.xy + (z - curves.zp)[..., None] * _sight(curves.eye, curves.xy, curves.zp)
    return np.concatenate([xy, z[..., None]], axis=2)


def _sight(eye, xy: np.ndarray, zp: np.ndarray) -> np.ndarray:
    """(S, m, 2) slopes ``(dx/dz, dy/dz)`` of the lines of sight through root-relative points
    ``(xy, zp)`` (common frame) from the camera centre; 0 without an eye (parallel)."""
    if eye is None:
        return np.zeros(xy.shape)
    ray = np.concatenate([xy, zp[..., None]], axis=-1) + eye[:, None]
    return ray[..., :2] / ray[..., 2:3]


def _strand_rms(chain: _Chain, rms: np.ndarray, strands: int) -> np.ndarray:
    """(S,) px: the RMS 2D misfit of each strand's helices (weighted by 2D length)."""
    s = chain.spans[:, 0]
    ell = chain.data.ell
    num = np.bincount(s, ell * rms**2, minlength=strands)
    den = np.bincount(s, ell, minlength=strands)
    return np.sqrt(num / np.maximum(den, 1e-300))


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class HelixPieces:
    """Per-piece helix parameters of all strands, flat over pieces (CSR by strand).

    Positions and directions are in the frame the caller asked for (frame H from
    :func:`fit_helices`, orthographic camera-plane mm from :func:`fit_orthographic`).

    Attributes
    ----------
    offsets : (S + 1,) int64; strand i's pieces are ``offsets[i]:offsets[i + 1]``, root first.
    strand : (P,) int64.
    span : (P, 2) float64, where the piece starts and ends as fractions of the strand's
        projected (2D) length.
    start : (P, 3) mm, the piece's first point.
    frame : (P, 3, 3) start frame, columns (normal, binormal, tangent).
    curvature : (P,) 1/mm, >= 0.  torsion : (P,) 1/mm, signed (> 0 right handed).
    length : (P,) mm of arc.
    radius : (P,) mm.  pitch : (P,) mm of axis per turn (0 for a circle or a line).
    pitch_angle : (P,) deg, ``atan(|torsion| / curvature)``: 0 a circle, 90 a straight line.
    handedness : (P,) int8, +1 right, -1 left.  turns : (P,) turns spanned.
    axis : (P, 3) unit vector the helix advances along (the tangent for a straight piece).
    phase : (P,) rad, angle of the start point about the axis, from the component of +x
        perpendicular to the axis (+y if the axis is along x) toward ``axis x that``.
    rms_px : (P,) 2D fit error, px.
    fallback : (P,) bool, the piece's depth is the prior's (§8.4d).
    """

    offsets: np.ndarray
    strand: np.ndarray
    span: np.ndarray
    start: np.ndarray
    frame: np.ndarray
    curvature: np.ndarray
    torsion: np.ndarray
    length: np.ndarray
    radius: np.ndarray
    pitch: np.ndarray
    pitch_angle: np.ndarray
    handedness: np.ndarray
    turns: np.ndarray
    axis: np.ndarray
    phase: np.ndarray
    rms_px: np.ndarray
    fallback: np.ndarray

    def __len__(self) -> int:
        return len(self.strand)

    def to_dict(self) -> dict:
        """JSON-ready lists (one entry per piece; ``offsets`` per strand)."""
        return {f: getattr(self, f).tolist() for f in HelixPieces.__dataclass_fields__}

    def rotated(self, rotation: np.ndarray, translation: np.ndarray) -> HelixPieces:
        """The pieces under ``x -> rotation @ x + translation`` (a rigid change of frame)."""
        r = np.asarray(rotation, dtype=np.float64)
        vals = {f: getattr(self, f) for f in HelixPieces.__dataclass_fields__}
        vals["start"] = self.start @ r.T + np.asarray(translation, dtype=np.float64)
        vals["frame"] = r @ self.frame
        vals["axis"] = self.axis @ r.T
        vals["phase"] = _phase(vals["frame"], vals["axis"])
        return HelixPieces(**vals)


def _phase(frame: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle (P,) of the radial direction (minus the normal) about ``axis``, see HelixPieces."""
    ref = np.where((np.abs(axis[:, :1]) > 0.9), [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    eu = ref - np.einsum("pi,pi->p", ref, axis)[:, None] * axis
    eu /= np.linalg.norm(eu, axis=1, keepdims=True)
    ev = np.cross(axis, eu)
    radial = -frame[:, :, 0]
    return np.arctan2(np.einsum("pi,pi->p", radial, ev), np.einsum("pi,pi->p", radial, eu))


def _pieces_result(chain: _Chain, rms, fallback, curve_pts, strands: int) -> HelixPieces:
    """HelixPieces in the common frame (start points from the assembled curve)."""
    x, data = chain.x, chain.data
    k, t = x[:, 6] / data.ell, x[:, 7] / data.ell
    frame = np.swapaxes(data.view, 1, 2) @ _frames(x, data)
    # A negative curvature is the same curve from the frame turned half a turn about T.
    frame = np.where((k < 0)[:, None, None], frame * np.array([-1.0, -1.0, 1.0]), frame)
    k = np.abs(k)
    radius, pitch, hand = helix_element_shape(k, t)
    length = _length(x, data)
    axis = data.common(_piece_axes(x, data))
    s, i0, i1 = chain.spans.T
    m = curve_pts.shape[1] - 1
    counts = np.bincount(s, minlength=strands)
    return HelixPieces(
        offsets=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), strand=s.copy(),
        span=np.stack([i0 / m, i1 / m], axis=1), start=curve_pts[s, i0].copy(), frame=frame,
        curvature=k, torsion=t, length=length, radius=radius, pitch=pitch,
        pitch_angle=np.degrees(np.arctan2(np.abs(t), k)), handedness=hand,
        turns=np.hypot(k, t) * length / (2 * np.pi), axis=axis, phase=_phase(frame, axis),
        rms_px=rms, fallback=fallback,
    )


@dataclass(frozen=True)
class HelixFit:
    """Result of a piecewise-helix fit.

    Attributes
    ----------
    points : (S, n, 3) float32 mm, the fitted strands S_f (frame H from :func:`fit_helices`;
        camera-plane ``(x, y, depth)`` relative to the root from :func:`fit_orthographic`),
        root first; :func:`fit_helices` translates the root onto the input's and resamples
        uniformly in arc length.
    depth : (S, n) float32 mm, depth of the fit at each *input* sample (camera-frame z from
        :func:`fit_helices`, relative to the root from :func:`fit_orthographic`).
    rms_px : (S,) float32, the 2D RMS misfit of the strand's helices to its projection
        (pieces weighted by 2D length), px; 0 for a strand left as it was. S_f itself keeps
        the input's projection.
    fitted : (S,) bool, False for strands left as they were (invalid, or a projection
        shorter than a third of ``min_piece_px``).
    pieces : HelixPieces.
    """

    points: np.ndarray
    depth: np.ndarray
    rms_px: np.ndarray
    fitted: np.ndarray
    pieces: HelixPieces


# ----------------------------------------------------------------------------------------------
# Public entry points
# ----------------------------------------------------------------------------------------------


def _grid_curves(q: np.ndarray, zp: np.ndarray, spx: np.ndarray, grid: int) -> _Curves:
    """Resample (S, n) curves uniformly in 2D arc length to ``grid`` samples (prior too)."""
    s_count, n = q.shape[:2]
    pts = np.concatenate([q, np.zeros((s_count, n, 1))], axis=2).reshape(-1, 3)
    xy, z = resample_with_values(pts, np.full(s_count, n), grid, zp.reshape(-1))
    xy = xy[..., :2].astype(np.float64)
    length = np.sum(np.linalg.norm(np.diff(q, axis=1), axis=2), axis=1)
    return _Curves(xy=xy - xy[:, :1], zp=z.astype(np.float64) - z[:, :1], step=length / (grid - 1),
                   spx=spx)


def _fit_chains(curves: _Curves, ok: np.ndarray, params: HelixFitParams):
    """Segment, fit, interpret, chain and refine. Returns (chain, rms (P,), fallback (P,))."""
    spans, data, x, rms = _segment(curves, params, ok)
    chain = _Chain(spans=spans, table=_piece_table(spans, len(curves.xy)), data=data, x=x)
    if len(spans) == 0:
        return chain, np.zeros(0), np.zeros(0, dtype=bool)
    cand = _alternatives(chain, rms, params)
    _apply_states(chain, cand, _choose_states(chain, cand, params))
    chain.curly = _curly(chain.x, chain.data.ell, params)
    _refine_boundaries(chain, curves, params)
    _chain_depths(chain)
    _refine_chains(chain, params)
    rows, _ = _terms(chain.data, chain.x, False)
    rms = _rms(_Terms.split(rows, params.samples).r2d)
    return chain, rms, _piece_fallback(chain, rms, params)


def fit_orthographic(
    q: np.ndarray,
    prior_depth: np.ndarray,
    px_per_mm: np.ndarray,
    params: HelixFitParams | None = None,
    valid: np.ndarray | None = None,
    eye: np.ndarray | None = None,
) -> HelixFit:
    """Fit piecewise helices to projected strands (ALGORITHMS §8.3-8.4).

    Parameters
    ----------
    q : (S, n, 2) mm, the strands in the orthographic camera plane (x right, y down), root
        first, n >= 2.
    prior_depth : (S, n) mm, camera depth of the 3D strands at the same samples (the prior:
        it picks the mirror images and gives straight and fallback pieces their depth).
    px_per_mm : (S,) or scalar, the image scale, which turns the px thresholds into mm.
    params : HelixFitParams.  valid : (S,) bool, strands to fit (default: all finite ones).
    eye : (S, 3) mm, for a pinhole: each root in the camera frame (the camera centre at 0);
        ``q`` and ``prior_depth`` are then the camera-frame x, y, z of the samples (relative
        to the root) and each piece is fitted orthographically along the ray through its
        middle. None (weak perspective): every piece is seen along +z.

    Returns
    -------
    HelixFit in the camera frame, relative to each root: ``points (S, n, 3)`` = ``(x, y,
    depth)`` mm at the input samples -- each on its line of sight (for a parallel view: x,
    y = q), at the fitted depth -- ``depth`` their last column, ``rms_px`` the helices' 2D
    misfit, pieces in the same frame. Strands not fitted get ``(q, prior)``.
    """
    params = params or HelixFitParams()
    q = np.asarray(q, dtype=np.float64)
    s_count, n = q.shape[:2]
    spx = np.broadcast_to(np.asarray(px_per_mm, dtype=np.float64), (s_count,)).copy()
    zp = np.asarray(prior_depth, dtype=np.float64)
    ok = np.all(np.isfinite(q), axis=(1, 2)) & np.all(np.isfinite(zp), axis=1) & (spx > 0)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    q = np.where(ok[:, None, None], q - q[:, :1], 0.0)
    zrel = np.where(ok[:, None], zp - zp[:, :1], 0.0)
    curves = _grid_curves(q, zrel, np.where(ok, spx, 1.0), 2 * n - 1)
    curves.eye = None if eye is None else np.asarray(eye, dtype=np.float64)
    ok &= curves.step * (2 * n - 2) * spx >= params.min_piece_px / 3
    chain, rms, fallback = _fit_chains(curves, ok, params)
    grid_pts = _assemble(curves, chain, fallback)
    z = _at_input_samples(q, grid_pts[..., 2:])[..., 0]
    xy = q + (z - zrel)[..., None] * _sight(curves.eye, q, zrel)
    pts = np.where(ok[:, None, None], np.concatenate([xy, z[..., None]], axis=2),
                   np.concatenate([q, zrel[..., None]], axis=2))
    pieces = _pieces_result(chain, rms, fallback, grid_pts, s_count)
    return HelixFit(points=pts.astype(np.float32), depth=pts[..., 2].astype(np.float32),
                    rms_px=np.where(ok, _strand_rms(chain, rms, s_count), 0.0).astype(np.float32),
                    fitted=ok, pieces=pieces)


def _arc_fractions(q: np.ndarray) -> np.ndarray:
    """(S, n) fraction of each sample along its strand's 2D length."""
    seg = np.linalg.norm(np.diff(q, axis=1), axis=2)
    cum = np.concatenate([np.zeros((len(q), 1)), np.cumsum(seg, axis=1)], axis=1)
    return cum / np.maximum(cum[:, -1:], 1e-300)


def _at_input_samples(q: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Grid values ``(S, m, C)`` at the 2D arc-length positions of the input samples
    ``q (S, n, 2)``: (S, n, C)."""
    m = grid.shape[1] - 1
    pos = _arc_fractions(q) * m
    j = np.minimum(np.floor(pos).astype(np.int64), m - 1)
    w = (pos - j)[..., None]
    rows = np.arange(len(q))[:, None]
    return grid[rows, j] * (1 - w) + grid[rows, j + 1] * w


def _along(frac: np.ndarray, values: np.ndarray, strand: np.ndarray, at: np.ndarray):
    """``values (S, n, C)`` of strands ``strand (P,)`` interpolated at the 2D-length
    fractions ``at (P,)`` (``frac (S, n)``: the samples' fractions, non-decreasing)."""
    s_count, n = frac.shape
    shift = 2.0 * np.arange(s_count)[:, None]  # strand i's fractions live in [2i, 2i + 1]
    i = np.searchsorted((frac + shift).ravel(), at + 2.0 * strand, side="right") - 1
    i = np.clip(i - n * strand, 0, n - 2)
    lo, hi = frac[strand, i], frac[strand, i + 1]
    w = np.clip((at - lo) / np.maximum(hi - lo, 1e-300), 0.0, 1.0)[:, None]
    return values[strand, i] * (1 - w) + values[strand, i + 1] * w


def fit_helices(
    points: np.ndarray,
    camera,
    uv: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    params: HelixFitParams | None = None,
) -> HelixFit:
    """Give strands the depth of piecewise helices fitted to their projection (§8, §9.2).

    Parameters
    ----------
    points : (S, n, 3) mm, frame H: the strands S_c (their camera depth is the prior and
        their roots are kept).
    camera : a ``hairgraph.hair.camera.Camera`` (weak perspective or pinhole).
    uv : (S, n, 2) px, the 2D strands to fit (default: ``camera.project(points)``; pass the
        Stage-7 deformed projection here).
    valid : (S,) bool, strands to fit (the others are returned unchanged).
    params : HelixFitParams.

    Returns
    -------
    HelixFit in frame H: ``points`` S_f (S, n, 3) float32 with ``S_f[:, 0] = points[:, 0]``,
    uniform in arc length, each input sample back-projected along its own line of sight to
    the fitted depth (so S_f reprojects onto ``uv``); ``depth`` (S, n) camera depth of the
    fit at the input samples; ``rms_px`` the helices' 2D misfit; pieces in frame H.

    Each sample is placed in the camera frame by back-projecting its pixel at the prior's
    depth (for weak perspective ``(uv - t) / s``); under a pinhole each piece is then
    fitted orthographically along the ray through its middle (:func:`fit_orthographic`
    with ``eye``), which keeps the perspective error to the piece's own small angle of view.
    """
    pts = np.asarray(points, dtype=np.float64)
    s_count, n = pts.shape[:2]
    uv_p, depth = camera.project(pts)
    uv = uv_p if uv is None else np.asarray(uv, dtype=np.float64)
    ok = np.all(np.isfinite(uv), axis=(1, 2)) & np.all(np.isfinite(depth), axis=1)
    if camera.model == "pinhole":
        ok &= np.all(depth > 0, axis=1)
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool)
    out, z_cam = pts.copy(), depth.copy()
    rms = np.zeros(s_count, dtype=np.float32)
    idx = np.flatnonzero(ok)
    seen = camera.to_camera(camera.unproject(uv[idx], depth[idx]))  # (S', n, 3) camera frame
    root = seen[:, 0]
    rel = seen - root[:, None]
    spx = camera.px_per_mm(np.mean(depth[idx], axis=1))
    eye = root if camera.model == "pinhole" else None
    fit = fit_orthographic(rel[..., :2], rel[..., 2], spx, params, eye=eye)
    fitted = np.zeros(s_count, dtype=bool)
    fitted[idx] = fit.fitted
    shaped = camera.from_camera(root[:, None] + fit.points.astype(np.float64))
    shaped += pts[idx, :1] - shaped[:, :1]
    keep = fit.fitted
    out[idx[keep]] = resample_fixed(shaped[keep], n)
    z_cam[idx[keep]] = root[keep, 2:3] + fit.depth[keep]
    rms[idx] = fit.rms_px
    pieces = fit.pieces.rotated(camera.R.T, np.zeros(3))
    start = _along(_arc_fractions(rel[..., :2]), shaped, pieces.strand, pieces.span[:, 0])
    pieces = replace(pieces, strand=idx[pieces.strand], start=start,
                     offsets=np.concatenate([[0], np.cumsum(np.bincount(
                         idx[pieces.strand], minlength=s_count))]).astype(np.int64))
    return HelixFit(points=out.astype(np.float32), depth=z_cam.astype(np.float32), rms_px=rms,
                    fitted=fitted, pieces=pieces)


def on_prior_course(fit: HelixFit, points: np.ndarray, camera,
                    uv: np.ndarray | None = None) -> HelixFit:
    """The fit with its curls laid on the prior's course: every curly piece keeps the depth of
    its helix *relative to the chord between its ends*, and its ends take the prior's depth.

    A helix's depth is its curl (bounded by its diameter, observable from the projection's
    loops) plus the drift of its axis out of the image plane, which the projection shows only
    as a slight foreshortening of the loops: over a long, stretched piece an error of a few
    degrees there puts the strand tens of millimetres off in depth, and its whole cluster
    with it (ALGORITHMS §8.5). The prior (the structure, grown from 3D examples) knows that
    course better; the fit knows the curls. Fallback pieces already follow the prior.
    Measured on the fidelity benchmark's bun seen at 60 deg (300 guides, after ICP): the
    guides' largest depth change from their centre strands, p90 41 mm and 81 guides over
    20 mm with the helices' course; 14 mm and 13 guides with this one.

    Parameters
    ----------
    fit : :func:`fit_helices`' result for ``points``.
    points : (S, n, 3) mm, frame H: the strands S_c that were fitted (the prior).
    camera, uv : as given to :func:`fit_helices`.

    Returns
    -------
    HelixFit with ``points`` (resampled uniformly in arc length, root kept) and ``depth``
    replaced; pieces and misfits as they were.
    """
    pts = np.asarray(points, dtype=np.float64)
    s_count, n = pts.shape[:2]
    uv_p, prior = camera.project(pts)
    uv = uv_p if uv is None else np.asarray(uv, dtype=np.float64)
    delta = np.where(fit.fitted[:, None], fit.depth - prior, 0.0)
    frac = _arc_fractions(np.nan_to_num(uv))
    pieces = fit.pieces
    keep = np.zeros((s_count, n))
    curly = np.flatnonzero(~pieces.fallback & fit.fitted[pieces.strand])
    if curly.size:
        s, (f0, f1) = pieces.strand[curly], pieces.span[curly].T
        d0 = _along(frac, delta[..., None], s, f0)[:, 0]
        d1 = _along(frac, delta[..., None], s, f1)[:, 0]
        rows = np.broadcast_to(np.arange(s_count)[:, None], frac.shape)
        # pieces come root first per strand, so (strand, start) is sorted
        j = np.searchsorted(2.0 * s + f0, 2.0 * rows + frac, side="right") - 1
        jc = np.maximum(j, 0)
        inside = (j >= 0) & (s[jc] == rows) & (frac <= f1[jc])
        w = (frac - f0[jc]) / np.maximum(f1[jc] - f0[jc], 1e-12)
        keep = np.where(inside, delta - (d0[jc] + (d1[jc] - d0[jc]) * w), 0.0)
    shaped = np.where(fit.fitted[:, None, None], camera.unproject(uv, prior + keep), pts)
    shaped[:, 0] = pts[:, 0]
    out = np.where(fit.fitted[:, None, None], resample_fixed(shaped, n), pts)
    return replace(fit, points=out.astype(np.float32),
                   depth=np.where(fit.fitted[:, None], prior + keep, prior).astype(np.float32))


def reprojection_error(points: np.ndarray, camera, uv: np.ndarray) -> np.ndarray:
    """2D distance (S, n) px from each projected sample of ``points`` to the polyline ``uv``.

    Parameters
    ----------
    points : (S, n, 3) mm, frame H (e.g. ``HelixFit.points``).
    uv : (S, m, 2) px, the 2D curves that were fitted, m >= 2.
    """
    p, _ = camera.project(np.asarray(points, dtype=np.float64))
    a = np.asarray(uv, dtype=np.float64)
    seg = np.diff(a, axis=1)  # (S, m-1, 2)
    rel = p[:, :, None, :] - a[:, None, :-1, :]  # (S, n, m-1, 2)
    t = np.einsum("snmi,smi->snm", rel, seg) / np.maximum(np.einsum("smi,smi->sm", seg, seg),
                                                        1e-300)[:, None, :]
    t = np.clip(t, 0.0, 1.0)
    d = rel - t[..., None] * seg[:, None]
    return np.sqrt(np.min(np.einsum("snmi,snmi->snm", d, d), axis=2))
