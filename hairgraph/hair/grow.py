"""Strand growth from scalp roots through an orientation field (ALGORITHMS §1.5, §4.6),
strand mirroring (§1.6) and a closest-point distance between strand sets.

Growth is vectorised over roots: every step advances all live strands at once with RK2
(midpoint) on the trilinearly interpolated field; dead strands are dropped from the working
set every ``compact_every`` steps. The hot loop keeps vectors as (3, A) arrays, gathers the
8 cell corners of a packed (direction, occupancy) table in one ``np.take`` and interpolates
with the buffered forms of grid.py's sampler primitives (``cell_of_columns``,
``lerp_corners_into``, ``nearest_corner``) into preallocated work buffers (fresh large
temporaries per step cost page faults); 10,000 strands x 500 (1000) steps take about 1.7
(3.3) s on one core.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hairgraph.hair.field import OrientationField
from hairgraph.hair.grid import (
    cell_of_columns,
    corner_offsets,
    lerp_corners_into,
    nearest_corner,
)
from hairgraph.hair.resample import resample_ragged

SdfFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

# Stop reasons reported in GrownStrands.stop_reason.
STOP_NONE = 0  # never stopped (not reached: the point budget stops strands as STOP_LENGTH)
STOP_OCCUPANCY = 1  # trilinear occupancy < threshold: left the hair volume
STOP_GRID = 2  # left the grid
STOP_LENGTH = 3  # the next step would exceed max_length_mm (or the point budget)
STOP_HEAD = 4  # inside the head after one projection, or pushed against it (stalled)
STOP_TURN = 5  # turn angle > 150 degrees
STOP_WEAK = 6  # |F| < 0.05: undefined field

#: Strands shorter than this (mm) are invalid (grow_strands' default min_length_mm).
MIN_LENGTH_MM = 5.0

_COS_STOP = np.float32(np.cos(np.radians(150.0)))
_COS_SMOOTH = np.float32(np.cos(np.radians(60.0)))
_NEAREST_BELOW = np.float32(0.3)  # §4.6: weaker interpolated vectors use the nearest corner
_WEAK = np.float32(0.05)
_STALL = 0.25  # a projected step shorter than this fraction of the step is a stall


@dataclass(eq=False)
class GrownStrands:
    """Strands grown from roots.

    Attributes
    ----------
    points : (R, samples, 3) float32, mm, root first, uniform in arc length; an invalid
        strand is ``samples`` copies of its root.
    valid : (R,) bool; False for strands shorter than ``min_length_mm``.
    length_mm : (R,) float32 arc length (0 for invalid strands).
    stop_reason : (R,) int8, one of the ``STOP_*`` codes (for diagnostics).
    """

    points: np.ndarray
    valid: np.ndarray
    length_mm: np.ndarray
    stop_reason: np.ndarray

    def take(self, rows) -> GrownStrands:
        """The strands ``rows`` (indices or an (R,) bool mask)."""
        return GrownStrands(self.points[rows], self.valid[rows], self.length_mm[rows],
                            self.stop_reason[rows])


class _Sampler:
    """Trilinear sampling of (direction, occupancy) at (3, A) points, with work buffers.

    The arithmetic is grid.py's (``cell_of_columns``, ``lerp_corners_into``,
    ``nearest_corner``) on buffers sized for ``cap`` points. Direction and occupancy are
    packed into one 16-byte element per voxel, so one gather of the 8 cell corners serves
    both; the lerps run on (corner, A * channel) rows, with the fractions repeated per
    channel, so that their inner loops are contiguous. Points outside the grid are clamped
    onto its border and flagged. The §4.6 rule replaces interpolated directions shorter than
    0.3 by the nearest corner's vector.
    """

    def __init__(self, field: OrientationField, cap: int) -> None:
        g = field.grid
        packed = np.empty(g.shape + (4,), dtype=np.float32)
        packed[..., :3] = field.direction
        packed[..., 3] = field.occupancy
        self.table = packed.reshape(-1).view(np.complex128)  # (V,): one voxel per element
        self.dims = g.dims
        self.offs = corner_offsets(g.dims)[:, None]
        self.origin = g.origin.astype(np.float32)[:, None]
        self.inv_h = np.float32(1.0 / g.spacing)
        f32 = np.float32
        self.u = np.empty((3, cap), f32)
        self.frac = np.empty((3, cap), f32)
        self.fl = np.empty((3, cap), f32)
        self.i = np.empty((3, cap), np.int64)
        self.idx = np.empty((8, cap), np.int64)
        self.g = np.empty((8, cap), np.complex128)
        self.rep = np.empty((3, 4 * cap), f32)
        self.cz = np.empty((4, 4 * cap), f32)
        self.cy = np.empty((2, 4 * cap), f32)
        self.cx = np.empty(4 * cap, f32)
        self.out = np.empty((2, 4, cap), f32)

    def sample(self, p: np.ndarray, slot: int = 0):
        """Field at ``p (3, A)`` float32, mm.

        Returns
        -------
        vals : (4, A) float32 (a work buffer, reused by the next call with this ``slot``):
            direction x, y, z after the §4.6 rule, and occupancy.
        norm : (A,) float32 length of the direction.
        outside : (A,) bool, p outside the box of the voxel centres.
        """
        a = p.shape[1]
        u = self.u[:, :a]
        np.subtract(p, self.origin, out=u)
        u *= self.inv_h
        base, frac, inside = cell_of_columns(
            self.dims, u, self.frac[:, :a], self.fl[:, :a], self.i[:, :a]
        )
        idx = np.add(base, self.offs, out=self.idx[:, :a])  # (8, A) corner voxels
        gath = np.take(self.table, idx, out=self.g[:, :a], mode="clip")
        n = 4 * a
        rep = self.rep[:, :n]
        rep.reshape(3, a, 4)[...] = frac[:, :, None]
        corners = gath.view(np.float32).reshape(8, n)
        cx = lerp_corners_into(
            corners, rep[0], rep[1], rep[2], self.cz[:, :n], self.cy[:, :n], self.cx[:n]
        )
        vals = self.out[slot, :, :a]
        np.copyto(vals, cx.reshape(a, 4).T)
        d = vals[:3]
        norm = _norm(d)
        weak = norm < _NEAREST_BELOW
        if weak.any():
            k = np.flatnonzero(weak)
            near = self.table[idx[nearest_corner(frac[:, k]), k]].view(np.float32).reshape(-1, 4)
            d[:, k] = near[:, :3].T
            norm[k] = _norm(d[:, k])
        return vals, norm, ~inside


def _inv(norm: np.ndarray) -> np.ndarray:
    """1 / norm, with 0-length vectors mapped to 0 (not inf)."""
    return 1.0 / np.maximum(norm, np.float32(1e-12))


def _norm(v: np.ndarray) -> np.ndarray:
    """(A,) lengths of ``v (3, A)``."""
    return np.sqrt(np.einsum("ca,ca->a", v, v))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ca,ca->a", a, b)


def _align(v: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Flip the columns of ``v (3, A)`` that point away from ``ref`` (line fields)."""
    return v * np.where(_dot(v, ref) < 0, np.float32(-1), np.float32(1))


class _Growth:
    """Working set of the live strands (structure of arrays: vectors are (3, A), A live
    strands) and the per-root results (R roots).

    Attributes
    ----------
    buf : (R, ncol, 3) float32, mm; accepted points of every strand, root first.
    count : (R,) int64 accepted points per strand.
    length : (R,) float64 arc length, mm (filled by :meth:`finish`).
    reason : (R,) int8 ``STOP_*`` code.
    uniform : (R,) bool, every segment is one full step (no head projection).
    ids : (A,) root index of each working-set column.
    p : (3, A) float32 pending point, mm; d : (3, A) float32 unit direction of the last step.
    L : (A,) float32 accepted length, mm; seg : (A,) float32 length of the pending segment.
    l_max : (A,) float32 length limit, mm; alive : (A,) bool.
    seg_is_h : every ``seg`` equals the step h (skips refilling it).
    """

    def __init__(self, n_roots: int, ncol: int, chunk: int, h: np.float32) -> None:
        self.buf = np.empty((n_roots, ncol, 3), np.float32)
        self.count = np.full(n_roots, ncol, np.int64)
        self.length = np.zeros(n_roots, np.float64)
        self.reason = np.full(n_roots, STOP_LENGTH, np.int8)  # survivors hit the point budget
        self.uniform = np.ones(n_roots, bool)
        self.traj = np.empty((chunk, 3, max(n_roots, 1)), np.float32)
        self.col = 2  # buffer column of traj[0]
        self.n_traj = 0
        self.h = h

    def start(self, p: np.ndarray, d: np.ndarray, l_max: np.ndarray) -> None:
        """Working set of every root: pending points ``p (3, R)`` (mm), directions
        ``d (3, R)``, limits ``l_max (R,)`` float32 mm; the first segment is one step."""
        n = p.shape[1]
        self.ids = np.arange(n)
        self.p, self.d, self.l_max = p, d, l_max
        self.L = np.full(n, self.h, np.float32)
        self.seg = np.full(n, self.h, np.float32)
        self.seg_is_h = True
        self.alive = np.ones(n, bool)

    def stop(self, mask: np.ndarray, code: int, n_points: int) -> None:
        """Stop the strands of ``mask (A,)`` with ``n_points`` accepted points."""
        k = np.flatnonzero(mask)
        j = self.ids[k]
        self.reason[j], self.count[j], self.length[j] = code, n_points, self.L[k]
        self.alive[k] = False

    def accept(self) -> None:
        """Store the pending points (one column per step for the whole working set; stopped
        strands ignore theirs through ``count``) and add their segments to the lengths."""
        self.traj[self.n_traj, :, : self.ids.size] = self.p
        self.n_traj += 1
        self.L += self.seg

    def flush_and_compact(self) -> None:
        """Move the stored columns into ``buf`` and drop the dead strands from the working
        set."""
        n = self.n_traj
        if n:
            a = self.ids.size
            block = self.traj[:n, :, :a].transpose(2, 0, 1)
            self.buf[self.ids, self.col : self.col + n] = block
            self.col += n
            self.n_traj = 0
        k = np.flatnonzero(self.alive)
        self.ids, self.L, self.seg = self.ids[k], self.L[k], self.seg[k]
        self.l_max = self.l_max[k]
        self.p, self.d = self.p[:, k], self.d[:, k]
        self.alive = self.alive[k]
        self.seg_is_h = bool((self.seg == self.h).all())

    def finish(self) -> None:
        """Flush the last columns; the strands still alive keep ``STOP_LENGTH``."""
        self.flush_and_compact()
        self.length[self.ids] = self.L


@dataclass(frozen=True)
class _StepRules:
    """Constants of the step loop.

    h : step, mm (float32); occupancy_threshold : stop below this trilinear occupancy;
    directed : False for line fields; eps : head clearance, mm (float32); sdf : head SDF or
    None; compact_every : steps between compactions of the working set.
    """

    h: np.float32
    occupancy_threshold: float
    directed: bool
    eps: np.float32
    sdf: SdfFn | None
    compact_every: int


def grow_strands(
    field: OrientationField,
    roots: np.ndarray,
    normals: np.ndarray,
    samples: int = 100,
    step_mm: float = 1.0,
    max_length_mm: float | np.ndarray = 1000.0,
    sdf: SdfFn | None = None,
    min_length_mm: float | np.ndarray = MIN_LENGTH_MM,
    occupancy_threshold: float = 0.5,
    directed: bool = True,
    collision_eps_mm: float = 1.0,
    compact_every: int = 50,
    start: str = "root",
) -> GrownStrands:
    """Grow one strand per root through the field (§1.5 growth, §4.6 interpolation rule).

    Each strand starts with 2 steps of ``step_mm`` along its root normal n; its initial
    direction is ``d0 = normalise(F(root) - (F.n) n + 0.3 n)``. It then takes RK2 midpoint
    steps ``p <- p + h v`` with v the unit field at ``p + h/2 k1`` (k1 the unit field at p;
    the field at p is the trilinear interpolation, or the nearest corner's vector where the
    interpolation is shorter than 0.3). A strand stops when:

    * the new point leaves the grid or has trilinear occupancy < ``occupancy_threshold``
      (that point is dropped);
    * the new point would make it longer than ``max_length_mm`` (dropped; at most
      ``ceil(max_length_mm / step_mm) + 3`` points are stored);
    * ``sdf(p) < collision_eps_mm``: p is moved once by ``(eps - sdf) grad/|grad|``; the strand
      stops if the moved point still has ``sdf < eps / 2`` or moved less than a quarter step
      (it pushes into the head);
    * the turn from the previous direction is > 150 deg (between 60 and 150 deg the new
      direction is averaged with the previous one first);
    * ``|F| < 0.05`` at the current point (nothing to follow).

    Strands shorter than ``min_length_mm`` become invalid; the others are resampled to
    ``samples`` points uniform in arc length. Each strand grows on its own: a root grows the
    same strand among any other roots, to float32 rounding (the working set's size can move
    a sample or a length by an ulp); Grow grows only the strands it does not keep.

    Parameters
    ----------
    field : OrientationField (directed unless ``directed=False``).
    roots : (R, 3) float, mm, on the scalp.
    normals : (R, 3) float, outward scalp normals (normalised here).
    samples : points per output strand.
    step_mm : integration step h, mm (<= half the voxel size is advisable).
    max_length_mm : L_max, mm (the paper default is 1.05 x the longest source strand), or
        an (R,) array of per-root limits (e.g. for length variation).
    sdf : head signed distance ``points (N, 3) -> (d (N,), grad (N, 3))``, mm, positive
        outside; called once per step on the working set (plus once on projected points).
    min_length_mm : shorter strands become invalid, mm: a number or an (R,) array (e.g. 0
        for the tails of a mixed ``start``).
    occupancy_threshold : stop when trilinear occupancy falls below it.
    directed : False for line fields: every sampled vector is flipped to agree with the
        previous direction.
    collision_eps_mm : head clearance eps, mm.
    compact_every : drop dead strands from the working set every this many steps.
    start : ``"root"``: strands start on the scalp as above; ``"along"``: each strand goes on
        from a point of an existing one, ``normals`` its direction there: its first 2 steps
        and its initial direction d0 are along it (no scalp rule; e.g. a strand's tail grown
        on through the field from where it leaves its own example's label); or an (R,) bool
        array, True where a strand starts ``"along"`` (both kinds in one working set: one
        step loop instead of two, which is most of the cost when there are a few hundred).

    Returns
    -------
    GrownStrands.
    """
    roots, normals, l_max = _check_inputs(
        roots, normals, samples, step_mm, max_length_mm, compact_every
    )
    along = _start_mask(start, roots.shape[0])
    min_length = _per_root(min_length_mm, roots.shape[0], "min_length_mm")
    n_roots = roots.shape[0]
    if n_roots == 0:
        return _no_strands(samples)
    rules = _StepRules(
        np.float32(step_mm), occupancy_threshold, directed, np.float32(collision_eps_mm), sdf,
        compact_every,
    )
    ncol = int(np.ceil(l_max.max() / step_mm)) + 3
    sampler = _Sampler(field, n_roots)
    gr = _Growth(n_roots, ncol, compact_every, rules.h)
    _start(sampler, gr, roots, normals, l_max, along)
    _step_loop(sampler, gr, rules, ncol - 2)
    gr.finish()
    return _finish(gr, roots, samples, min_length)


def _start_mask(start, n: int) -> np.ndarray:
    """(n,) bool, True where a strand starts along its direction (``start`` of
    :func:`grow_strands`); ValueError for anything else."""
    if isinstance(start, str):
        if start not in ("root", "along"):
            raise ValueError(f"grow_strands: start must be 'root' or 'along', got {start!r}")
        return np.full(n, start == "along")
    mask = np.asarray(start)
    if mask.dtype != bool or mask.shape != (n,):
        raise ValueError(f"grow_strands: start must be 'root', 'along' or an ({n},) bool "
                         f"array, got {mask.dtype} {mask.shape}")
    return mask


def _per_root(value, n: int, name: str) -> np.ndarray:
    """``value`` (a number or (n,) array) as (n,) float64; ValueError otherwise."""
    try:
        return np.broadcast_to(np.asarray(value, np.float64), (n,))
    except ValueError as exc:
        raise ValueError(f"grow_strands: {name} must be a number or ({n},) array") from exc


def _check_inputs(roots, normals, samples, step_mm, max_length_mm, compact_every):
    """Validated inputs of :func:`grow_strands`: roots (R, 3) float32 mm, normals (R, 3)
    float32 and the per-root length limits (R,) float64 mm; ValueError otherwise."""
    roots = np.asarray(roots, dtype=np.float32)
    normals = np.asarray(normals, dtype=np.float32)
    if roots.ndim != 2 or roots.shape[1] != 3 or normals.shape != roots.shape:
        raise ValueError(
            f"grow_strands: roots {roots.shape} and normals {normals.shape} must both be (R, 3)"
        )
    if not (np.isfinite(roots).all() and np.isfinite(normals).all()):
        raise ValueError("grow_strands: roots or normals contain NaN or inf")
    try:
        l_max = np.broadcast_to(np.asarray(max_length_mm, np.float64), roots.shape[:1])
    except ValueError as exc:
        raise ValueError("grow_strands: max_length_mm must be a number or (R,) array") from exc
    if not (step_mm > 0 and np.all(l_max > 0)):
        raise ValueError("grow_strands: step_mm and max_length_mm must be > 0")
    if samples < 2:
        raise ValueError(f"grow_strands: samples must be >= 2, got {samples}")
    if compact_every < 1:
        raise ValueError(f"grow_strands: compact_every must be >= 1, got {compact_every}")
    return roots, normals, l_max


def _no_strands(samples: int) -> GrownStrands:
    """The result for zero roots: (0, samples, 3) points."""
    z = np.zeros(0, np.float32)
    return GrownStrands(np.zeros((0, samples, 3), np.float32), z.astype(bool), z,
                        z.astype(np.int8))


def _start(sampler: _Sampler, gr: _Growth, roots, normals, l_max, along) -> None:
    """Root and first point along the unit normal go to ``gr.buf``; the pending point is a
    second step along it and the initial direction ``d0 = normalise(F - (F.n) n + 0.3 n)``,
    or n itself where ``along`` (R,) bool (roots, normals (R, 3) float32 mm; l_max (R,)
    float64 mm)."""
    h = gr.h
    rt = np.ascontiguousarray(roots.T)
    nt = np.ascontiguousarray(normals.T)
    nt *= _inv(_norm(nt))
    d = nt.copy()
    if not along.all():
        f0 = sampler.sample(rt)[0][:3]
        d0 = f0 - _dot(f0, nt) * nt + np.float32(0.3) * nt
        d0 *= _inv(_norm(d0))
        d[:, ~along] = d0[:, ~along]
    gr.buf[:, 0] = roots
    gr.buf[:, 1] = (rt + h * nt).T
    gr.start(rt + 2 * h * nt, d, (l_max * (1 + 1e-6)).astype(np.float32))


def _step_loop(sampler: _Sampler, gr: _Growth, rules: _StepRules, n_steps: int) -> None:
    """At most ``n_steps`` steps of the whole working set. Step ``it`` accepts (or stops at)
    the pending point, buffer column ``2 + it``, and makes the next one."""
    for it in range(n_steps):
        if it and it % rules.compact_every == 0:
            gr.flush_and_compact()
            if gr.ids.size == 0:
                break
        vals, norm, outside = sampler.sample(gr.p, 0)
        _stop_pending(gr, vals[3], outside, rules.occupancy_threshold, 2 + it)
        gr.accept()
        _stop_weak(gr, norm, 3 + it)
        v = _rk2_direction(sampler, gr, vals[:3], norm, rules)
        _turn_rules(gr, v, 3 + it)
        _advance(gr, gr.p + rules.h * v, v, rules, 3 + it)


def _stop_pending(gr: _Growth, occupancy, outside, threshold: float, n_points: int) -> None:
    """Stop, without their pending point, the strands whose pending point is outside the
    grid, has occupancy ``(A,)`` below ``threshold`` or would exceed their length limit
    (``n_points`` points accepted)."""
    alive = gr.alive
    occ_bad = occupancy < threshold
    len_bad = (gr.L + gr.seg) > gr.l_max
    bad = (occ_bad | len_bad | outside) & alive
    if bad.any():
        gr.stop(bad & outside, STOP_GRID, n_points)
        gr.stop(bad & alive & occ_bad, STOP_OCCUPANCY, n_points)
        gr.stop(bad & alive, STOP_LENGTH, n_points)


def _stop_weak(gr: _Growth, norm: np.ndarray, n_points: int) -> None:
    """Stop the strands where ``|F| (A,)`` < 0.05 at the just accepted point."""
    weak = (norm < _WEAK) & gr.alive
    if weak.any():
        gr.stop(weak, STOP_WEAK, n_points)


def _rk2_direction(sampler: _Sampler, gr: _Growth, f1, norm1, rules: _StepRules):
    """RK2 midpoint direction (3, A) float32, unit: the field at ``p + h/2 k1`` with ``k1``
    the unit field ``f1 (3, A)`` (length ``norm1 (A,)``) at p; Euler where the midpoint
    field is weak; signs aligned to the previous direction for line fields."""
    k1 = f1 * _inv(norm1)
    if not rules.directed:
        k1 = _align(k1, gr.d)
    vals2, norm2, _ = sampler.sample(gr.p + (0.5 * rules.h) * k1, 1)
    v = vals2[:3] * _inv(norm2)
    if not rules.directed:
        v = _align(v, k1)
    bad_mid = norm2 < _WEAK  # midpoint undefined: Euler step
    if bad_mid.any():
        v[:, bad_mid] = k1[:, bad_mid]
    return v


def _turn_rules(gr: _Growth, v: np.ndarray, n_points: int) -> None:
    """Stop the strands turning by more than 150 deg from ``gr.d``; average ``v (3, A)``
    (in place) with ``gr.d`` where the turn exceeds 60 deg."""
    cos = _dot(v, gr.d)
    sharp = (cos < _COS_STOP) & gr.alive
    if sharp.any():
        gr.stop(sharp, STOP_TURN, n_points)
    soft = cos < _COS_SMOOTH
    if soft.any():
        vs = v[:, soft] + gr.d[:, soft]
        v[:, soft] = vs * _inv(_norm(vs))


def _advance(gr: _Growth, p_new: np.ndarray, v: np.ndarray, rules: _StepRules,
             n_points: int) -> None:
    """Make ``p_new (3, A)`` (mm, the full steps along ``v``) the pending points, after the
    head-collision projection; the segment lengths and directions follow."""
    moved = rules.sdf is not None and _collide(rules.sdf, gr, p_new, rules.eps, rules.h,
                                               n_points)
    if moved:
        step = p_new - gr.p
        gr.seg = _norm(step)
        gr.d = step * _inv(gr.seg)
        gr.seg_is_h = False
    else:
        if not gr.seg_is_h:
            gr.seg.fill(rules.h)
            gr.seg_is_h = True
        gr.d = v
    gr.p = p_new


def _collide(sdf: SdfFn, gr: _Growth, p_new: np.ndarray, eps, h, n_points: int) -> bool:
    """Project colliding points (in place in ``p_new (3, A)``) once out of the head and stop
    the strands that stay in. Returns whether any point moved."""
    dist, grad = _call_sdf(sdf, p_new.T)
    hit = np.flatnonzero(gr.alive & (dist < eps))
    if hit.size == 0:
        return False
    g = grad[hit].T
    moved = p_new[:, hit] + (eps - dist[hit]) * g * _inv(_norm(g))
    dist2, _ = _call_sdf(sdf, moved.T)
    short = _norm(moved - gr.p[:, hit]) < _STALL * h
    gr.uniform[gr.ids[hit]] = False
    fail = np.zeros(gr.alive.shape, bool)
    fail[hit] = (dist2 < 0.5 * eps) | short
    if fail.any():
        gr.stop(fail, STOP_HEAD, n_points)
    p_new[:, hit] = moved
    return True


def _call_sdf(sdf: SdfFn, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = np.ascontiguousarray(pts)
    dist, grad = sdf(pts)
    dist = np.asarray(dist, dtype=np.float32).reshape(-1)
    grad = np.asarray(grad, dtype=np.float32).reshape(-1, 3)
    if dist.shape[0] != pts.shape[0] or grad.shape[0] != pts.shape[0]:
        raise ValueError("grow_strands: sdf must return d (N,) and grad (N, 3) for N points")
    return dist, grad


def _finish(gr: _Growth, roots, samples, min_length_mm) -> GrownStrands:
    valid = gr.length >= min_length_mm
    points = np.repeat(roots[:, None, :], samples, axis=1).astype(np.float32)
    # Strands made only of full steps are uniform in arc length already: resample them by
    # fractional index; the others (projected near the head) by arc length.
    fast = np.flatnonzero(valid & gr.uniform)
    if fast.size:
        points[fast] = _resample_uniform(gr.buf, fast, gr.count[fast], samples)
    slow = valid & ~gr.uniform
    if slow.any():
        cols = np.arange(gr.buf.shape[1])[None, :]
        sel = (cols < gr.count[:, None]) & slow[:, None]
        points[slow] = resample_ragged(gr.buf[sel], gr.count[slow], samples)
    return GrownStrands(
        points=points,
        valid=valid,
        length_mm=np.where(valid, gr.length, 0.0).astype(np.float32),
        stop_reason=gr.reason,
    )


def _resample_uniform(buf: np.ndarray, rows: np.ndarray, counts: np.ndarray, samples: int):
    """Resample equally spaced polylines ``buf[rows, :counts]`` to ``samples`` points."""
    q = np.linspace(0.0, 1.0, samples)[None, :] * (counts - 1)[:, None]
    i0 = np.minimum(np.floor(q).astype(np.int64), (counts - 2)[:, None])
    t = (q - i0).astype(np.float32)[..., None]
    r = rows[:, None]
    a = buf[r, i0]
    out = a + t * (buf[r, i0 + 1] - a)
    out[:, -1] = buf[rows, counts - 1]
    return out


def mirror_strands(
    points: np.ndarray, valid: np.ndarray, mirror: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Mirror a hairstyle under M = diag(-1, 1, 1): ``X'_i = M X_{sigma(i)}`` (§1.6).

    Parameters
    ----------
    points : (R, n, 3) float, mm.
    valid : (R,) bool.
    mirror : (R,) int permutation sigma; root sigma(i) is the mirror image of root i.

    Returns
    -------
    points' : (R, n, 3) same dtype; valid' : (R,) bool.
    """
    points = np.asarray(points)
    valid = np.asarray(valid, dtype=bool)
    sigma = np.asarray(mirror)
    r = points.shape[0]
    if points.ndim != 3 or points.shape[2] != 3 or valid.shape != (r,):
        raise ValueError(f"mirror_strands: points {points.shape} / valid {valid.shape} mismatch")
    if sigma.shape != (r,) or not np.issubdtype(sigma.dtype, np.integer):
        raise ValueError(f"mirror_strands: mirror must be (R,) int, got {sigma.shape}")
    if not np.array_equal(np.sort(sigma), np.arange(r)):
        raise ValueError("mirror_strands: mirror is not a permutation of 0..R-1")
    out = points[sigma].copy()
    out[..., 0] *= -1
    return out, valid[sigma].copy()


def mean_closest_point_distance(
    a_points: np.ndarray, b_points: np.ndarray, symmetric: bool = False
) -> float:
    """Mean distance (mm) from every point of A to its closest point of B.

    Parameters
    ----------
    a_points, b_points : (..., 3) float, mm (e.g. the valid strands ``X[valid]``).
    symmetric : average the A->B and B->A means instead.
    """
    a = np.asarray(a_points, dtype=np.float64).reshape(-1, 3)
    b = np.asarray(b_points, dtype=np.float64).reshape(-1, 3)
    if a.shape[0] == 0 or b.shape[0] == 0:
        raise ValueError("mean_closest_point_distance: empty point set")
    ab = float(cKDTree(b).query(a, workers=-1)[0].mean())
    if not symmetric:
        return ab
    return 0.5 * (ab + float(cKDTree(a).query(b, workers=-1)[0].mean()))
