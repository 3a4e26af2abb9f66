"""Compiled inner loops of the combination MRF (ALGORITHMS §4.2-§4.5): the Eq. 4 distance to a
label's strand samples, the Eq. 5 cost of every edge, the terms of an α-expansion move, and the
block sums of the 8 mm fields.

Each is a single pass numpy can only write as several passes with large temporaries (a
gathered (E, 3) field array per label pair, a boolean mask per edge group, a bincount per
term). The arithmetic is the numpy formulation's, so the compiled and the numpy results are
bit-identical: the field dot is the float32 sum ``a0 b0 + a1 b1 + a2 b2`` from left to right
(what ``np.einsum("ij,ij->i")`` computes), distances are ``sqrt`` of the float64 squared
distance summed over x, y, z in order (what ``cKDTree`` computes), block sums add the voxels
in C order in float32 (what ``ndarray.sum(axis=1)`` does), and the per-site sums of Eq. 5
costs are sums of the few cost values, exact in any order for integer costs.

Fields are passed flat: ``fields (K * N, 3) float32``, row ``l * N + p`` = label l's field at
site p (``MRFProblem.fields.reshape(-1, 3)``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = [
    "edge_cost_sum",
    "expansion_terms",
    "nearest_distance",
]


@njit(cache=True, nogil=True)
def nearest_distance(points, samples):  # pragma: no cover
    """(N,) float64: the distance from each point (N, 3) to its nearest sample (n, 3), mm,
    by brute force over the samples (float64)."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        best = np.inf
        for j in range(samples.shape[0]):
            dx = x - samples[j, 0]
            dy = y - samples[j, 1]
            dz = z - samples[j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            if d2 < best:
                best = d2
        out[i] = np.sqrt(best)
    return out


@njit(cache=True, nogil=True, inline="always")
def _cost(la, lb, fields, ra, rb, costs, tau, signed):  # pragma: no cover
    """Eq. 5 of labels ``la``, ``lb`` with field rows ``ra``, ``rb``: costs[0] for the same
    label, costs[1] for a dot above tau, else costs[2]."""
    if la == lb:
        return costs[0]
    dot = fields[ra, 0] * fields[rb, 0] + fields[ra, 1] * fields[rb, 1]
    dot = dot + fields[ra, 2] * fields[rb, 2]
    if not signed:
        dot = abs(dot)
    return costs[1] if dot > tau else costs[2]


@njit(cache=True, nogil=True)
def edge_cost_sum(labels, p, q, fields, stride, costs, tau, signed, mask):  # pragma: no cover
    """Sum over the edges (p, q) of Eq. 5 with labels ``labels[p]``, ``labels[q]``; site s
    under its label reads field row ``labels[s] * stride + s`` (stride N for flat label
    fields, 0 for per-site vectors (N, 3)). With ``mask`` (N,) bool (empty: all), only the
    edges between two masked sites."""
    total = 0.0
    masked = mask.shape[0] > 0
    for e in range(p.shape[0]):
        a, b = p[e], q[e]
        if masked and not (mask[a] and mask[b]):
            continue
        la, lb = labels[a], labels[b]
        total += _cost(la, lb, fields, la * stride + a, lb * stride + b, costs, tau, signed)
    return total


@njit(cache=True, nogil=True, inline="always")
def _regular(A, B, C, majorize):  # pragma: no cover
    """(A, B, C) of a move edge made regular (A <= B + C; D = 0): truncation A <- min(A, B + C)
    or, with ``majorize``, B and C raised by half the excess each."""
    if majorize:
        half = 0.5 * max(A - B - C, 0.0)
        return A, B + half, C + half
    return min(A, B + C), B, C


@njit(cache=True, nogil=True)
def expansion_terms(  # pragma: no cover
    labels, alpha, sub, m, p, q, fields, costs, tau, signed, majorize
):
    """The pairwise terms of the expansion of ``alpha`` on its active sites (§4.4).

    Parameters
    ----------
    labels : (N,) int64 current labels.  alpha : the expanded label.
    sub : (N,) int64, the active index of each site (-1: inactive, x = 0), in [0, m).
    p, q : (E,) int64 edges.  fields : (K * N, 3) float32 flat fields.
    costs : (3,) float64 Eq. 5 costs (pair factor applied).  tau, signed : Eq. 5.
    majorize : make the active-active edges regular by majorising, else by truncation.

    Returns
    -------
    pu0, pu1 : (M,) float64, the pairwise parts of the active sites' unaries: an edge to an
        inactive site (label b) adds V(l_p, b) to u0 and V(alpha, b) to u1 exactly; an
        active-active edge adds C - A to u1_p and -C to u1_q.
    ap, aq, aw : the arcs p -> q (active indices) with weight B + C - A > 0, in edge order;
        ae : the edge index of each arc.
    const : the sum of the (regular) A of the active-active edges.
    """
    n = labels.shape[0]
    pu0 = np.zeros(m)
    pu1 = np.zeros(m)
    ap = np.empty(p.shape[0], dtype=np.int64)
    aq = np.empty(p.shape[0], dtype=np.int64)
    aw = np.empty(p.shape[0])
    ae = np.empty(p.shape[0], dtype=np.int64)
    count = 0
    const = 0.0
    for e in range(p.shape[0]):
        i, j = p[e], q[e]
        si, sj = sub[i], sub[j]
        if si < 0 and sj < 0:
            continue
        a, b = labels[i], labels[j]
        ra, rb = a * n + i, b * n + j
        A = _cost(a, b, fields, ra, rb, costs, tau, signed)
        B = _cost(a, alpha, fields, ra, alpha * n + j, costs, tau, signed)
        C = _cost(alpha, b, fields, alpha * n + i, rb, costs, tau, signed)
        if sj < 0:
            pu0[si] += A
            pu1[si] += C
        elif si < 0:
            pu0[sj] += A
            pu1[sj] += B
        else:
            A, B, C = _regular(A, B, C, majorize)
            const += A
            pu1[si] += C - A
            pu1[sj] -= C
            w = B + C - A
            if w > 0:
                ap[count], aq[count], aw[count], ae[count] = si, sj, w, e
                count += 1
    # copies, so the buffers of E entries are freed (a stored flow keeps the edge indices)
    arcs = ap[:count].copy(), aq[:count].copy(), aw[:count].copy(), ae[:count].copy()
    return pu0, pu1, arcs[0], arcs[1], arcs[2], arcs[3], const


@njit(cache=True, nogil=True)
def sorted_lookup(keys, values, want):  # pragma: no cover
    """values[keys == w] for each w of ``want``, 0 where absent (keys and want sorted
    ascending, keys unique): one merge pass."""
    out = np.zeros(want.shape[0], dtype=values.dtype)
    j = 0
    for i in range(want.shape[0]):
        while j < keys.shape[0] and keys[j] < want[i]:
            j += 1
        if j < keys.shape[0] and keys[j] == want[i]:
            out[i] = values[j]
    return out


@njit(cache=True, nogil=True, inline="always")
def _put(tails, heads, caps, slot, k, a, b, c, s):  # pragma: no cover
    """Write arc k (a -> b, capacity c, flow slot s) if c > 0; the next free index."""
    if c <= 0:
        return k
    tails[k], heads[k], caps[k], slot[k] = a, b, c, s
    return k + 1


@njit(cache=True, nogil=True)
def residual_arcs(cs, ct, cw, fs, ft, fa, p, q):  # pragma: no cover
    """The residual graph of a move graph under a flow, as OR-Tools arcs with positive
    capacity: s -> i (cs - fs), i -> t (ct - ft), p -> q (cw - fa) and q -> p (fa), with
    s = M, t = M + 1 (M nodes), then a zero arc s -> t (both terminals in the graph).

    Returns
    -------
    tails, heads, caps : (R,) int64.
    slot : (R,) int64, the flow an arc's flow adds to: i (source of node i), M + i (sink of
        node i), 2 M + a (arc a forward), 2 M + A + a (arc a backward, subtracted); -1 for
        the zero arc.
    """
    m, n_arcs = cs.shape[0], p.shape[0]
    size = 2 * m + 2 * n_arcs + 1
    tails = np.empty(size, dtype=np.int64)
    heads = np.empty(size, dtype=np.int64)
    caps = np.empty(size, dtype=np.int64)
    slot = np.empty(size, dtype=np.int64)
    s, t, k = m, m + 1, 0
    for i in range(m):
        k = _put(tails, heads, caps, slot, k, s, i, cs[i] - fs[i], i)
        k = _put(tails, heads, caps, slot, k, i, t, ct[i] - ft[i], m + i)
    for a in range(n_arcs):
        k = _put(tails, heads, caps, slot, k, p[a], q[a], cw[a] - fa[a], 2 * m + a)
        k = _put(tails, heads, caps, slot, k, q[a], p[a], fa[a], 2 * m + n_arcs + a)
    tails[k], heads[k], caps[k], slot[k] = s, t, 0, -1
    k += 1
    return tails[:k], heads[:k], caps[:k], slot[:k]


@njit(cache=True, nogil=True)
def add_flows(flows, slot, fs, ft, fa):  # pragma: no cover
    """Add the residual arcs' ``flows`` to the move graph's flow (fs, ft, fa) in place, by
    the ``slot`` of :func:`residual_arcs`."""
    m, n_arcs = fs.shape[0], fa.shape[0]
    for j in range(flows.shape[0]):
        s = slot[j]
        if s < 0:
            continue
        if s < m:
            fs[s] += flows[j]
        elif s < 2 * m:
            ft[s - m] += flows[j]
        elif s < 2 * m + n_arcs:
            fa[s - 2 * m] += flows[j]
        else:
            fa[s - 2 * m - n_arcs] -= flows[j]


@njit(cache=True, nogil=True)
def split_edges(index, p, q):  # pragma: no cover
    """Edges (p, q) of a site graph split by a subset of the sites (``index`` (N,) int64: a
    site's number in the subset, -1 outside), in edge order.

    Returns
    -------
    sp, sq : the edges with both ends in the subset, as subset numbers.
    inner, outer : the edges with one end in it: the subset number of that end and the site
        of the other.
    """
    n_both = n_one = 0
    for e in range(p.shape[0]):  # sizes first: no buffers of E entries
        a, b = index[p[e]] >= 0, index[q[e]] >= 0
        n_both += a and b
        n_one += a != b
    sp = np.empty(n_both, dtype=np.int64)
    sq = np.empty(n_both, dtype=np.int64)
    inner = np.empty(n_one, dtype=np.int64)
    outer = np.empty(n_one, dtype=np.int64)
    k = c = 0
    for e in range(p.shape[0]):
        a, b = index[p[e]], index[q[e]]
        if a >= 0 and b >= 0:
            sp[k], sq[k] = a, b
            k += 1
        elif a >= 0:
            inner[c], outer[c] = a, q[e]
            c += 1
        elif b >= 0:
            inner[c], outer[c] = b, p[e]
            c += 1
    return sp, sq, inner, outer


@njit(cache=True, nogil=True, inline="always")
def _upper(site_id, i, j, k, axis):  # pragma: no cover
    """The site id of voxel (i, j, k)'s +axis neighbour, -1 past the volume."""
    if axis == 0:
        return site_id[i + 1, j, k] if i + 1 < site_id.shape[0] else -1
    if axis == 1:
        return site_id[i, j + 1, k] if j + 1 < site_id.shape[1] else -1
    return site_id[i, j, k + 1] if k + 1 < site_id.shape[2] else -1


@njit(cache=True, nogil=True)
def grid_edges(site_id, ijk):  # pragma: no cover
    """(E, 2) int64 6-neighbour pairs (site_id[g], site_id[g + e_axis]) of the sites at the
    voxels ``ijk`` (N, 3) (listed in C order), grouped by axis x, y, z."""
    out = np.empty((3 * ijk.shape[0], 2), dtype=np.int64)
    e = 0
    for axis in range(3):
        for s in range(ijk.shape[0]):
            i, j, k = ijk[s, 0], ijk[s, 1], ijk[s, 2]
            t = _upper(site_id, i, j, k, axis)
            if t >= 0:
                out[e, 0], out[e, 1] = site_id[i, j, k], t
                e += 1
    return out[:e]


@njit(cache=True, nogil=True)
def changed_edge_costs(old, new, p, q, fields, stride, costs, tau, signed):  # pragma: no cover
    """(sum under ``new``, sum under ``old``) of Eq. 5 over the edges with an end whose label
    differs between the two labellings (rows as in :func:`edge_cost_sum`)."""
    after = before = 0.0
    for e in range(p.shape[0]):
        a, b = p[e], q[e]
        if old[a] == new[a] and old[b] == new[b]:
            continue
        la, lb = new[a], new[b]
        after += _cost(la, lb, fields, la * stride + a, lb * stride + b, costs, tau, signed)
        la, lb = old[a], old[b]
        before += _cost(la, lb, fields, la * stride + a, lb * stride + b, costs, tau, signed)
    return after, before


@njit(cache=True, nogil=True)
def _residual_adjacency(tails, heads, caps, flows, n_nodes):  # pragma: no cover
    """CSR (start (n_nodes + 1,), to) of the residual graph: tail -> head where an arc has
    capacity left, head -> tail where it carries flow."""
    start = np.zeros(n_nodes + 1, dtype=np.int64)
    for j in range(tails.shape[0]):
        if caps[j] > flows[j]:
            start[tails[j] + 1] += 1
        if flows[j] > 0:
            start[heads[j] + 1] += 1
    for v in range(n_nodes):
        start[v + 1] += start[v]
    fill = start[:-1].copy()
    to = np.empty(start[n_nodes], dtype=np.int64)
    for j in range(tails.shape[0]):
        if caps[j] > flows[j]:
            to[fill[tails[j]]] = heads[j]
            fill[tails[j]] += 1
        if flows[j] > 0:
            to[fill[heads[j]]] = tails[j]
            fill[heads[j]] += 1
    return start, to


@njit(cache=True, nogil=True)
def source_side(tails, heads, caps, flows, n_nodes, s):  # pragma: no cover
    """(n_nodes,) bool: the nodes reachable from ``s`` in the residual graph of the arcs'
    ``flows`` (a maximum flow: the source side of the minimal minimum cut)."""
    start, to = _residual_adjacency(tails, heads, caps, flows, n_nodes)
    seen = np.zeros(n_nodes, dtype=np.bool_)
    queue = np.empty(n_nodes, dtype=np.int64)
    seen[s] = True
    queue[0] = s
    head, tail = 0, 1
    while head < tail:
        v = queue[head]
        head += 1
        for k in range(start[v], start[v + 1]):
            w = to[k]
            if not seen[w]:
                seen[w] = True
                queue[tail] = w
                tail += 1
    return seen


@njit(cache=True, nogil=True)
def net_inflow(fs, ft, p, q, fa):  # pragma: no cover
    """(M,) int64 inflow minus outflow of each node of a move graph under the flow (fs on
    s -> i, ft on i -> t, fa on the arcs p -> q), in exact integers."""
    net = fs - ft
    for a in range(p.shape[0]):
        net[q[a]] += fa[a]
        net[p[a]] -= fa[a]
    return net
