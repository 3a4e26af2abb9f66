"""Hair-card (wisp) triangle meshes to dense strands (ALGORITHMS §1.2).

Every wisp (a connected UV island of a mesh group) gets a 2D parametrisation ``(a, b)``
normalised to [0, 1]^2 per wisp, ``a`` across the strands and ``b`` along them from root
(b = 0) to tip (b = 1). It comes from the UVs when there are any (the UV axis with the larger
3D extent |dX/du| x u-range runs along the strands), otherwise from geodesic distances on the
edge graph: ``b`` from the end of the wisp's first principal axis, ``a`` from the wisp's side.
The wisp's strands are the lines a = (k + 1/2) / N_w, N_w = max(1, round(W_3D / spacing)),
sampled at ``n_b`` values of b; each sample is located in its triangle exactly (a rasterisation
of the triangles onto the wisp's query grid, vectorised over all triangles of all wisps) and
its 3D position interpolated barycentrically. Strands split where a sample misses the mesh,
fragments shorter than 5 mm are dropped, and the rest are resampled at <= 1 mm spacing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from hairgraph.hair.resample import strand_lengths

#: Vertices within this fraction of a wisp's extent from its extreme are its end / side.
_END_TOLERANCE = 0.02
#: Barycentric slack so that samples on shared triangle edges are not lost.
_INSIDE_EPS = 1e-7


def cards_to_strands(
    vertices: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray | None = None,
    face_uvs: np.ndarray | None = None,
    groups: np.ndarray | None = None,
    root_distance: Callable[[np.ndarray], np.ndarray] | None = None,
    spacing_mm: float = 1.0,
    *,
    sample_mm: float = 1.0,
    min_length_mm: float = 5.0,
    v_samples: int = 200,
    max_candidates: int = 1_000_000,
) -> tuple[np.ndarray, np.ndarray]:
    """Convert a hair-card triangle mesh to dense strands, root first.

    Parameters
    ----------
    vertices : (V, 3) float, mm.
    faces : (F, 3) int vertex indices.
    uvs : (T, 2) float texture coordinates or None (then geodesic coordinates are used).
    face_uvs : (F, 3) int indices into ``uvs`` per face corner, or None: ``uvs`` is then per
        vertex (T = V).
    groups : (F,) int mesh group of each face, or None. Wisps are the connected UV islands
        within each group.
    root_distance : callable ``(N, 3) points -> (N,)`` distance to the scalp (e.g. a head SDF);
        the wisp end with the smaller mean distance is the root. None: the end with larger y.
    spacing_mm : distance between neighbouring strands across a wisp, mm.
    sample_mm : maximum distance between consecutive output points, mm.
    min_length_mm : fragments shorter than this are dropped, mm.
    v_samples : minimum number of samples along each wisp before resampling.
    max_candidates : memory bound: (triangle, sample) pairs tested per batch.

    Returns
    -------
    points : (P, 3) float32, mm, strand after strand, root first.
    counts : (S,) int32 points per strand, each >= 2.
    """
    vertices, faces = _check_mesh(vertices, faces)
    if faces.shape[0] == 0:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int32)
    pos, uv, tri = _weld(vertices, faces, uvs, face_uvs, groups)
    n_wisps, wisp = connected_components(_edge_graph(tri, pos.shape[0]), directed=False)
    if uv is None:
        uv = _geodesic_uv(pos, tri, wisp, n_wisps)
    ab, width, length, ok = _wisp_coordinates(pos, uv, tri, wisp, n_wisps)
    flip = _root_at_high_b(pos, ab[:, 1], wisp, n_wisps, root_distance)
    ab[:, 1] = np.where(flip[wisp], 1.0 - ab[:, 1], ab[:, 1])
    n_strands = np.where(ok, np.maximum(1, np.rint(width / spacing_mm)), 0).astype(np.int64)
    n_along = np.maximum(v_samples, np.ceil(length / sample_mm) + 1).astype(np.int64)
    n_along = np.where(ok, n_along, 0)
    samples, hit = _sample_wisps(pos, ab, tri, wisp, n_strands, n_along, max_candidates)
    points, counts = _split_at_misses(samples, hit, np.repeat(n_along, n_strands))
    points, counts, lengths = _drop_short(points, counts, min_length_mm)
    return resample_spacing(points, counts, lengths, sample_mm)


# --------------------------------------------------------------------------- mesh preparation


def _check_mesh(vertices, faces) -> tuple[np.ndarray, np.ndarray]:
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must be (V, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise ValueError(f"faces must be (F, 3) triangles, got {faces.shape}")
    if faces.size and (faces.min() < 0 or faces.max() >= vertices.shape[0]):
        raise ValueError(f"face vertex index outside 0..{vertices.shape[0] - 1}")
    return vertices, faces


def _weld(vertices, faces, uvs, face_uvs, groups):
    """Mesh nodes = distinct (group, vertex, uv) corners, so UV islands and groups separate.

    Returns
    -------
    pos : (N, 3) float64; uv : (N, 2) float64 or None; tri : (F, 3) int64 node indices.
    """
    f = faces.shape[0]
    group = np.zeros(f, np.int64) if groups is None else np.asarray(groups, np.int64)
    if group.shape != (f,):
        raise ValueError(f"groups must be (F,) = ({f},), got {group.shape}")
    corner_uv = _corner_uvs(vertices.shape[0], faces, uvs, face_uvs)
    keys = [np.repeat(group, 3), faces.reshape(-1)]
    if corner_uv is not None:
        # Equal UVs up to 1e-6 weld, so unwelded exports still form one island per card.
        keys += list(np.rint(corner_uv.reshape(-1, 2) * 1e6).astype(np.int64).T)
    _, first, inverse = np.unique(np.stack(keys, axis=1), axis=0, return_index=True,
                                  return_inverse=True)
    tri = inverse.reshape(f, 3)
    pos = vertices[faces.reshape(-1)[first]]
    uv = None if corner_uv is None else corner_uv.reshape(-1, 2)[first]
    return pos, uv, tri


def _corner_uvs(num_vertices, faces, uvs, face_uvs) -> np.ndarray | None:
    if uvs is None:
        return None
    uvs = np.asarray(uvs, dtype=np.float64)
    if uvs.ndim != 2 or uvs.shape[1] != 2:
        raise ValueError(f"uvs must be (T, 2), got {uvs.shape}")
    if face_uvs is None:
        if uvs.shape[0] != num_vertices:
            raise ValueError(f"per-vertex uvs need {num_vertices} rows, got {uvs.shape[0]}")
        return uvs[faces]
    face_uvs = np.asarray(face_uvs, dtype=np.int64)
    if face_uvs.shape != faces.shape:
        raise ValueError(f"face_uvs must be {faces.shape}, got {face_uvs.shape}")
    if face_uvs.min() < 0 or face_uvs.max() >= uvs.shape[0]:
        raise ValueError(f"face uv index outside 0..{uvs.shape[0] - 1}")
    return uvs[face_uvs]


def _edge_graph(tri: np.ndarray, n: int, pos: np.ndarray | None = None):
    """Undirected edge graph, each edge once; weights = 3D lengths (1 without ``pos``)."""
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    e = e[e[:, 0] != e[:, 1]]
    if pos is None:
        w = np.ones(e.shape[0])
    else:  # explicit zeros would vanish from the sparse graph
        w = np.maximum(np.linalg.norm(pos[e[:, 0]] - pos[e[:, 1]], axis=1), 1e-12)
    return coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()


# --------------------------------------------------------------------------- per-wisp frames


def _group_sum(values: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """Sum of ``values (N, ...)`` per label, shape (n, ...)."""
    flat = values.reshape(values.shape[0], -1)
    out = np.stack([np.bincount(labels, flat[:, c], minlength=n) for c in range(flat.shape[1])],
                   axis=1)
    return out.reshape((n,) + values.shape[1:])


def _group_extremes(values: np.ndarray, labels: np.ndarray, n: int):
    lo = np.full(n, np.inf)
    hi = np.full(n, -np.inf)
    np.minimum.at(lo, labels, values)
    np.maximum.at(hi, labels, values)
    return lo, hi


def _principal_axis(vectors: np.ndarray, weights: np.ndarray, labels: np.ndarray, n: int,
                    centre: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per-label weighted mean (n, 3) and principal axis (n, 3) of ``vectors`` (N, 3)."""
    wsum = np.maximum(np.bincount(labels, weights, minlength=n), 1e-300)
    mean = _group_sum(vectors * weights[:, None], labels, n) / wsum[:, None]
    d = vectors - mean[labels] if centre else vectors
    outer = d[:, :, None] * d[:, None, :] * weights[:, None, None]
    _, vecs = np.linalg.eigh(_group_sum(outer, labels, n))
    return mean, vecs[:, :, -1]


def _ends(values: np.ndarray, labels: np.ndarray, n: int) -> np.ndarray:
    """(N,) bool: nodes within the end tolerance of their label's minimum of ``values``."""
    lo, hi = _group_extremes(values, labels, n)
    return values <= (lo + _END_TOLERANCE * (hi - lo))[labels]


def _geodesic_uv(pos: np.ndarray, tri: np.ndarray, wisp: np.ndarray, n: int) -> np.ndarray:
    """(N, 2) surrogate UVs: (distance from the wisp's side, distance from one end), mm.

    The end is the extreme of the wisp's first principal axis; the side is the extreme of the
    principal across-direction (the surface direction normal to the gradient of the along
    distance), so bent cards, whose vertices have no flat projection, are handled too.
    """
    graph = _edge_graph(tri, pos.shape[0], pos)
    mean, axis = _principal_axis(pos, np.ones(pos.shape[0]), wisp, n, centre=True)
    along = np.einsum("ij,ij->i", pos - mean[wisp], axis[wisp])
    b = dijkstra(graph, directed=False, indices=np.flatnonzero(_ends(along, wisp, n)),
                 min_only=True)
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    normal = np.cross(p1 - p0, p2 - p0)
    area = np.linalg.norm(normal, axis=1)
    grad = _surface_gradient(p0, p1, p2, b[tri])
    across = np.cross(normal, grad)
    across /= np.maximum(np.linalg.norm(across, axis=1), 1e-300)[:, None]
    _, side_axis = _principal_axis(across, area, wisp[tri[:, 0]], n, centre=False)
    side = np.einsum("ij,ij->i", pos, side_axis[wisp])
    a = dijkstra(graph, directed=False, indices=np.flatnonzero(_ends(side, wisp, n)),
                 min_only=True)
    return np.stack([a, b], axis=1)


def _surface_gradient(p0, p1, p2, f: np.ndarray) -> np.ndarray:
    """(F, 3) gradient within each triangle's plane of the linear function with corner values f."""
    e = np.stack([p1 - p0, p2 - p0], axis=2)  # (F, 3, 2)
    gram = np.einsum("fki,fkj->fij", e, e)
    df = np.stack([f[:, 1] - f[:, 0], f[:, 2] - f[:, 0]], axis=1)
    det = gram[:, 0, 0] * gram[:, 1, 1] - gram[:, 0, 1] ** 2
    ok = np.abs(det) > 1e-300
    inv = np.zeros_like(gram)
    inv[ok] = np.linalg.inv(gram[ok])
    return np.einsum("fkj,fj->fk", e, np.einsum("fij,fj->fi", inv, df))


def _wisp_coordinates(pos, uv, tri, wisp, n):
    """Per-node ``ab`` (N, 2) in [0, 1] per wisp (a across, b along) and per-wisp 3D size.

    Returns
    -------
    ab : (N, 2) float64; width, length : (n,) float64 mean 3D extents across / along, mm;
    ok : (n,) bool, False for wisps whose UVs are degenerate.
    """
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    edges3 = np.stack([p1 - p0, p2 - p0], axis=2)  # (F, 3, 2)
    edges2 = np.stack([uv[tri[:, 1]] - uv[tri[:, 0]], uv[tri[:, 2]] - uv[tri[:, 0]]], axis=2)
    det = edges2[:, 0, 0] * edges2[:, 1, 1] - edges2[:, 0, 1] * edges2[:, 1, 0]
    scale = np.maximum(np.abs(edges2).max(axis=(1, 2)), 1e-300)
    good = np.abs(det) > 1e-9 * scale**2
    jac = np.zeros((tri.shape[0], 3, 2))
    jac[good] = edges3[good] @ np.linalg.inv(edges2[good])  # dX/d(u, v)
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1) * good
    wt = wisp[tri[:, 0]]
    wsum = np.bincount(wt, area, minlength=n)
    stretch = _group_sum(np.linalg.norm(jac, axis=1) * area[:, None], wt, n)
    stretch /= np.maximum(wsum, 1e-300)[:, None]  # (n, 2) mean |dX/du|, |dX/dv|
    lo_u, hi_u = _group_extremes(uv[:, 0], wisp, n)
    lo_v, hi_v = _group_extremes(uv[:, 1], wisp, n)
    extent = stretch * np.stack([hi_u - lo_u, hi_v - lo_v], axis=1)  # (n, 2) mm
    along_u = extent[:, 0] > extent[:, 1]
    swap = along_u[wisp]
    a = np.where(swap, uv[:, 1], uv[:, 0])
    b = np.where(swap, uv[:, 0], uv[:, 1])
    ab = np.stack([a, b], axis=1)
    for c in range(2):
        lo, hi = _group_extremes(ab[:, c], wisp, n)
        ab[:, c] = (ab[:, c] - lo[wisp]) / np.maximum(hi - lo, 1e-300)[wisp]
    width = np.where(along_u, extent[:, 1], extent[:, 0])
    length = np.where(along_u, extent[:, 0], extent[:, 1])
    ok = (wsum > 0) & (width > 0) & (length > 0)
    return ab, width, length, ok


def _root_at_high_b(pos, b, wisp, n, root_distance) -> np.ndarray:
    """(n,) bool: wisps whose root is at b = 1 (their mean scalp distance is smaller there)."""
    d = -pos[:, 1] if root_distance is None else np.asarray(root_distance(pos), np.float64)
    if d.shape != (pos.shape[0],):
        raise ValueError(f"root_distance must return ({pos.shape[0]},), got {d.shape}")
    low, high = b <= _END_TOLERANCE * 2.5, b >= 1.0 - _END_TOLERANCE * 2.5
    mean_low = np.bincount(wisp[low], d[low], n) / np.maximum(np.bincount(wisp[low], None, n), 1)
    mean_high = np.bincount(wisp[high], d[high], n) / np.maximum(
        np.bincount(wisp[high], None, n), 1
    )
    return mean_high < mean_low


# --------------------------------------------------------------------------- sampling


def _sample_wisps(pos, ab, tri, wisp, n_strands, n_along, max_candidates):
    """3D positions of every wisp's query grid and which queries hit the mesh.

    Wisp w's queries are ``n_strands[w]`` lines (a = (k + 1/2) / N_w) of ``n_along[w]``
    samples (b = j / (n_along - 1)), stored line after line, wisp after wisp.

    Returns
    -------
    samples : (Q, 3) float64, mm; hit : (Q,) bool.
    """
    per_wisp = n_strands * n_along
    q_base = np.concatenate([[0], np.cumsum(per_wisp)])
    samples = np.zeros((int(q_base[-1]), 3))
    hit = np.zeros(int(q_base[-1]), dtype=bool)
    wt = wisp[tri[:, 0]]
    active = n_strands[wt] > 0
    nk, nj = np.maximum(n_strands[wt], 1), np.maximum(n_along[wt], 2)
    corner = ab[tri]  # (F, 3, 2)
    lo, hi = corner.min(axis=1), corner.max(axis=1)
    k0 = np.clip(np.ceil(lo[:, 0] * nk - 0.5 - 1e-9), 0, nk - 1).astype(np.int64)
    k1 = np.clip(np.floor(hi[:, 0] * nk - 0.5 + 1e-9), -1, nk - 1).astype(np.int64)
    j0 = np.clip(np.ceil(lo[:, 1] * (nj - 1) - 1e-9), 0, nj - 1).astype(np.int64)
    j1 = np.clip(np.floor(hi[:, 1] * (nj - 1) + 1e-9), -1, nj - 1).astype(np.int64)
    span_j = np.maximum(j1 - j0 + 1, 0)
    count = np.maximum(k1 - k0 + 1, 0) * span_j * active
    inv = _uv_inverse(corner)
    count[~np.isfinite(inv).all(axis=(1, 2))] = 0
    # One row per triangle, gathered once per candidate (integers are exact in float64).
    table = np.ascontiguousarray(np.column_stack(
        [k0, j0, span_j, nk, nj, corner[:, 0], inv.reshape(-1, 4), q_base[wt]]
    ).T.astype(np.float64))  # (12, F)
    tri_pos = pos[tri]
    tris = np.flatnonzero(count)
    cum = np.cumsum(count[tris])
    start = 0
    while start < tris.size:
        done = cum[start - 1] if start else 0
        stop = max(start + 1, int(np.searchsorted(cum, done + max_candidates, side="right")))
        _sample_batch(tris[start:stop], count, table, tri_pos, samples, hit)
        start = stop
    return samples, hit


def _uv_inverse(corner: np.ndarray) -> np.ndarray:
    """(F, 2, 2) inverse of each triangle's (ab) edge matrix; NaN for degenerate triangles."""
    m = np.stack([corner[:, 1] - corner[:, 0], corner[:, 2] - corner[:, 0]], axis=2)
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    out = np.full(m.shape, np.nan)
    ok = np.abs(det) > 1e-14
    out[ok] = np.linalg.inv(m[ok])
    return out


def _sample_batch(batch, count, table, tri_pos, samples, hit):
    """Test every (triangle, query) pair of ``batch``'s bounding boxes; write the hits."""
    reps = count[batch]
    t = np.repeat(batch, reps)
    r = np.arange(t.size) - np.repeat(np.cumsum(reps) - reps, reps)
    k0, j0, span_j, nk, nj, a0, b0, i00, i01, i10, i11, q0 = table[:, t]
    k = k0 + r // span_j
    j = j0 + r % span_j
    da = (k + 0.5) / nk - a0
    db = j / (nj - 1) - b0
    l1 = i00 * da + i01 * db
    l2 = i10 * da + i11 * db
    l0 = 1.0 - l1 - l2
    inside = (l0 >= -_INSIDE_EPS) & (l1 >= -_INSIDE_EPS) & (l2 >= -_INSIDE_EPS)
    q = (q0 + k * nj + j)[inside].astype(np.int64)
    p = tri_pos[t[inside]]
    samples[q] = (l0[inside, None] * p[:, 0] + l1[inside, None] * p[:, 1]
                  + l2[inside, None] * p[:, 2])
    hit[q] = True


def _split_at_misses(samples, hit, line_len):
    """Runs of consecutive hits along each query line become strands: (points, counts)."""
    line_start = np.concatenate([[0], np.cumsum(line_len)[:-1]])
    j = np.arange(hit.size) - np.repeat(line_start, line_len)
    prev_hit = np.concatenate([[False], hit[:-1]])
    starts = hit & ((j == 0) | ~prev_hit)
    run = np.cumsum(starts) - 1
    return samples[hit], np.bincount(run[hit], minlength=int(starts.sum()))


def _drop_short(points, counts, min_length):
    """Keep strands with >= 2 points and arc length >= ``min_length``; also return lengths."""
    lengths = strand_lengths(points, counts)
    keep = (counts >= 2) & (lengths >= min_length)
    return points[np.repeat(keep, counts)], counts[keep], lengths[keep]


def resample_spacing(points, counts, lengths, spacing):
    """Resample each strand uniformly in arc length with at most ``spacing`` between points.

    Parameters
    ----------
    points : (P, 3) float, CSR layout with ``counts (S,)``, each >= 2; lengths : (S,) mm.

    Returns
    -------
    points : (P', 3) float32; counts : (S,) int32, strand i gets max(2, ceil(L_i / spacing) + 1).
    """
    counts = np.asarray(counts, np.int64)
    if counts.size == 0:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.int32)
    pts = np.asarray(points, np.float64)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    seg[starts[1:] - 1] = 0.0  # no segment joins two strands
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    out_n = np.maximum(2, np.ceil(lengths / spacing - 1e-9).astype(np.int64) + 1)
    owner = np.repeat(np.arange(counts.size), out_n)
    r = np.arange(owner.size) - np.repeat(np.cumsum(out_n) - out_n, out_n)
    target = cum[starts][owner] + r / (out_n[owner] - 1) * lengths[owner]
    idx = np.searchsorted(cum, target, side="right") - 1
    idx = np.clip(idx, starts[owner], (starts + counts - 2)[owner])
    span = cum[idx + 1] - cum[idx]
    t = np.divide(target - cum[idx], span, out=np.zeros_like(target), where=span > 0)
    out = pts[idx] + np.clip(t, 0.0, 1.0)[:, None] * (pts[idx + 1] - pts[idx])
    first = np.cumsum(out_n) - out_n
    out[first] = pts[starts]
    out[first + out_n - 1] = pts[starts + counts - 1]
    return out.astype(np.float32), out_n.astype(np.int32)
