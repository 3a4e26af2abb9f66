"""Hair roots on the scalp of the standard head: uniform (Poisson-disk) and exactly symmetric.

Candidates are drawn area-weighted on the scalp faces of the x >= 0 half, thinned by greedy
Poisson-disk elimination (random priority order, reject any candidate closer than r to an
accepted one), and mirrored to x < 0. The radius r is found by bisection so that the
symmetric set has exactly ``count`` roots. Candidates closer than r/2 to the symmetry plane
are first moved onto the midline (the seam of the head mesh, on the surface), where they are
their own mirror images; such midline roots are kept once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hairgraph.errors import DataError
from hairgraph.hair.head import StandardHead, scalp_coordinates

__all__ = ["ScalpRoots", "scalp_roots"]

_OVERSAMPLE = 6  # candidates per accepted root on the half scalp
_BISECTION_STEPS = 40


@dataclass(frozen=True, eq=False)
class ScalpRoots:
    """Roots of the hair strands, frame H, mm.

    Attributes
    ----------
    positions : (R, 3) float32, mm, on the head surface (inside scalp faces).
    normals : (R, 3) float32, unit, outward (interpolated vertex normals).
    uv : (R, 2) float64 (so that phi <= pi holds), scalp coordinates (phi, psi), radians, see
        :func:`hairgraph.hair.head.scalp_coordinates`: phi = atan2(x, z - c_z) in (-pi, pi]
        (0 toward the face, +pi/2 at the subject's left, pi at the nape) and psi = angle
        from +y at the centre c = SCALP_CENTER = (0, 40, -4) mm (0 at the crown).
    mirror : (R,) int64, positions[mirror[i]] == diag(-1, 1, 1) positions[i] exactly, and
        mirror[mirror] == arange(R) (midline roots map to themselves).
    face_index : (R,) int64, index of the head face holding each root.
    radius_mm : the Poisson-disk radius: no two roots are closer than this.
    """

    positions: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    mirror: np.ndarray
    face_index: np.ndarray
    radius_mm: float


def _sample_faces(tri: np.ndarray, n: int, rng: np.random.Generator):
    """Area-weighted uniform points on triangles (T, 3, 3): (face ids (n,), bary (n, 3))."""
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    cdf = np.cumsum(area)
    fid = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), len(tri) - 1)
    r1, r2 = rng.random(n), rng.random(n)
    s1 = np.sqrt(r1)
    bary = np.stack([1.0 - s1, s1 * (1.0 - r2), s1 * r2], axis=1)
    return fid, bary


def _seam_segments(verts: np.ndarray, faces: np.ndarray, half_faces: np.ndarray):
    """Edges of the half-scalp faces that lie on the symmetry plane.

    Returns (a (S,), b (S,) vertex indices, owner face (S,)).
    """
    f = faces[half_faces]
    on = verts[:, 0] == 0.0
    a = f[:, [0, 1, 2]].ravel()
    b = f[:, [1, 2, 0]].ravel()
    owner = np.repeat(half_faces, 3)
    keep = on[a] & on[b]
    return a[keep], b[keep], owner[keep]


def _snap_to_seam(p: np.ndarray, verts: np.ndarray, seg_a, seg_b):
    """Closest points on the seam segments: (points (N, 3), segment (N,), t (N,))."""
    a, b = verts[seg_a], verts[seg_b]
    ab = b - a
    best_d = np.full(len(p), np.inf)
    best_s = np.zeros(len(p), dtype=np.int64)
    best_t = np.zeros(len(p))
    step = max(1, 4_000_000 // max(len(seg_a), 1))
    for s in range(0, len(p), step):
        q = p[s : s + step, None, :]
        t = np.clip(np.einsum("nsk,sk->ns", q - a[None], ab) / np.einsum("sk,sk->s", ab, ab), 0, 1)
        d = np.linalg.norm(q - (a[None] + t[..., None] * ab[None]), axis=2)
        k = d.argmin(axis=1)
        rows = np.arange(len(k))
        best_d[s : s + step], best_s[s : s + step], best_t[s : s + step] = d[rows, k], k, t[rows, k]
    pts = a[best_s] + best_t[:, None] * ab[best_s]
    pts[:, 0] = 0.0
    return pts, best_s, best_t


def _greedy_mis(n: int, pi: np.ndarray, pj: np.ndarray, prio: np.ndarray) -> np.ndarray:
    """Greedy independent set in priority order (smallest first) of a graph, vectorised.

    Each round accepts every undecided node whose priority beats all undecided neighbours
    and rejects their neighbours; the result equals the sequential greedy pass.
    """
    undecided = np.ones(n, dtype=bool)
    accepted = np.zeros(n, dtype=bool)
    src = np.concatenate([pi, pj])
    dst = np.concatenate([pj, pi])
    order = np.argsort(src, kind="stable")
    src, dst = src[order], dst[order]
    while undecided.any():
        live = undecided[src] & undecided[dst]
        s, d = src[live], dst[live]
        best = np.full(n, np.inf)
        if s.size:
            starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])
            best[s[starts]] = np.minimum.reduceat(prio[d], starts)
        win = undecided & (prio < best)
        accepted |= win
        undecided &= ~win
        hit = win[src]
        undecided[dst[hit]] = False
        src, dst = src[live & ~win[src] & ~win[dst]], dst[live & ~win[src] & ~win[dst]]
    return accepted


class _Candidates:
    """Half-scalp candidates and their midline-snapped copies, with a pair list."""

    def __init__(self, orig, snapped, near_idx, r_max):
        self.orig = orig
        self.near_idx = near_idx  # indices (into orig) of candidates that have a snapped copy
        self.nodes = np.vstack([orig, snapped])
        self.n = len(orig)
        tree = cKDTree(self.nodes)
        pairs = tree.query_pairs(r_max, output_type="ndarray")
        dist = np.linalg.norm(self.nodes[pairs[:, 0]] - self.nodes[pairs[:, 1]], axis=1)
        self.pairs, self.dist = pairs, dist
        self.owner = np.concatenate([np.arange(self.n), near_idx])  # node -> candidate id

    def select(self, r: float, prio: np.ndarray):
        """Accepted node ids for radius r (each candidate active once, snapped if x < r/2)."""
        active = np.ones(len(self.nodes), dtype=bool)
        snap = self.orig[self.near_idx, 0] < 0.5 * r
        active[self.near_idx[snap]] = False
        active[self.n :][~snap] = False
        keep = active[self.pairs[:, 0]] & active[self.pairs[:, 1]] & (self.dist < r)
        p = self.pairs[keep]
        acc = _greedy_mis(len(self.nodes), p[:, 0], p[:, 1], prio[self.owner])
        return np.flatnonzero(acc & active)


class RootsError(DataError):
    """The head cannot carry the requested roots (no scalp, or a scalp too small)."""


def _half_scalp_faces(head: StandardHead, v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Indices of the scalp faces on x >= 0 (the half the roots are placed on)."""
    xs = v[f][:, :, 0]
    half = np.flatnonzero(head.scalp_faces & (xs.min(axis=1) >= 0) & (xs.max(axis=1) > 0))
    if half.size == 0:
        raise RootsError("roots: the head has no scalp faces on x >= 0")
    return half


def _seam_candidates(cand, v, seam, r_hi):
    """Candidates near the midline snapped onto the seam: (near_idx, snapped, seg, t)."""
    seg_a, seg_b, _ = seam
    near_idx = np.flatnonzero(cand[:, 0] < 0.5 * r_hi)
    if seg_a.size and near_idx.size:
        return (near_idx, *_snap_to_seam(cand[near_idx], v, seg_a, seg_b))
    return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0, dtype=np.int64), np.zeros(0)


def _roots_in(cands: _Candidates, sel: np.ndarray) -> int:
    """Number of roots a selection gives: two per off-midline candidate, one per midline one."""
    mid = sel >= cands.n
    return 2 * int((~mid).sum()) + int(mid.sum())


def _bisect_radius(cands: _Candidates, prio, count: int, r_lo: float, r_hi: float, area: float):
    """Poisson-disk radius (bisection) giving at least ``count`` roots with the least excess.

    Returns (excess, radius mm, selected candidates); RootsError when even the smallest
    radius tried leaves the scalp short of roots.
    """
    best, most = None, 0
    lo, hi = r_lo, r_hi
    for _ in range(_BISECTION_STEPS):
        r = 0.5 * (lo + hi)
        sel = cands.select(r, prio)
        tot = _roots_in(cands, sel)
        most = max(most, tot)
        if tot >= count:
            excess = tot - count
            better = best is None or excess < best[0] or (excess == best[0] and r > best[1])
            if better and (excess % 2 == 0 or int((sel >= cands.n).sum()) > 0):
                best = (excess, r, sel)
            lo = r
        else:
            hi = r
        if best is not None and best[0] <= 1:
            break
    if best is None:
        raise RootsError(
            f"roots: the scalp is too small for {count} roots: it takes at most {most} "
            f"({count - most} short; scalp area {2.0 * area:.0f} mm^2); ask for fewer roots "
            f"or use a head with a larger scalp region")
    return best


def _trim(sel: np.ndarray, mid: np.ndarray, excess: int):
    """Drop the last accepted candidates so that exactly ``count`` roots remain."""
    if excess % 2:
        drop = np.flatnonzero(mid)[-1]
        sel, mid = np.delete(sel, drop), np.delete(mid, drop)
    if excess // 2:
        drop = np.flatnonzero(~mid)[-(excess // 2) :]
        sel, mid = np.delete(sel, drop), np.delete(mid, drop)
    return sel, mid


def scalp_roots(head: StandardHead, count: int = 10000, seed: int = 0) -> ScalpRoots:
    """Poisson-disk roots on the scalp, exactly mirror-symmetric, exactly ``count`` of them.

    Parameters
    ----------
    head : StandardHead (uses vertices, faces, vertex_normals, scalp_faces, mirror_face).
    count : number of roots, >= 2.
    seed : random seed; the result is a deterministic function of (head, count, seed).

    Returns
    -------
    ScalpRoots. Roots come in acceptance order, each off-midline root followed by its mirror.

    Raises
    ------
    RootsError (a DataError) when the head has no scalp or its scalp cannot take ``count``.
    """
    if count < 2:
        raise ValueError(f"roots.py: count must be >= 2, got {count}")
    v = np.asarray(head.vertices, dtype=np.float64)
    f = np.asarray(head.faces, dtype=np.int64)
    half = _half_scalp_faces(head, v, f)
    rng = np.random.default_rng(seed)
    tri = v[f[half]]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    n_cand = max(_OVERSAMPLE * count // 2, 64)
    fid, bary = _sample_faces(tri, n_cand, rng)
    cand = np.einsum("nk,nkd->nd", bary, tri[fid])
    r_est = np.sqrt(0.7 * 2.0 * area.sum() / count)
    r_lo, r_hi = 0.25 * r_est, 2.5 * r_est
    seam = _seam_segments(v, f, half)
    near_idx, snapped, seg, t = _seam_candidates(cand, v, seam, r_hi)
    cands = _Candidates(cand, snapped, near_idx, r_hi)
    prio = rng.permutation(n_cand).astype(np.float64)
    excess, r, sel = _bisect_radius(cands, prio, count, r_lo, r_hi, float(area.sum()))
    sel = sel[np.argsort(prio[cands.owner[sel]], kind="stable")]
    sel, mid = _trim(sel, sel >= cands.n, excess)
    # Positions, normals, faces of the accepted half.
    vn = np.asarray(head.vertex_normals, dtype=np.float64)
    off_c = sel[~mid]
    face_off = half[fid[off_c]]
    nrm_off = np.einsum("nk,nkd->nd", bary[off_c], vn[f[face_off]])
    mid_k = sel[mid] - cands.n  # rows of the snapped arrays
    seg_a, seg_b, seg_owner = seam
    sa, sb = seg_a[seg[mid_k]], seg_b[seg[mid_k]]
    tk = t[mid_k][:, None]
    nrm_mid = (1.0 - tk) * vn[sa] + tk * vn[sb]
    nrm_mid[:, 0] = 0.0
    off = (cand[off_c], nrm_off, face_off)
    on_mid = (snapped[mid_k], nrm_mid, seg_owner[seg[mid_k]])
    return _interleave(head, mid, off, on_mid, float(r))


def _interleave(head: StandardHead, mid: np.ndarray, off: tuple, on_mid: tuple, r: float):
    """ScalpRoots in acceptance order, each off-midline root followed by its mirror.

    ``off`` and ``on_mid`` are (positions, normals, faces) of the off-midline and the midline
    roots of the accepted half.
    """
    pos_off, nrm_off, face_off = off
    pos_mid, nrm_mid, face_mid = on_mid
    kinds = mid.astype(np.int64)  # 0 = off-midline pair, 1 = midline
    sizes = 2 - kinds
    start = np.cumsum(sizes) - sizes
    n_out = int(sizes.sum())
    pos = np.zeros((n_out, 3), dtype=np.float32)
    nrm = np.zeros((n_out, 3))
    face = np.zeros(n_out, dtype=np.int64)
    mirror = np.arange(n_out)
    a_idx = start[~mid]
    b_idx = a_idx + 1
    m_idx = start[mid]
    pos[a_idx] = pos_off
    pos[b_idx] = pos[a_idx] * np.float32([-1.0, 1.0, 1.0])
    pos[m_idx] = pos_mid
    nrm[a_idx] = nrm_off
    nrm[b_idx] = nrm_off * np.array([-1.0, 1.0, 1.0])
    nrm[m_idx] = nrm_mid
    face[a_idx], face[b_idx], face[m_idx] = face_off, head.mirror_face[face_off], face_mid
    mirror[a_idx], mirror[b_idx] = b_idx, a_idx
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    uv = scalp_coordinates(pos)
    uv[b_idx, 0] = -uv[a_idx, 0]
    uv[b_idx, 1] = uv[a_idx, 1]
    return ScalpRoots(
        positions=pos,
        normals=nrm.astype(np.float32),
        uv=uv,
        mirror=mirror,
        face_index=face,
        radius_mm=r,
    )
