"""Example retrieval: the database example and strand that best match a stroke (ALGORITHMS §3).

For a stroke U = {u_i} (m, 2) px, drawn root -> tip and already prepared (§3.2,
:func:`hairgraph.hair.strokes.prepare_stroke`), and a strand S = {s_j} projected with the
photo's camera:

* Eq. 1  ``D(U, S) = sum_i min_j ||u_i - s_j||`` (px), :func:`stroke_distance`;
* Eq. 2  ``D(U, E) = min_{S in E} D(U, S)``.

``direction=True`` selects the optional direction-aware variant of §3.3 (off by default, as in
the paper): ``D_dir = sum_i min_j (||u_i - s_j|| + lambda_o rho (1 - t_U,i . t_S,j))
+ lambda_r ||u_1 - s_1||`` with directed unit tangents (central differences of the projected
polylines, root -> tip), ``rho`` = stroke length / m, ``lambda_o = 0.5``, ``lambda_r = 1``.

With an occluder (``project_coarse(..., occlusion=...)``, :mod:`hairgraph.hair.occlusion`),
samples hidden behind the head are replaced by visible samples of their strand before
anything else is built, so every D below is over the visible samples, exactly.

Search (§3.4), exact on the data searched:

1. per photo, :func:`project_coarse` projects the coarse copy once into a
   :class:`ProjectedDatabase` (samples, per-strand boxes, roots), reused by every stroke;
2. per stroke, :func:`retrieve` seeds the per-example best distances with the 200 strands whose
   projected root is nearest u_1 plus each example's nearest-root strand, bounds every strand
   from below by its box (``LB = sum_{i in I} dist(u_i, box)`` on |I| = 12 evenly spaced stroke
   points, computed on 3 of them first to drop the hopeless strands, then each example's
   strand of smallest LB evaluated to tighten that example's own best), evaluates Eq. 1
   best-first in chunks of 4096 sorted by LB (a strand whose exact partial sum, from the 12
   bound points on, exceeds its threshold is not finished; a strand whose LB exceeds its own
   example's best so far is skipped), and stops when the next LB exceeds the K-th best example
   distance, so the K best examples and each one's best strand are exactly those of brute
   force over the coarse copy (ties go to the lowest example, then strand index);
3. the best ``refine`` examples are searched again over all their full-resolution strands
   (projected once per example and memoised in the :class:`ProjectedDatabase`) with the same
   bounds, one example at a time (:func:`refine_examples` seeds each with the coarse pass's
   best strand of the example instead of a pinned coarse pass: same result; a given seed is
   evaluated first, and the root seeds then stop at its D).

Example bound (coarse pass, :meth:`ProjectedDatabase.add_stroke_indexes`, which the stroke
editor calls): per photo, each example's projected coarse samples are also rasterised into a
distance field (:class:`hairgraph.hair.example_bound.ExampleBound`); per stroke,
``LB(E) = sum_i min_{s in E} ||u_i - s||`` (from the field, less two cells a point) is at
most D(U, E). An example whose LB exceeds its cap (the smaller of its best so far and the
keep-th best) cannot change the result: its strands are skipped by the pilot, the sample
bound (without reading their best distances) and the box bound.

Dropping strands in the coarse copy has no bound (neighbouring roots carry near-identical
strands, §3.4 step 5); dropping samples does: :func:`subsample_bound` gives the exact h_S with
``D(U, S') - m h_S <= D(U, S)`` (§3.4 step 4), see :meth:`ProjectedDatabase.subsample_bound`.

Sample bound (default for the coarse pass): per photo the coarse samples are also bucketed
into 2 px grid cells (:class:`_Grid`, a counting sort); per stroke, ``LB(S) = sum_i
min(d_i(S), R)`` over all m stroke points with R = 1.2 thr / m, d_i found among the samples
within R of u_i (exact there); a strand with no sample within R of any point has
D >= m R > thr. A pilot (every 4th point, R / 2.4, at most 0.5M pairs) first evaluates the
strands nearest the stroke to lower thr. Over 24M (point, sample) pairs (keep = every
example; long strokes far from the hair), R is shrunk to about 4M pairs: the examples whose best is
below m R are then exact, the others are searched with the box bound. The refinement uses it
too (each projected full-resolution example gets its own grid); for ``pin``, the box bound
above is used.

Stored projections: :meth:`ProjectedDatabase.to_arrays` gives every array the search needs
(samples, boxes, roots, validity, indices, the sample grid, h_S where computed) and
:meth:`ProjectedDatabase.from_arrays` reuses them as they are (memory-mapped ``.npy`` files
stay memory-mapped), so a later session pays no per-photo work; ``full_store`` does the same
for the projected full-resolution examples.

Measured on the built-in database (benchmarks/editor_retrieve.py: 164 x 2,500 x 26 coarse,
10,000 x 100 full; 29 strokes of 4-138 points, a shared 2-core machine at load ~1.3), before /
after the shrunk radius, per-example caps, seeded refinement and the sample-bound kernel
reading one float per strand: ranking with 4 refined examples, median 54 / 40 ms, max 701 /
226 ms (a 138-point stroke 12 px from any strand); NearestExample's keep = all examples,
median 446 / 160 ms, max 1,588 / 808 ms. Results identical (examples, strands, D).

Measured again (the same benchmark's strokes of 72-138 points, the code before and after
interleaved in one process, fastest of 5 runs each, a shared 2-core machine at load ~2):
before / after the Eq. 1 kernel taking 4 stroke points per pass over a strand's samples,
the branch-free sample-bound kernel (4 stroke points at a time on a full-resolution
example's grid, whose per-strand bests then stay in cache), its work arrays kept between
calls, and the refinement evaluating its given seed before the 200 root seeds (which then
stop at its D), warm ranking: 138 pts 208 / 123 ms, 132 pts 152 / 99 ms, 97 pts 105 / 66
ms, 110 pts 67 / 55 ms, 94 pts 58 / 49 ms, 87 pts 50 / 39 ms, 72 pts 61 / 45 ms; results
identical. What is left over 50 ms is the coarse pass of strokes far from every strand (keep
= 5 examples, the 5th at D/m ~ 19 px, so R ~ 24 px): 6-8M (point, sample) pairs on the coarse
grid at ~8 ns a pair, the per-strand bests read at random over 410,000 strands; renumbering
the strands root-major, splitting them into cache-sized parts or taking the points 4 at a
time there gave no gain.

Chunks (coarse pass, built with the example bound): the examples' samples are also kept in
chunks of whole examples of at most 16,384 strands, a grid each (:class:`_Chunks`), and a
sample bound of over 1M pairs whose discs overlap runs chunk by chunk with the stroke points
eight at a time: a chunk's per-strand bests stay in a core's cache, and chunks of examples the
example bound ruled out are skipped. The exact distances of large selections run on two
threads, and the refinement (which starts from the coarse pass's best strand) skips the pilot.

Measured (the editor benchmark's 29 strokes ranked as Retrieve ranks them; the code before
the example bound and after the chunks interleaved in one process, fastest of 7 each, a
shared 2-core machine whose speed drifts by half between runs): median 29.0 / 22.6 ms, all
29 strokes 1,145 / 902 ms; 138 pts 117 / 74 ms, 132 pts 123 / 71 ms, 97 pts 101 / 80 ms,
110 pts 59 / 55 ms; results identical. Step by step (each interleaved with the step before):
the example bound -9 % of the sum (on the 138-point stroke's coarse pass, 70 points at
10 px, R = 24 px, 8.4M pairs, it leaves 55 % of the strands and the sample bound takes 50 ms
instead of 92; fields of 2 px cells gave the same times); the split distances -3 %; the
refinement without its pilot -10 %; the chunks -8 % (138 pts 74 -> 56 ms). Tried and not
kept: the refinement's examples on two threads (no gain: their searches already use both
cores), the pilot on the chunks (+4 %), a radius slack of 1.6 (-5 % here, +3 % without the
chunks), fewer root seeds in the refinement (-2 %).

SIMD, exhaustive refinement, root tree: the Eq. 1 kernel takes 8 stroke points per pass in
one SIMD register (compiled with LLVM's SLP vectoriser, :mod:`hairgraph.hair.slp`; 4-5x
faster per strand); a refinement whose sample bound would need over 250,000 pairs evaluates
all of the example's strands against its seed's D instead (since replaced by the box bound
over every point, below);
the editor's seeds take the 200 nearest roots from a k-d tree (:class:`_RootTree`, built by
:meth:`ProjectedDatabase.add_stroke_indexes`). Measured the same way, each step against the
one before: -19 % of the 29 strokes' sum for the kernel, then -5 % for the exhaustive
refinement and the tree (138 pts 56.8 -> 51.9 -> 40.3 ms); benchmarks/editor_retrieve.py
then gives a warm median of 13-14 ms and a max of 40-42 ms (three runs), results identical.

Box bound over every stroke point (:func:`_box_search`, :func:`_box_all`, compiled:
:func:`hairgraph.hair.retrieval_kernels.box_bound_sums`): ``LB(S) = sum_{i=1..m}
dist(u_i, box(S))`` with all m points rather than 12. Compared with the full threshold it is
far stronger (a strand must have its box within about thr / m of every point), and it costs
m box distances a strand, eight strands per SIMD pass, whatever R: where the sample bound
needs many pairs (long strokes, strokes far from the hair, keep = every example) it takes
over (:func:`_box_is_cheaper`). On the coarse copy it runs through bundles
(:class:`_Bundles`, built by :meth:`ProjectedDatabase.add_stroke_indexes`): each example's
strands sorted by the Z-order of their boxes, 20 a bundle under the box of their boxes, so
one bundle over its cap drops 20 strands. At the final threshold of the editor benchmark's
long strokes it leaves 0.6-4 % of the coarse copy's 410,000 strands and 1-17 % of a
refined example's 10,000 far from the stroke (the 12-point bound: most of them; near it,
two thirds, where the sample bound is cheap). The refinement evaluates its survivors in
one pass (:func:`_box_all`), the coarse pass best first, after the bundles' own pilot
(:func:`_box_pilot`). Measured on the 29 strokes (warm, on an idle machine that still drifts
by a fifth between runs), the box bound alone: 138 pts 77 -> 47 ms, 97 pts 61 -> 40 ms,
72 pts 46 -> 38 ms; NearestExample's keep = all examples median 88 -> 44 ms, max 317 -> 78
ms. With the bundles' pilot, the one-pass refinement and the editor's seeds from the root
tree alone (7 runs): median 22-26 ms, max 45-57 ms, where it was 24 and 65 ms; results
identical throughout. Tried and not kept (docs/editor.md lists them): four boxes a strand
after the one box, skipping a strand's pieces in the exact distances, and others.

Measured (benchmarks/retrieve.py, 128 x 2,500 x 26 coarse, a shared 2-core machine, noisy):
1.6 s per photo; per stroke 35 ms median for the coarse pass (130 ms with the box bound
alone) and 48 ms median with the refinement of 4 examples of 10,000 x 100 once their
projections are memoised (a first refinement of an example adds about 0.3 s: projection and
grid). The exact distances and the sample bound are compiled loops
(:mod:`hairgraph.hair.retrieval_kernels`; the bound runs on two threads); before them the
coarse pass took 111 ms, 60 % of it in ``np.minimum.at``. Reloading the stored projection
(166 MiB): 6 ms from memory-mapped ``.npy`` files, 0.4 s from an ``.npz``.

Arithmetic is float32 on samples, sums in float64; box bounds are shrunk by a relative 1e-5 so
float rounding can never make a bound exceed the distance it bounds.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.spatial import cKDTree

from hairgraph.errors import DataError
from hairgraph.hair.example_bound import ExampleBound
from hairgraph.hair.occlusion import HeadOcclusion
from hairgraph.hair.retrieval_kernels import (
    GROUP,
    box_bound_sums,
    bucket_samples,
    disc_chords,
    root_distances,
    sample_bound_group_sums,
    sample_bound_sums_into,
    strand_boxes,
    strand_distances,
    strand_distances_eq1,
    update_bests,
)

#: §3.3 direction-aware variant: weight of the tangent term (times rho px).
LAMBDA_O = 0.5
#: §3.3 direction-aware variant: weight of the root term.
LAMBDA_R = 1.0
#: §3.4: strands evaluated exactly per best-first chunk.
CHUNK = 4096
#: §3.4 step 1: strands seeded by the nearest projected roots.
SEED_COUNT = 200
#: §3.4 step 2: stroke points of the box lower bound.
LB_POINTS = 12
#: Of those, evaluated on every strand before the rest are added to the survivors.
_LB_FIRST = 3
#: Relative shrink of lower bounds (float32 rounding margin).
_LB_SHRINK = 1.0 - 1e-5
#: Samples per temporary block in :func:`subsample_bound`.
_BLOCK_ELEMENTS = 1 << 21
#: Sample bound: cell size (px) of the sample grid, grown so it has at most this many cells.
_GRID_CELL = 2.0
_GRID_MAX_CELLS = 1 << 22
#: Sample bound radius R = _GRID_SLACK * thr / m (> thr / m: strands with no sample within R
#: of any stroke point have D >= m R > thr).
_GRID_SLACK = 1.2
#: Pilot of the sample bound: every _PILOT_STEP-th stroke point, _PILOT best strands.
_PILOT_STEP = 4
_PILOT = 256
_PILOT_RAD = 0.5
#: (stroke point, sample) pairs of the sample bound (~20 ns a pair on 2 threads on the
#: built-in database): up to _GRID_FULL_BUDGET its radius covers every example; beyond, it is
#: shrunk to about _GRID_BUDGET pairs and the examples it then does not cover are left to the
#: box bound (see :func:`_grid_candidates`; keep = all examples, NearestExample's, needs the
#: worst example's radius).
_GRID_FULL_BUDGET = 24_000_000
_GRID_BUDGET = 4_000_000
#: The box bound over every stroke point replaces the sample bound when the latter would
#: need more (stroke point, sample) pairs than these (see :func:`_box_is_cheaper`): in a
#: search of one group from a given seed (the refinement, :func:`_box_all`; on the editor
#: benchmark's strokes, a refined example's search at 134-200K pairs takes 5-7 ms either
#: way, at 300-800K 2.5-7 ms against 5-10 ms, at 30-80K 3 ms against 2-3 ms), and
#: in a coarse pass with bundles (:class:`_Bundles`) after the pilot (the benchmark's strokes
#: of 72-138 points needing 2.6-10M pairs 15-40 % faster, one of 52 points needing 0.65M
#: pairs 30 % slower). The coarse pass counts the pairs before its pilot: over the limit it
#: takes the bundles' pilot (:func:`_box_pilot`) instead of the sample bound's, at a fraction
#: of its cost, and then the box bound unless the pairs have fallen below (97-138 points
#: 15-30 % faster than after the sample bound's pilot).
_REFINE_BOX_PAIRS = 100_000
_COARSE_BOX_PAIRS = 2_000_000
#: Bundles nearest the stroke whose strands :func:`_box_pilot` evaluates.
_BOX_PILOT = 64
#: Strands per bundle of the box bound (:class:`_Bundles`).
BUNDLE = 20
#: :func:`coarse_distances` searches at most this many examples one by one (each alone is
#: cheaper than a pass over every example's samples).
_FEW_EXAMPLES = 16
#: Most pairs of the pilot (it only lowers the threshold; its radius is shrunk beyond).
_PILOT_BUDGET = 500_000

#: Pairs above which the sample bound runs on two threads.
_SPLIT_PAIRS = 200_000
#: (strand, stroke point) pairs above which the exact distances run on two threads.
_SPLIT_EVAL = 100_000
#: :class:`_Chunks`: strands per chunk (the grouped sample bound's 32 bytes a strand, 512 KB,
#: then stay in a core's 1 MB L2 cache), cell size relative to the sample grid's, and the
#: (point, sample) pairs from which the coarse pass takes the chunks rather than the one grid.
_CHUNK_STRANDS = 16_384
_CHUNK_CELL = 2
_CHUNK_PAIRS = 1_000_000
#: The sample bound takes the stroke points GROUP (8) at a time when R is at least this many
#: times their median spacing (their discs then overlap enough for a group to visit fewer
#: samples than its points one by one).
_GROUP_SPACING = 1.0
#: ... and when the set has at most this many strands (the group's bests, 32 bytes a strand,
#: then stay in cache; over the coarse copy's 410,000 strands the grouped pass is slower).
_GROUP_STRANDS = 65_536
_POOL = ThreadPoolExecutor(max_workers=2, thread_name_prefix="retrieval")
#: Free work arrays of the sample bound by strand count (:func:`_take_work`), and their lock.
_WORK: dict[int, list] = {}
_WORK_LOCK = threading.Lock()

#: Project full-resolution examples with a sample grid (sample bound in the refinement).
_FULL_GRID = True
#: Keys :meth:`ProjectedDatabase.from_arrays` requires.
_PD_KEYS = ("uv", "lo", "hi", "roots", "valid", "root_index", "sample_index")

FullStrands = Callable[[int], tuple[np.ndarray, np.ndarray]]
#: ``full_store(e, make) -> arrays`` (see :class:`ProjectedDatabase`).
FullStore = Callable[[int, Callable[[], dict]], dict]


class RetrievalError(DataError):
    """A stroke, pin or database array handed to retrieval is unusable."""


# ----------------------------------------------------------------------------------------------
# Stroke and strand kernels
# ----------------------------------------------------------------------------------------------


def directed_tangents(points: np.ndarray) -> np.ndarray:
    """Unit tangents of polylines, root -> tip (central differences, one-sided at the ends).

    Parameters
    ----------
    points : (..., n, 2) float, px.

    Returns
    -------
    (..., n, 2) float32; zero where the polyline does not move (or n == 1).
    """
    p = np.asarray(points, dtype=np.float32)
    if p.shape[-2] < 2:
        return np.zeros_like(p)
    t = np.gradient(p, axis=-2)
    norm = np.sqrt(np.sum(t * t, axis=-1, keepdims=True))
    return np.divide(t, norm, out=np.zeros_like(t), where=norm > 0).astype(np.float32)


@dataclass(frozen=True)
class _Stroke:
    """A stroke ready for the kernels: points, and for ``direction`` its tangents and weights."""

    uv: np.ndarray  # (m, 2) float32 px
    direction: bool
    tangent: np.ndarray | None  # (m, 2) float32
    w_orient: float  # lambda_o * rho, px
    lambda_r: float

    @property
    def m(self) -> int:
        return len(self.uv)

    @property
    def order(self) -> np.ndarray:
        """Stroke point order of :func:`_evaluate`: the |I| = 12 bound points, then the rest
        (the partial sum over the first can stop a strand); :func:`_point_order`."""
        return _point_order(self.m)


def _as_stroke(stroke_uv, direction: bool, lambda_o: float, lambda_r: float) -> _Stroke:
    u = np.asarray(stroke_uv, dtype=np.float32)
    if u.ndim != 2 or u.shape[1] != 2 or len(u) < 1:
        raise RetrievalError(f"stroke must be an (m, 2) array with m >= 1, got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise RetrievalError("stroke has non-finite points")
    if not direction:
        return _Stroke(u, False, None, 0.0, 0.0)
    length = float(np.sum(np.linalg.norm(np.diff(u.astype(np.float64), axis=0), axis=1)))
    rho = length / len(u)
    return _Stroke(u, True, directed_tangents(u), float(lambda_o) * rho, float(lambda_r))


def _run_starts(a: np.ndarray) -> np.ndarray:
    """(len(a),) bool: where a run of equal values of ``a`` (1-d) starts."""
    starts = np.empty(len(a), dtype=bool)
    if len(a):
        starts[0] = True
        np.not_equal(a[1:], a[:-1], out=starts[1:])
    return starts


def _unique(a: np.ndarray) -> np.ndarray:
    """The distinct values of an int array, ascending: ``np.unique`` by sorting (numpy 2.4's
    hash-based ``np.unique`` takes 730 us for 4,560 strand indices, a sort 100 us)."""
    a = np.sort(np.asarray(a, dtype=np.int64).ravel())
    return a[_run_starts(a)]


def _in_sorted(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The values of ``a`` that are in ``b`` (sorted ascending), in a's order."""
    if not len(b):
        return a[:0]
    at = np.searchsorted(b, a).clip(0, len(b) - 1)
    return a[b[at] == a]


def _two_threads(run: Callable, first: tuple, second: tuple) -> tuple:
    """``(run(*first), run(*second))``, the second on a worker thread while this one runs the
    first (the kernels release the GIL; one hand-off instead of two, the editor benchmark's
    rankings 4 % faster than with both on the workers)."""
    later = _POOL.submit(run, *second)
    return run(*first), later.result()


def _in_halves(run: Callable[[int, int], np.ndarray], count: int, m: int) -> np.ndarray:
    """``run(0, count)`` for ``count`` independent strands against ``m`` stroke points, or,
    over _SPLIT_EVAL (strand, point) pairs, ``run`` on two halves on two threads
    (:func:`_two_threads`; the first half a multiple of 8 strands, the kernels' lanes),
    concatenated."""
    if count * m < _SPLIT_EVAL:
        return run(0, count)
    mid = count // 2 // 8 * 8
    return np.concatenate(_two_threads(run, (0, mid), (mid, count)))


def _evaluate_into(st: _Stroke, sset: _Set, sel: np.ndarray, thr, bests: _Bests,
                   done: np.ndarray) -> None:
    """Evaluate the strands ``sel`` exactly against ``thr`` (:func:`_evaluate`), into
    ``bests``, and mark them ``done``."""
    if len(sel):
        bests.update(sel, _evaluate(st, sset.uv, sel, thr), sset.block)
        done[sel] = True


def _root_term(st: _Stroke, g: np.ndarray) -> np.ndarray:
    """§3.3 root term ``lambda_r ||u_1 - s_1||`` of a chunk (C, n, 2): (C,) float64."""
    r = g[:, 0, :] - st.uv[0]
    return st.lambda_r * np.sqrt(np.sum(r * r, axis=1, dtype=np.float32)).astype(np.float64)


def _evaluate(st: _Stroke, uv: np.ndarray, sel: np.ndarray, thr=np.inf) -> np.ndarray:
    """Exact distances of the strands ``uv[sel]`` (uv (N, n, 2) float32 px): (C,) float64 px.

    ``thr`` (a float, or (C,) float64 per strand): the 12 bound points are summed first
    (``_Stroke.order``), and from then on a strand whose partial sum exceeds its threshold
    gets inf (its distance is > thr); the others get their exact distance, summed in the same
    order whatever ``thr``."""
    sel = np.asarray(sel, dtype=np.int64)
    thr = np.ascontiguousarray(np.broadcast_to(np.asarray(thr, np.float64), sel.shape))
    if not st.direction:
        first = len(_lb_points(st.m))
        return _in_halves(lambda a, b: strand_distances_eq1(st.uv, uv, sel[a:b], st.order,
                                                            first, thr[a:b]), len(sel), st.m)
    g = uv[sel]
    base, tg, tu = _root_term(st, g), directed_tangents(g), st.tangent
    return strand_distances(st.uv, uv, sel, st.order, len(_lb_points(st.m)), base, thr,
                            tu, tg, np.float32(st.w_orient))


def stroke_distance(
    stroke_uv: np.ndarray,
    strands_uv: np.ndarray,
    valid: np.ndarray | None = None,
    *,
    direction: bool = False,
    lambda_o: float = LAMBDA_O,
    lambda_r: float = LAMBDA_R,
    chunk: int = CHUNK,
) -> np.ndarray:
    """Eq. 1, ``D(U, S) = sum_i min_j ||u_i - s_j||``, of one stroke against many strands.

    Parameters
    ----------
    stroke_uv : (m, 2) float, px, root -> tip.
    strands_uv : (S, n, 2) float, px, projected strands, root first.
    valid : (S,) bool or None; invalid strands (and strands with non-finite samples) get inf.
    direction : the §3.3 direction-aware variant instead of Eq. 1.
    lambda_o, lambda_r : its tangent and root weights.
    chunk : strands per block; temporaries are (chunk, n) float32 (no (S, m, n) array).

    Returns
    -------
    (S,) float64, px.
    """
    st = _as_stroke(stroke_uv, direction, lambda_o, lambda_r)
    s = np.asarray(strands_uv, dtype=np.float32)
    if s.ndim != 3 or s.shape[2] != 2 or s.shape[1] < 1:
        raise RetrievalError(f"strands must be an (S, n, 2) array, got {s.shape}")
    ok = np.all(np.isfinite(s), axis=(1, 2))
    if valid is not None:
        ok &= np.asarray(valid, dtype=bool).reshape(len(s))
    out = np.full(len(s), np.inf)
    idx = np.flatnonzero(ok)
    for a in range(0, len(idx), max(1, int(chunk))):
        sel = idx[a:a + chunk]
        out[sel] = _evaluate(st, s, sel)
    return out


def _gap2(lo: np.ndarray, hi: np.ndarray, c, out: np.ndarray, tmp: np.ndarray) -> None:
    """out = max(lo - c, c - hi, 0)^2, one axis of the point-to-box distance."""
    np.subtract(lo, c, out=out)
    np.subtract(c, hi, out=tmp)
    np.maximum(out, tmp, out=out)
    np.maximum(out, 0.0, out=out)
    np.multiply(out, out, out=out)


def _lb_sum(u: np.ndarray, lox, loy, hix, hiy) -> np.ndarray:
    """sum over stroke points u (k, 2) of the distance to boxes [lo, hi]: (N,) float32."""
    out = np.zeros(len(lox), dtype=np.float32)
    a, b, tmp = np.empty_like(out), np.empty_like(out), np.empty_like(out)
    for ux, uy in u:
        _gap2(lox, hix, ux, a, tmp)
        _gap2(loy, hiy, uy, b, tmp)
        a += b
        np.sqrt(a, out=a)
        out += a
    return out


@lru_cache(maxsize=1024)
def _lb_points(m: int) -> np.ndarray:
    """Indices of the |I| = 12 evenly spaced stroke points of the box bound (all if m < 12);
    read-only (memoised: every exact evaluation asks)."""
    pts = np.unique(np.round(np.linspace(0, m - 1, min(m, LB_POINTS))).astype(int))
    pts.setflags(write=False)
    return pts


@lru_cache(maxsize=1024)
def _point_order(m: int) -> np.ndarray:
    """(m,) int64, read-only: the :func:`_lb_points` of m stroke points, then the others in
    order (memoised: a ranking asks for it on every kernel call)."""
    pts = _lb_points(m)
    rest = np.ones(m, dtype=bool)
    rest[pts] = False
    order = np.concatenate([pts, np.flatnonzero(rest)]).astype(np.int64)
    order.setflags(write=False)
    return order


def box_lower_bound(
    stroke_uv: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    valid: np.ndarray | None = None,
    *,
    roots: np.ndarray | None = None,
    lambda_r: float = LAMBDA_R,
) -> np.ndarray:
    """§3.4 step 2: ``LB(S) = sum_{i in I} dist(u_i, box(S)) <= D(U, S)``.

    Parameters
    ----------
    stroke_uv : (m, 2) float, px.
    lo, hi : (S, 2) float, px, per-strand bounding boxes of the projected samples.
    valid : (S,) bool or None; invalid strands get inf.
    roots : (S, 2) px or None; if given, ``lambda_r ||u_1 - s_1||`` is added, which makes the
        bound valid for the direction-aware variant (whose tangent term is >= 0).

    Returns
    -------
    (S,) float64, px; shrunk by a relative 1e-5 (float rounding margin).
    """
    u = _as_stroke(stroke_uv, False, 0.0, 0.0).uv
    lo = np.asarray(lo, dtype=np.float32)
    hi = np.asarray(hi, dtype=np.float32)
    cols = [np.ascontiguousarray(c) for c in (lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])]
    lb = _lb_sum(u[_lb_points(len(u))], *cols).astype(np.float64)
    if roots is not None:
        r = np.asarray(roots, dtype=np.float32) - u[0]
        lb += lambda_r * np.sqrt(np.sum(r * r, axis=1, dtype=np.float32))
    lb *= _LB_SHRINK
    if valid is not None:
        lb[~np.asarray(valid, dtype=bool)] = np.inf
    return lb


def subsample_bound(
    full_uv: np.ndarray, kept_uv: np.ndarray, valid: np.ndarray | None = None
) -> np.ndarray:
    """§3.4 step 4: h_S, the largest distance from a full-resolution sample to its nearest
    kept sample, so that ``D(U, S') - m h_S <= D(U, S) <= D(U, S')`` for every stroke.

    Parameters
    ----------
    full_uv : (S, n, 2) float, px, projected full-resolution strands.
    kept_uv : (S, n', 2) float, px, the same strands' kept samples as searched (the coarse
        copy's own, rounded, samples: the left inequality then holds exactly).
    valid : (S,) bool or None; invalid strands get inf.

    Returns
    -------
    (S,) float64, px.
    """
    f = np.asarray(full_uv, dtype=np.float32)
    k = np.asarray(kept_uv, dtype=np.float32)
    if f.ndim != 3 or k.ndim != 3 or len(f) != len(k) or f.shape[2] != 2 or k.shape[2] != 2:
        raise RetrievalError(f"subsample_bound: shapes {f.shape} / {k.shape} do not match")
    out = np.empty(len(f), dtype=np.float64)
    step = max(1, _BLOCK_ELEMENTS // max(1, f.shape[1] * k.shape[1]))
    for a in range(0, len(f), step):
        d = f[a:a + step, :, None, :] - k[a:a + step, None, :, :]
        d2 = np.einsum("snkc,snkc->snk", d, d)
        out[a:a + step] = np.sqrt(d2.min(axis=2).max(axis=1))
    out[~np.isfinite(out)] = np.inf
    if valid is not None:
        out[~np.asarray(valid, dtype=bool)] = np.inf
    return out


# ----------------------------------------------------------------------------------------------
# Projected strand sets
# ----------------------------------------------------------------------------------------------


@dataclass(eq=False)
class _Grid:
    """The projected samples of a strand set bucketed into square cells of ``cell`` px for the
    sample bound (§3.4; a KD-tree alternative): samples sorted by cell index ``row * cols +
    col`` (a counting sort), so the samples of the cells ``c0..c1`` of one row are one
    contiguous run ``start[row * cols + c0] : start[row * cols + c1 + 1]``. Cell coordinates
    are clipped (monotone), so samples outside the covered area sit in the edge cells and are
    never missed."""

    start: np.ndarray  # (rows * cols + 1,) int64, each cell's first sample
    x: np.ndarray  # (K,) float32 px
    y: np.ndarray  # (K,) float32 px
    strand: np.ndarray  # (K,) int32 flat strand index
    x0: float
    y0: float
    cell: float
    cols: int
    rows: int

    @classmethod
    def build(cls, uv: np.ndarray, ok: np.ndarray) -> _Grid:
        idx = np.flatnonzero(ok)
        pts = uv[idx].reshape(-1, 2)
        sub = pts[:: max(1, len(pts) // 65536)].astype(np.float64)
        lo = np.quantile(sub, 0.001, axis=0) if len(sub) else np.zeros(2)
        hi = np.quantile(sub, 0.999, axis=0) if len(sub) else np.ones(2)
        extent = np.maximum(hi - lo, _GRID_CELL)
        cell = max(_GRID_CELL, float(np.sqrt(extent[0] * extent[1] / _GRID_MAX_CELLS)))
        cols, rows = (int(np.clip(np.ceil(e / cell), 1, _GRID_MAX_CELLS)) for e in extent)
        return cls.bucket(uv, ok, float(lo[0]), float(lo[1]), cell, cols, rows)

    @classmethod
    def bucket(cls, uv: np.ndarray, ok: np.ndarray, x0: float, y0: float, cell: float,
               cols: int, rows: int) -> _Grid:
        """The samples of the strands ``ok`` of ``uv`` (N, n, 2) on the grid of that corner,
        cell and size."""
        grid = cls(np.empty(0, np.int64), np.empty(0, np.float32), np.empty(0, np.float32),
                   np.empty(0, np.int32), x0, y0, cell, cols, rows)
        grid.start, grid.x, grid.y, grid.strand = bucket_samples(
            np.ascontiguousarray(uv), np.flatnonzero(ok).astype(np.int64), x0, y0, cell,
            cols, rows)
        return grid

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The grid as arrays (``grid_start``, ``grid_x``, ``grid_y``, ``grid_strand``,
        ``grid_meta`` = x0, y0, cell, cols, rows)."""
        meta = np.array([self.x0, self.y0, self.cell, self.cols, self.rows], dtype=np.float64)
        return {"grid_start": self.start, "grid_x": self.x, "grid_y": self.y,
                "grid_strand": self.strand, "grid_meta": meta}

    @classmethod
    def from_arrays(cls, a) -> _Grid | None:
        """The grid of :meth:`to_arrays` (views of the arrays), or None if ``a`` has none."""
        if "grid_start" not in a:
            return None
        x0, y0, cell, cols, rows = (float(v) for v in np.asarray(a["grid_meta"]))
        return cls(a["grid_start"], a["grid_x"], a["grid_y"], a["grid_strand"], x0, y0, cell,
                   int(cols), int(rows))

    def runs(self, u: np.ndarray, r: float):
        """Runs of samples covering the discs of radius ``r`` around the points u (k, 2):
        start (J,) and length (J,) per run, the point of each run (J,), sorted by point. Each
        row's run spans the cells under the disc's chord over the row's band (edge cells reach
        to infinity)."""
        rows, c0, c1, pt = self._chords(u, r)
        a = self.start[rows * self.cols + c0]
        return a, self.start[rows * self.cols + c1 + 1] - a, pt

    def group_runs(self, u: np.ndarray, r: float, size: int):
        """:meth:`runs` for the points taken ``size`` at a time (points ``size g ..`` form
        group g): per group and row one run spanning its points' chords (covering every
        sample each of its discs covers): start (J,), length (J,), group (J,), by group."""
        rows, lo, hi, group = self.group_chords(u, r, size)
        return (*self.runs_of(rows, lo, hi), group)

    def group_chords(self, u: np.ndarray, r: float, size: int):
        """Per point group (points ``size g ..``) and grid row, the cells its points' discs
        span: row, first and last column, group (J,), by group (any grid of this geometry
        takes them: :meth:`runs_of`)."""
        rows, c0, c1, pt = self._chords(u, r)
        key = (pt // size) * self.rows + rows
        o = np.argsort(key, kind="stable")
        key = key[o]
        first = np.flatnonzero(_run_starts(key))
        lo, hi = np.minimum.reduceat(c0[o], first), np.maximum.reduceat(c1[o], first)
        return rows[o][first], lo, hi, pt[o][first] // size

    def runs_of(self, rows: np.ndarray, lo: np.ndarray, hi: np.ndarray):
        """The runs of samples (start, length) of cells ``lo..hi`` of each row."""
        a = self.start[rows * self.cols + lo]
        return a, self.start[rows * self.cols + hi + 1] - a

    def _chords(self, u: np.ndarray, r: float):
        """Per point and grid row its disc spans: the row, the first and last cell column
        under the disc's chord over the row's band, and the point (by point;
        :func:`disc_chords`)."""
        return disc_chords(np.ascontiguousarray(u, dtype=np.float64), float(r), self.x0,
                           self.y0, self.cell, self.cols, self.rows)


@dataclass(eq=False)
class _Set:
    """G groups (examples) of B projected strands, flattened to N = G B (group-major)."""

    uv: np.ndarray  # (N, n, 2) float32 px
    valid: np.ndarray  # (N,) bool
    block: int  # B
    cols: tuple = ()  # lo_x, lo_y, hi_x, hi_y (N,) float32, contiguous
    roots: np.ndarray = field(default=None)  # (N, 2) float32
    grid: _Grid | None = None  # the samples sorted for the sample bound
    bound: ExampleBound | None = None  # the groups' distance fields (the example bound)
    chunks: _Chunks | None = None  # the groups' samples in cache-sized grids
    root_tree: _RootTree | None = None  # the valid roots in a k-d tree (the seeds)
    bundles: _Bundles | None = None  # strands of alike boxes in bundles (the box bound)

    @classmethod
    def build(cls, uv: np.ndarray, valid: np.ndarray, block: int) -> _Set:
        """The set of projected strands uv (N, n, 2) px; the samples of unusable strands (not
        valid, or not finite) are zeroed, in place when uv is a writable C float32 array."""
        uv = np.require(uv, np.float32, ["C", "W"])
        ok, lo, hi = strand_boxes(uv, np.ascontiguousarray(valid, dtype=bool))
        cols = tuple(np.ascontiguousarray(c) for c in (lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))
        return cls(uv, ok, block, cols, np.ascontiguousarray(uv[:, 0, :]))

    def to_arrays(self) -> dict[str, np.ndarray]:
        """``uv``, ``valid``, ``box`` (4, N) = lo_x, lo_y, hi_x, hi_y, ``roots``, ``block``
        and the grid's arrays (:meth:`_Grid.to_arrays`) if it has one."""
        out = {"uv": self.uv, "valid": self.valid, "box": np.stack(self.cols),
               "roots": self.roots, "block": np.int64(self.block)}
        return {**out, **(self.grid.to_arrays() if self.grid is not None else {})}

    @classmethod
    def from_arrays(cls, a) -> _Set:
        """The set of :meth:`to_arrays` (views of the arrays where they are contiguous)."""
        box = a["box"]
        cols = tuple(np.ascontiguousarray(box[k]) for k in range(4))
        return cls(a["uv"], a["valid"], int(a["block"]), cols, a["roots"], _Grid.from_arrays(a))

    def part(self, g: int) -> _Set:
        """Group ``g`` alone (views; no grid, no example bound)."""
        s = slice(g * self.block, (g + 1) * self.block)
        return _Set(self.uv[s], self.valid[s], self.block, tuple(c[s] for c in self.cols),
                    self.roots[s])


@dataclass(eq=False)
class _Chunks:
    """The samples of a set's groups in chunks of whole groups of at most _CHUNK_STRANDS
    strands, each chunk its own grid (one geometry for all: the set's grid's corner, cells
    _CHUNK_CELL times as large). The sample bound of a long stroke then runs chunk by chunk
    with the stroke points eight at a time (:func:`sample_bound_group_sums`): a chunk's per-
    strand bests stay in cache, and chunks whose groups the example bound ruled out are
    skipped whole. Same touched strands and sums as :func:`_sample_bound` on the set."""

    grids: list  # [_Grid] with strand indices local to the chunk
    first: list  # [int] the chunk's first strand in the set
    count: list  # [int] its strands

    @classmethod
    def build(cls, sset: _Set, grid: _Grid) -> _Chunks:
        per = max(1, _CHUNK_STRANDS // sset.block) * sset.block
        cell = grid.cell * _CHUNK_CELL
        cols, rows = -(-grid.cols // _CHUNK_CELL), -(-grid.rows // _CHUNK_CELL)
        grids, first, count = [], [], []
        for s0 in range(0, len(sset.valid), per):
            s1 = min(len(sset.valid), s0 + per)
            grids.append(_Grid.bucket(sset.uv[s0:s1], sset.valid[s0:s1], grid.x0, grid.y0,
                                      cell, cols, rows))
            first.append(s0)
            count.append(s1 - s0)
        return cls(grids, first, count)

    def sample_bound(self, st: _Stroke, alive: np.ndarray, rad: float):
        """:func:`_sample_bound` over all stroke points of the strands ``alive`` (N,):
        (touched strands, their LB before the shrink). Pays where R is at least the
        points' spacing (their discs overlap); correct for any R."""
        rad32 = np.float32(rad)
        u = np.ascontiguousarray(st.uv, dtype=np.float32)
        rows, lo, hi, group = self.grids[0].group_chords(u.astype(np.float64),
                                                         _run_radius(rad32), GROUP)
        todo = [c for c in range(len(self.grids))
                if alive[self.first[c]:self.first[c] + self.count[c]].any()]

        def part(c: int):
            g, s0 = self.grids[c], self.first[c]
            a, length = g.runs_of(rows, lo, hi)
            some = length > 0
            touched, lb = sample_bound_group_sums(
                g.x, g.y, g.strand, a[some].astype(np.int64), length[some].astype(np.int64),
                group[some].astype(np.int64), u, rad32, alive[s0:s0 + self.count[c]])
            idx = np.flatnonzero(touched)
            return idx + s0, lb[idx]

        found = list(_POOL.map(part, todo))
        if not found:
            return np.zeros(0, np.int64), np.zeros(0)
        idx = np.concatenate([f[0] for f in found])
        lb = np.concatenate([f[1] for f in found])
        return idx, lb + st.m * float(rad32)


def _morton4(q: np.ndarray) -> np.ndarray:
    """(N,) uint64 Morton (Z-order) codes of 4-d cell coordinates q (N, 4) in [0, 256): near
    codes are near cells."""
    code = np.zeros(len(q), np.uint64)
    q = q.astype(np.uint64)
    for bit in range(8):
        for d in range(4):
            code |= ((q[:, d] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(4 * bit + d)
    return code


@dataclass(eq=False)
class _Bundles:
    """A set's strands in bundles of BUNDLE strands of one group whose boxes are alike (sorted
    within each group by the Z-order of their box corners lo, hi in 4-d), each bundle with the
    box of its strands' boxes. A bundle's box bound is at most each of its strands', so one
    bundle over its cap rules out BUNDLE strands at the cost of one (:func:`_box_search`).
    """

    strands: np.ndarray  # (J, BUNDLE) int64 flat strand indices, -1 = none (a group's last)
    group: np.ndarray  # (J,) int64, each bundle's group
    cols: tuple  # lo_x, lo_y, hi_x, hi_y (J,) float32 of each bundle's strands' boxes

    @classmethod
    def build(cls, sset: _Set) -> _Bundles:
        box = np.stack(sset.cols, axis=1)  # (N, 4)
        ok = sset.valid
        groups = len(ok) // sset.block
        if ok.any():
            lo, hi = np.quantile(box[ok], [0.001, 0.999])
        else:
            lo, hi = 0.0, 1.0
        q = np.clip((box - lo) / max(float(hi - lo), 1e-6) * 255.0, 0, 255)
        code = np.where(ok, _morton4(q), np.iinfo(np.uint64).max)
        order = np.lexsort((code, np.repeat(np.arange(groups), sset.block)))
        per = -(-sset.block // BUNDLE)  # bundles per group
        strands = np.full((groups, per * BUNDLE), -1, dtype=np.int64)
        counts = ok.reshape(groups, -1).sum(axis=1)
        order = order.reshape(groups, -1)
        for g in range(groups):  # valid strands first in each group (their codes are lower)
            strands[g, :counts[g]] = order[g, :counts[g]]
        strands = strands.reshape(-1, BUNDLE)
        used = (strands >= 0).any(axis=1)
        strands = strands[used]
        group = np.repeat(np.arange(groups), per)[used]
        big = np.float32(np.inf)
        cols = []
        for c, pick in zip(sset.cols, (np.min, np.min, np.max, np.max), strict=True):
            v = np.where(strands >= 0, c[np.maximum(strands, 0)],
                         big if pick is np.min else -big)
            cols.append(np.ascontiguousarray(pick(v, axis=1), dtype=np.float32))
        return cls(strands, group, tuple(cols))


@dataclass(eq=False)
class ProjectedDatabase:
    """The coarse copy projected into one photo (§3.4 "per photo"); reused by every stroke.

    Build one with :func:`project_coarse`; store it with :meth:`to_arrays` and reload it with
    :meth:`from_arrays` (no per-photo work: the arrays are used as they are, e.g. memory-mapped).

    Attributes
    ----------
    uv : (E, S', n', 2) float32, px, projected coarse samples (mirrors included).
    lo, hi : (E, S', 2) float32, px, per-strand bounding boxes.
    roots : (E, S', 2) float32, px, projected roots (first samples).
    valid : (E, S') bool; False also where a projected sample is not finite (pinhole points
        at depth <= 0).
    root_index : (S',) int, the full-resolution root of each coarse strand.
    sample_index : (n',) int, the full-resolution samples kept.
    camera : the camera used (for the full-resolution refinement).
    full_strands : callable ``e -> (X (R, n, 3) mm, valid (R,))`` or None (no refinement).
    full_cache : how many projected full-resolution examples are kept in memory.
    full_store : optional persistent store of the projected full-resolution examples,
        ``full_store(e, make) -> arrays``: the arrays of example ``e``'s projection, calling
        ``make()`` (which projects ``full_strands(e)``) only when it has none stored yet
        (e.g. a memo piece per example and photo). None: projected in memory only.
    occlusion : optional occluder (:class:`hairgraph.hair.occlusion.HeadOcclusion`) applied
        to the full-resolution examples as :func:`project_coarse` applied it to the coarse
        copy: samples hidden behind the head are left out of Eq. 1. None: every sample counts
        (Eq. 1 as printed).
    """

    uv: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    roots: np.ndarray
    valid: np.ndarray
    root_index: np.ndarray
    sample_index: np.ndarray
    camera: object
    full_strands: FullStrands | None = None
    full_cache: int = 8
    full_store: FullStore | None = None
    occlusion: HeadOcclusion | None = None
    _flat: _Set | None = field(default=None, repr=False)
    _full: OrderedDict = field(default_factory=OrderedDict, repr=False)
    _full_lock: threading.RLock = field(default_factory=threading.RLock, repr=False)
    _h: dict = field(default_factory=dict, repr=False)

    @property
    def examples(self) -> int:
        return self.uv.shape[0]

    def coarse_set(self) -> _Set:
        return self._flat

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Everything the search needs, as named arrays (for ``np.savez`` or one ``.npy``
        file each; :meth:`from_arrays` is the inverse).

        Keys: ``uv``, ``lo``, ``hi``, ``roots``, ``valid``, ``root_index``, ``sample_index``
        (the attributes); ``grid_start``, ``grid_x``, ``grid_y``, ``grid_strand``, ``grid_meta``
        (the sample grid of the sample bound); ``h_s`` (E, S') float64, the h_S of
        :meth:`subsample_bound` where computed (NaN rows elsewhere), only if any was. The
        arrays are the object's own (not copies); the camera and callbacks are not included.
        """
        out = {"uv": self.uv, "lo": self.lo, "hi": self.hi, "roots": self.roots,
               "valid": self.valid, "root_index": self.root_index,
               "sample_index": self.sample_index}
        if self._flat.grid is not None:
            out.update(self._flat.grid.to_arrays())
        if self._h:
            h = np.full(self.valid.shape, np.nan)
            for e, row in self._h.items():
                h[e] = row
            out["h_s"] = h
        return out

    @classmethod
    def from_arrays(cls, arrays, camera, full_strands: FullStrands | None = None,
                    full_cache: int = 8, full_store: FullStore | None = None,
                    occlusion: HeadOcclusion | None = None) -> ProjectedDatabase:
        """The projection stored by :meth:`to_arrays`, reused as it is (views: memory-mapped
        arrays stay memory-mapped; only the (E S',) box columns are made contiguous).

        Parameters
        ----------
        arrays : mapping of :meth:`to_arrays`' keys to arrays (a dict, an ``NpzFile``).
        camera : the camera the projection was made with (for the refinement).
        full_strands, full_cache, full_store, occlusion : as in :class:`ProjectedDatabase`
            (``occlusion``: the one the stored projection was made with).

        Raises
        ------
        RetrievalError : missing keys or inconsistent shapes.
        """
        missing = [k for k in _PD_KEYS if k not in arrays]
        if missing:
            raise RetrievalError(f"stored projection lacks {', '.join(missing)}")
        a = {k: arrays[k] for k in arrays}
        uv, valid = a["uv"], a["valid"]
        if uv.ndim != 4 or uv.shape[3] != 2 or valid.shape != uv.shape[:2] or any(
                a[k].shape != uv.shape[:2] + (2,) for k in ("lo", "hi", "roots")):
            raise RetrievalError(f"stored projection: uv {uv.shape} / valid {valid.shape} / "
                                 f"lo {a['lo'].shape} do not match")
        e_count, s_count, n_count = uv.shape[:3]
        cols = tuple(np.ascontiguousarray(a[k][..., c].reshape(-1))
                     for k, c in (("lo", 0), ("lo", 1), ("hi", 0), ("hi", 1)))
        flat = _Set(uv.reshape(-1, n_count, 2), valid.reshape(-1), s_count, cols,
                    a["roots"].reshape(-1, 2), _Grid.from_arrays(a))
        pd = cls(uv, a["lo"], a["hi"], a["roots"], valid, a["root_index"], a["sample_index"],
                 camera, full_strands, full_cache, full_store, occlusion, _flat=flat)
        if "h_s" in a:
            h = np.asarray(a["h_s"])
            pd._h = {e: h[e] for e in range(e_count) if not np.isnan(h[e]).all()}
        return pd

    def _project_full(self, e: int, full_strands: FullStrands | None = None) -> _Set:
        x, valid = (full_strands or self.full_strands)(e)
        x = np.asarray(x, dtype=np.float32)
        if x.ndim != 3 or x.shape[2] != 3 or np.shape(valid) != (len(x),):
            raise RetrievalError(f"example {e}: full strands {x.shape} / valid "
                                 f"{np.shape(valid)} are not (R, n, 3) / (R,)")
        uv, seen = project_visible(self.camera, x, self.occlusion)
        sset = _Set.build(uv, np.asarray(valid, dtype=bool) & seen, len(x))
        if _FULL_GRID:
            sset.grid = _Grid.build(sset.uv, sset.valid)
        return sset

    def full_set(self, e: int) -> _Set:
        """Example ``e``'s full-resolution strands, projected (memoised, LRU of full_cache;
        from ``full_store`` if given). Safe from several threads (the editor's warm-up opens
        the stored projections beside the rankings)."""
        if self.full_strands is None:
            raise RetrievalError("no full-resolution strands were given for the refinement")
        with self._full_lock:
            if e in self._full:
                self._full.move_to_end(e)
                return self._full[e]
            if self.full_store is None:
                sset = self._project_full(e)
            else:
                sset = _Set.from_arrays(self.full_store(
                    e, lambda: self._project_full(e).to_arrays()))
            self._full[e] = sset
            while len(self._full) > max(1, self.full_cache):
                self._full.popitem(last=False)
            return sset

    def store_full(self, e: int, full_strands: FullStrands | None = None) -> bool:
        """Make sure example ``e``'s projected full-resolution strands are in ``full_store``
        (projected from ``full_strands``, default the object's own, and stored if they are
        not), without keeping them in memory: a warm-up, so that a later :meth:`full_set`
        only reads them. Returns whether it projected them (False: stored already, or no
        ``full_store``). Safe beside :meth:`full_set` in another thread when ``full_store``
        is (a memo store's pieces are built under a lock)."""
        if self.full_store is None or self.full_strands is None:
            return False
        projected = []

        def make() -> dict:
            projected.append(e)
            return self._project_full(e, full_strands).to_arrays()

        self.full_store(e, make)
        return bool(projected)

    def add_stroke_indexes(self) -> None:
        """Give the coarse pass the example bound (:class:`ExampleBound`, over the sample
        grid's box) and the examples' samples in cache-sized grids (:class:`_Chunks`):
        about 0.5 s, 9 + 130 MB of memory for the built-in database over a 768 x 768 photo,
        for a fifth less time on each long stroke far from the hair. Worth it when many
        strokes are ranked against one photo (the editor); a cook of a few strokes does
        without (same results either way). Not part of :meth:`to_arrays`."""
        flat, grid = self._flat, self._flat.grid
        if flat.bound is not None or grid is None:
            return
        flat.bound = ExampleBound.build(flat.uv, flat.valid, flat.block, grid.x0, grid.y0,
                                        grid.cols * grid.cell, grid.rows * grid.cell)
        flat.chunks = _Chunks.build(flat, grid)
        flat.root_tree = _RootTree.build(flat.roots, flat.valid)
        flat.bundles = _Bundles.build(flat)

    def subsample_bound(self, e: int) -> np.ndarray:
        """(S',) float64 px: h_S of example ``e``'s coarse strands against their full-resolution
        strands (§3.4 step 4), with the coarse copy's own samples as the kept ones (computed
        once per example; part of :meth:`to_arrays`)."""
        if e not in self._h:
            full = self.full_set(e)
            ok = self.valid[e] & full.valid[self.root_index]
            self._h[e] = subsample_bound(full.uv[self.root_index], self.uv[e], ok)
        return self._h[e]


def project_visible(camera, points: np.ndarray, occlusion: HeadOcclusion | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Strands as retrieval sees them: ``points`` (S, n, 3) mm projected to (S, n, 2) float32
    px (C-contiguous, writable), with the samples ``occlusion`` hides replaced by visible ones
    of their strand, and (S,) bool, the strands with a visible sample (all True without an
    occluder). The coarse copy and the full-resolution examples are both projected so."""
    uv, depth = camera.project(np.asarray(points, dtype=np.float32))
    uv = np.require(uv, np.float32, ["C", "W"])
    if occlusion is None:
        return uv, np.ones(uv.shape[0], dtype=bool)
    return uv, occlusion.apply(uv, depth)


def project_coarse(
    camera,
    coarse_points: np.ndarray,
    valid: np.ndarray,
    *,
    root_index: np.ndarray | None = None,
    sample_index: np.ndarray | None = None,
    full_strands: FullStrands | None = None,
    full_cache: int = 8,
    occlusion: HeadOcclusion | None = None,
) -> ProjectedDatabase:
    """§3.4 per photo: project the coarse copy, per-strand boxes and roots.

    Parameters
    ----------
    camera : a :class:`hairgraph.hair.camera.Camera` (``project(X) -> (uv, depth)``).
    coarse_points : (E, S', n', 3) float, mm, frame H, mirrored examples already x-negated
        (``CoarseCopy.points``).
    valid : (E, S') bool.
    root_index : (S',) int full-resolution root of each coarse strand (default 0..S'-1).
    sample_index : (n',) int full-resolution samples kept (default 0..n'-1).
    full_strands : ``e -> (X (R, n, 3) mm, valid (R,))`` for the refinement (e.g.
        ``Database.strands``), or None.
    full_cache : projected full-resolution examples kept in memory.
    occlusion : optional :class:`hairgraph.hair.occlusion.HeadOcclusion`: samples it hides
        are left out of Eq. 1 (replaced by a visible sample of their strand), and strands with
        no visible sample are invalid; the full-resolution examples get the same treatment.

    Returns
    -------
    :class:`ProjectedDatabase`; one example is projected at a time (bounded temporaries).
    """
    p = np.asarray(coarse_points)
    v = np.asarray(valid, dtype=bool)
    if p.ndim != 4 or p.shape[3] != 3 or v.shape != p.shape[:2] or p.shape[2] < 1:
        raise RetrievalError(f"coarse copy: points {p.shape} / valid {v.shape} are not "
                             "(E, S', n', 3) / (E, S')")
    e_count, s_count, n_count = p.shape[:3]
    uv = np.empty((e_count, s_count, n_count, 2), dtype=np.float32)
    v = v.copy()
    for e in range(e_count):
        uv[e], seen = project_visible(camera, p[e], occlusion)
        v[e] &= seen
    flat = _Set.build(uv.reshape(-1, n_count, 2), v.reshape(-1), s_count)
    flat.grid = _Grid.build(flat.uv, flat.valid)
    uv = flat.uv.reshape(uv.shape)
    shape2 = (e_count, s_count, 2)
    lo = np.stack(flat.cols[:2], axis=-1).reshape(shape2)
    hi = np.stack(flat.cols[2:], axis=-1).reshape(shape2)
    ri = np.arange(s_count) if root_index is None else np.asarray(root_index, dtype=np.int64)
    si = np.arange(n_count) if sample_index is None else np.asarray(sample_index, dtype=np.int64)
    if ri.shape != (s_count,) or si.shape != (n_count,):
        raise RetrievalError(f"coarse copy: root_index {ri.shape} / sample_index {si.shape} "
                             f"do not match S' = {s_count}, n' = {n_count}")
    return ProjectedDatabase(uv, lo, hi, flat.roots.reshape(shape2), flat.valid.reshape(v.shape),
                             ri, si, camera, full_strands, full_cache, occlusion=occlusion,
                             _flat=flat)


# ----------------------------------------------------------------------------------------------
# Exact best-first search
# ----------------------------------------------------------------------------------------------


@dataclass(eq=False)
class _Bests:
    """Per-group best distance and flat strand index (ties: lowest index).

    ``limit`` (G,) float64 or None: a group's strands are searched only up to its limit (a
    strand with D > limit is never needed): after the search a group whose best is at most its
    limit has its exact best, any other has every strand's D > its limit. -inf: not searched.
    """

    d: np.ndarray  # (G,) float64
    arg: np.ndarray  # (G,) int64 flat index, N where unknown
    evaluated: int = 0
    limit: np.ndarray | None = None

    def update(self, idx: np.ndarray, d: np.ndarray, block: int) -> None:
        """The evaluated strands ``idx`` (flat) and their distances ``d`` (inf: stopped) into
        the groups' bests (:func:`update_bests`)."""
        self.evaluated += len(idx)
        update_bests(self.d, self.arg, np.asarray(idx, dtype=np.int64),
                     np.asarray(d, dtype=np.float64), int(block))

    def threshold(self, keep: int) -> float:
        """The keep-th smallest group best (inf while fewer are known), at most the largest
        cap a group with a limit has (the smaller of its best and its limit)."""
        kth = float(np.partition(self.d, keep - 1)[keep - 1])
        if self.limit is None:
            return kth
        return min(kth, float(np.minimum(self.d, self.limit).max()))

    def caps(self, keep: int, thr: float | None = None) -> np.ndarray:
        """(G,) the D a group's strand must not exceed to matter: the smaller of the group's
        best, the keep-th best and the group's limit (``thr``: :meth:`threshold`, when the
        caller has it)."""
        caps = np.minimum(self.d, self.threshold(keep) if thr is None else thr)
        return caps if self.limit is None else np.minimum(caps, self.limit)


def _seeds(st: _Stroke, sset: _Set, extra, per_group: bool = True) -> np.ndarray:
    """§3.4 step 1: the SEED_COUNT nearest projected roots overall (from the set's root tree
    when it has one), with ``per_group`` each group's nearest root, and ``extra`` flat
    indices; valid strands only."""
    k = min(SEED_COUNT, len(sset.valid))
    if sset.root_tree is not None and not per_group:
        near, first = sset.root_tree.nearest(st.uv[0], k), np.zeros(0, np.int64)
    else:
        d, first = root_distances(sset.roots, sset.valid, st.uv[0, 0], st.uv[0, 1],
                                  sset.block)
        near = (sset.root_tree.nearest(st.uv[0], k) if sset.root_tree is not None
                else np.argpartition(d, k - 1)[:k])
    idx = _unique(np.concatenate([near, first, np.asarray(extra, dtype=np.int64)]))
    return idx[sset.valid[idx]]


@dataclass(frozen=True)
class _RootTree:
    """The valid projected roots of a set in a k-d tree (scipy's): the seeds' nearest roots
    in microseconds, where a partition of the coarse copy's 410,000 distances takes 1 ms."""

    tree: cKDTree
    strand: np.ndarray  # (V,) int64, the flat index of each tree point

    @classmethod
    def build(cls, roots: np.ndarray, valid: np.ndarray) -> _RootTree:
        strand = np.flatnonzero(valid)
        return cls(cKDTree(np.asarray(roots[strand], np.float64)), strand)

    def nearest(self, point: np.ndarray, k: int) -> np.ndarray:
        """(<= k,) int64 flat indices of the k valid roots nearest ``point`` (2,) px."""
        k = min(k, len(self.strand))
        if k == 0:
            return np.zeros(0, np.int64)
        _, i = self.tree.query(np.asarray(point, np.float64), k=k)
        return self.strand[np.atleast_1d(i)]


def _candidates(st: _Stroke, sset: _Set, keep: int, bests: _Bests, done: np.ndarray,
                only: np.ndarray | None = None):
    """§3.4 step 2: box bounds, in two rounds (3 stroke points on every strand, the other 9 on
    the survivors); returns the strands whose LB is at most their group's cap (the smaller of
    the group's best and the ``keep``-th best), and their LBs (in no order).

    Between the rounds, each group's strand of smallest first-round LB is evaluated exactly
    (into ``bests`` and ``done``): a strand near the stroke that tightens its group's cap
    before the second round (with keep = all groups, the seeds alone leave most caps loose).
    ``only`` (G,) bool: search these groups alone (None: all)."""
    pts = st.uv[_lb_points(st.m)]
    mask = np.zeros(len(pts), dtype=bool)
    mask[:: max(1, len(pts) // _LB_FIRST)] = True
    first, rest = pts[mask], pts[~mask]

    def group_caps() -> np.ndarray:
        caps = bests.caps(keep)
        return caps if only is None else np.where(only, caps, -np.inf)

    caps = group_caps()
    idx = np.flatnonzero(sset.valid & ~done & np.repeat(caps >= 0, sset.block))
    lb = _lb_sum(first, *(c[idx] for c in sset.cols)).astype(np.float64)
    if st.direction:
        r = sset.roots[idx] - st.uv[0]
        lb += st.lambda_r * np.sqrt(np.sum(r * r, axis=1, dtype=np.float32))
    lb *= _LB_SHRINK
    ok = lb <= caps[idx // sset.block]
    idx, lb = idx[ok], lb[ok]
    if len(idx):
        near = _group_argmin(idx // sset.block, lb)
        sel = idx[near]
        _evaluate_into(st, sset, sel, caps[sel // sset.block], bests, done)
        caps = group_caps()
        ok = ~done[idx] & (lb <= caps[idx // sset.block])
        idx, lb = idx[ok], lb[ok]
    if len(rest) and len(idx):
        lb = lb + _LB_SHRINK * _lb_sum(rest, *(c[idx] for c in sset.cols))
        ok = lb <= caps[idx // sset.block]
        idx, lb = idx[ok], lb[ok]
    return idx, lb


def _run_radius(rad32) -> float:
    """The radius (px) the runs of samples cover for a sample bound of radius ``rad32``: a
    little more than R, so float32 rounding never leaves a sample within R outside them."""
    return float(rad32) * (1 + 1e-4) + 1e-3


def _discs_overlap(u: np.ndarray, rad: float) -> bool:
    """Whether the sample bound should take the stroke points ``u`` (k, 2) GROUP at a time:
    enough points, and R at least their median spacing (their discs overlap, so a group
    visits far fewer samples than its points one by one)."""
    return len(u) >= 2 * GROUP and rad >= _GROUP_SPACING * float(
        np.median(np.linalg.norm(np.diff(u, axis=0), axis=1)))


def _sample_bound(st: _Stroke, grid: _Grid, alive: np.ndarray, rad: float, pts=None,
                  budget: int = None):
    """The sample bound ``LB(S) = sum_{i in pts} min(d_i(S), R)`` (all m stroke points by
    default), with ``d_i(S) = min_j ||u_i - s_j||`` found among the samples within R of u_i
    (exact there), of the strands ``alive`` (N,) bool: (touched strands, their LB before the
    shrink); the others have ``D >= |pts| R`` or are not alive. None when more than
    ``budget`` (default _GRID_BUDGET) pairs would be needed."""
    pts = np.arange(st.m) if pts is None else pts
    budget = _GRID_BUDGET if budget is None else budget
    rad32 = np.float32(rad)
    a, length, pt = grid.runs(st.uv[pts].astype(np.float64), _run_radius(rad32))
    total = int(length.sum())
    if total > budget:
        return None
    u = np.ascontiguousarray(st.uv[pts], dtype=np.float32)
    count = len(alive)
    half, grouped = len(pts) // 2, count <= _GROUP_STRANDS and _discs_overlap(u, rad)
    if grouped:  # discs overlap: points GROUP at a time (the same sums, fewer samples visited)
        half = (len(u) // GROUP + 1) // 2
        a, length, pt = grid.group_runs(u.astype(np.float64), _run_radius(rad32), GROUP)
    a, length, pt = a.astype(np.int64), length.astype(np.int64), pt.astype(np.int64)
    taken = []

    def part(lo: int, hi: int):
        args = grid.x, grid.y, grid.strand, a[lo:hi], length[lo:hi], pt[lo:hi], u, rad32, alive
        if grouped:
            return sample_bound_group_sums(*args)
        work = _take_work(count)
        taken.append(work)
        return sample_bound_sums_into(*args, *work)

    try:
        if total < _SPLIT_PAIRS:
            touched, lb = part(0, len(a))
        else:  # two halves of the stroke points on two threads (the kernel releases the GIL)
            mid = int(np.searchsorted(pt, half))
            (touched, lb), (t2, lb2) = _two_threads(part, (0, mid), (mid, len(a)))
            touched |= t2
            lb += lb2
        idx = np.flatnonzero(touched)
        lb = lb[idx]
    finally:
        for work in taken:
            _give_work(count, work)
    lb += len(pts) * float(rad32)
    return idx, lb


def _take_work(count: int) -> tuple:
    """Work arrays of :func:`sample_bound_sums_into` for ``count`` strands: a free set kept
    from an earlier call, or new ones (memory taken fresh is paid page by page, which on the
    coarse copy costs more than the pass itself)."""
    with _WORK_LOCK:
        free = _WORK.get(count)
        if free:
            return free.pop()
    return (np.empty(count, np.float32), np.empty(count, np.bool_), np.empty(count),
            np.empty(count + 1, np.int32))


def _give_work(count: int, work: tuple) -> None:
    """Keep ``work`` (:func:`_take_work`) for the next call: two sets (the two threads) for
    each of the last four strand counts."""
    with _WORK_LOCK:
        free = _WORK.pop(count, [])
        if len(free) < 2:
            free.append(work)
        _WORK[count] = free
        while len(_WORK) > 4:
            _WORK.pop(next(iter(_WORK)))


def _grid_candidates(st: _Stroke, sset: _Set, thr: float, caps: np.ndarray,
                     done: np.ndarray, alive: np.ndarray, pairs: int | None = None):
    """§3.4 step 2 with the sample bound instead of the box bound: (strands, their LBs) in no
    order, kept where LB <= their group's cap (``caps`` (G,) <= thr), and ``reach`` px: every
    strand not returned, not ``done`` and ``alive`` (N,) has D >= its LB > its cap, or
    D >= reach.

    The radius is R = 1.2 thr / m (so reach > thr: the result covers every group), shrunk to
    about _GRID_BUDGET (stroke point, sample) pairs when it needs more than _GRID_FULL_BUDGET
    (reach is then
    m R (1 - 1e-5) for the smaller R, and groups whose cap is >= reach need another bound).
    None when even a small radius is over budget. ``pairs``: the pair count at R for this
    ``thr``, if the caller has it; None for an infinite thr too (a group without a finite
    best)."""
    if not np.isfinite(thr):  # no radius covers an unbounded threshold
        return None
    rad = _sample_radius(st, thr)
    if pairs is None:
        pairs = _pair_count(st, sset.grid, rad)
    if pairs > max(_GRID_FULL_BUDGET, _GRID_BUDGET):
        rad = _fit_radius(st, sset.grid, rad, _GRID_BUDGET)
        if rad is None:
            return None
        pairs = _GRID_BUDGET
    if sset.chunks is not None and pairs >= _CHUNK_PAIRS and _discs_overlap(st.uv, rad):
        found = sset.chunks.sample_bound(st, alive, rad)  # many pairs, overlapping discs
    else:
        found = _sample_bound(st, sset.grid, alive, rad, budget=max(_GRID_FULL_BUDGET,
                                                                   _GRID_BUDGET))
    if found is None:
        return None
    idx, lb = found
    if st.direction:
        r = sset.roots[idx] - st.uv[0]
        lb = lb + st.lambda_r * np.sqrt(np.sum(r * r, axis=1, dtype=np.float32))
    lb = lb * _LB_SHRINK - 1e-6 * st.m * rad
    keep = ~done[idx] & (lb <= caps[idx // sset.block])
    reach = st.m * float(np.float32(rad)) * _LB_SHRINK * (1 - 1e-5)
    return idx[keep], lb[keep], reach


def _sample_radius(st: _Stroke, thr: float) -> float:
    """The sample bound's radius R = _GRID_SLACK thr / m px (at least 1e-3)."""
    return max(_GRID_SLACK * thr / st.m, 1e-3)


def _pair_count(st: _Stroke, grid: _Grid, rad: float, pts=None) -> int:
    """(stroke point, sample) pairs of the sample bound on the stroke points ``pts`` (default
    all) at radius rad."""
    u = st.uv if pts is None else st.uv[pts]
    rad32 = np.float32(rad)
    return int(grid.runs(u.astype(np.float64), _run_radius(rad32))[1].sum())


def _fit_radius(st: _Stroke, grid: _Grid, rad: float, budget: int, pts=None) -> float | None:
    """``rad``, or a smaller radius whose sample bound needs at most ``budget`` pairs (pairs
    grow about as the radius squared); None if three tries do not get there."""
    for _ in range(4):
        total = _pair_count(st, grid, rad, pts)
        if total <= budget:
            return rad
        rad *= 0.95 * np.sqrt(budget / total)
    return None


def _group_argmin(g: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Per run of equal values in the sorted ``g``, the position of the smallest ``v`` (the
    first one on ties)."""
    starts = np.flatnonzero(_run_starts(g))
    mins = np.minimum.reduceat(v, starts)
    hit = np.flatnonzero(v == np.repeat(mins, np.diff(np.append(starts, len(v)))))
    run = np.searchsorted(starts, hit, side="right")
    return hit[_run_starts(run)]


def _pilot(st: _Stroke, sset: _Set, thr: float, bests: _Bests, done: np.ndarray,
           alive: np.ndarray) -> None:
    """A better threshold before the sample bound: the sample bound on every 4th stroke point
    with half the radius ranks the ``alive`` strands near the stroke; the best _PILOT of them
    and each group's best are evaluated exactly (heuristic choice, exact values)."""
    if not np.isfinite(thr):  # a group without a finite best yet: no radius to start from
        return
    pts = np.arange(0, st.m, _PILOT_STEP)
    rad = _fit_radius(st, sset.grid, _PILOT_RAD * thr / st.m, _PILOT_BUDGET, pts)
    found = None if rad is None else _sample_bound(st, sset.grid, alive, rad, pts,
                                                   _PILOT_BUDGET)
    if found is None:
        return
    idx, lb = found[0][~done[found[0]]], found[1][~done[found[0]]]
    if bests.limit is not None:  # not the strands of groups searched only up to a lower D
        near_enough = lb * _LB_SHRINK <= bests.limit[idx // sset.block]
        idx, lb = idx[near_enough], lb[near_enough]
    if not len(idx):
        return
    first = _group_argmin(idx // sset.block, lb)
    near = np.argpartition(lb, min(_PILOT, len(lb)) - 1)[:_PILOT]
    _evaluate_into(st, sset, _unique(idx[np.concatenate([first, near])]), thr, bests, done)


def _search(st: _Stroke, sset: _Set, keep: int, extra=(), grid: bool = True,
            limit: np.ndarray | None = None) -> _Bests:
    """§3.4 steps 1-3 on one strand set: the exact best strand of the ``keep`` best groups;
    with ``limit`` (G,) float64 only of the groups whose best is at most their limit (see
    :class:`_Bests`)."""
    groups = len(sset.valid) // sset.block
    bests = _Bests(np.full(groups, np.inf), np.full(groups, len(sset.valid), dtype=np.int64),
                   limit=None if limit is None else np.asarray(limit, np.float64))
    live = int(np.count_nonzero(sset.valid.reshape(groups, -1).any(axis=1)))
    keep = min(keep, live)
    if keep == 0:
        return bests
    done = np.zeros(len(sset.valid), dtype=bool)
    seeded = _evaluate_seeds(st, sset, keep, extra, bests, done)
    example_lb = None if sset.bound is None else sset.bound.lower_bounds(st.uv)
    thr = bests.threshold(keep)
    # Groups left to search: those the example bound does not rule out (caps only fall, so a
    # group ruled out stays so).
    groups_left = _open_groups(example_lb, bests.caps(keep, thr))
    if grid and sset.grid is not None:
        # The pilot lowers the threshold before the sample bound; one group searched from a
        # given seed (the refinement, from the coarse pass's best strand) has a near-final
        # one already, and the pilot would cost more than it saves (10 % of the ranking).
        if groups > 1 or not seeded:
            found = _pilot_or_box(st, sset, keep, bests, done, example_lb, groups_left)
        else:  # no pilot: thr stays, and so do the pairs counted for it
            found = thr, _pair_count(st, sset.grid, _sample_radius(st, thr))
            if _box_is_cheaper(*found, _REFINE_BOX_PAIRS):
                _box_all(st, sset, keep, bests, done)
                found = None
        if found is None:  # the box bound has searched every group
            return bests
        thr, pairs = found
        caps = bests.caps(keep, thr)
        groups_left = _open_groups(example_lb, caps)
        found = _grid_candidates(st, sset, thr, caps, done, np.repeat(groups_left, sset.block),
                                 pairs)
        if found is not None:
            idx, lb, reach = found
            _best_first(st, sset, keep, idx, lb, bests, done)
            # A group is exact once its cap is below reach (strands the bound did not reach
            # have D >= reach); the others are searched with the box bound.
            groups_left &= bests.caps(keep) >= reach
            if not groups_left.any():
                return bests
    idx, lb = _candidates(st, sset, keep, bests, done, groups_left)
    _best_first(st, sset, keep, idx, lb, bests, done)
    return bests


def _evaluate_seeds(st: _Stroke, sset: _Set, keep: int, extra, bests: _Bests,
                    done: np.ndarray) -> bool:
    """§3.4 step 1 into ``bests`` and ``done``: the seeds (:func:`_seeds`), the given ones
    (``extra``) first, the others then against their caps; one group with a valid given seed
    takes its given seeds alone. Returns whether a given seed was among them."""
    # Each group's nearest root gives every group a cap of its own from the start: needed
    # when every group is kept (NearestExample); else, with the root tree (the editor), the
    # pass over all roots it takes (1.7 ms over the coarse copy's 410,000) buys nothing the
    # pilots do not (the editor benchmark's 29 strokes 7 % faster, results the same).
    groups = len(sset.valid) // sset.block
    given = _unique(np.asarray(extra, dtype=np.int64))
    given = given[sset.valid[given]]
    if groups == 1 and len(given):
        # One group from a given seed (the refinement, from the coarse pass's best strand of
        # the example): its D is near-final from the start (0.65 to 1 of the final, mostly
        # over 0.87, on the editor benchmarks' slowest strokes), and finding and evaluating
        # the nearest roots as well cost more than they save (the refinement 16 % faster).
        _evaluate_into(st, sset, given, np.inf, bests, done)
        return True
    seeds = _seeds(st, sset, extra, per_group=keep >= groups or bests.limit is not None)
    first = _in_sorted(given, seeds)
    if len(first):
        _evaluate_into(st, sset, first, np.inf, bests, done)
        seeds = seeds[~done[seeds]]
        _evaluate_into(st, sset, seeds, bests.caps(keep)[seeds // sset.block], bests, done)
    else:
        _evaluate_into(st, sset, seeds, np.inf, bests, done)
    return bool(len(first))


def _pilot_or_box(st: _Stroke, sset: _Set, keep: int, bests: _Bests, done: np.ndarray,
                  example_lb, groups_left: np.ndarray):
    """A pilot, and the box bound instead of the sample bound where that needs many pairs
    (with the set's bundles only: over 410,000 strands one by one it costs more). Below
    _COARSE_BOX_PAIRS the sample bound's pilot; above, the bundles' (:func:`_box_pilot`), and
    then the box bound unless the pilot has brought the pairs below. Returns the threshold
    and the sample bound's pairs at it (None: not counted), or None after the box bound
    (which has then searched every group)."""
    thr = bests.threshold(keep)
    pairs = None if sset.bundles is None else _pair_count(st, sset.grid,
                                                          _sample_radius(st, thr))
    if pairs is None or not _box_is_cheaper(thr, pairs, _COARSE_BOX_PAIRS):
        _pilot(st, sset, thr, bests, done, np.repeat(groups_left, sset.block))
        return bests.threshold(keep), None
    near, blb = _box_pilot(st, sset, keep, bests, done, example_lb)
    thr = bests.threshold(keep)
    pairs = _pair_count(st, sset.grid, _sample_radius(st, thr))
    if not _box_is_cheaper(thr, pairs, _COARSE_BOX_PAIRS):
        return thr, pairs
    _box_search(st, sset, keep, bests, done, example_lb, near, blb)
    return None


def _open_caps(bests: _Bests, keep: int, example_lb) -> np.ndarray:
    """(G,) the groups' caps, -1 for those the example bound rules out."""
    caps = bests.caps(keep)
    return np.where(_open_groups(example_lb, caps), caps, -1.0)


def _box_pilot(st: _Stroke, sset: _Set, keep: int, bests: _Bests, done: np.ndarray,
               example_lb):
    """The bundles' box bounds (:class:`_Bundles`) at the current caps, and the strands of
    each group's nearest bundle and of the _BOX_PILOT nearest bundles evaluated (into
    ``bests`` and ``done``), which lowers the caps as the sample bound's pilot does, at a
    fraction of its cost. Returns the bundles under their caps (J',) and the bounds (J,)."""
    caps = _open_caps(bests, keep, example_lb)
    bundles = sset.bundles
    blb = _box_sums(st, bundles.cols, caps[bundles.group])
    near = np.flatnonzero(np.isfinite(blb))
    if len(near):
        pick = np.concatenate([
            _group_argmin(bundles.group[near], blb[near]),
            np.argpartition(blb[near], min(_BOX_PILOT, len(near)) - 1)[:_BOX_PILOT]])
        sel = bundles.strands[near[pick]].ravel()
        sel = _unique(sel[sel >= 0])
        sel = sel[~done[sel]]
        _evaluate_into(st, sset, sel, caps[sel // sset.block], bests, done)
    return near, blb


def _box_search(st: _Stroke, sset: _Set, keep: int, bests: _Bests, done: np.ndarray,
                example_lb: np.ndarray | None, near: np.ndarray, blb: np.ndarray) -> None:
    """§3.4 steps 2-3 with the box bound over every stroke point after :func:`_box_pilot`
    (its bundles ``near`` and their bounds ``blb``): the strands of the bundles still under
    their caps are bounded one by one, and those under their group's cap evaluated best
    first (groups the example bound ``example_lb`` rules out are skipped)."""
    caps = _open_caps(bests, keep, example_lb)
    bundles = sset.bundles
    near = near[blb[near] * _LB_SHRINK <= caps[bundles.group[near]]]
    idx = bundles.strands[near].ravel()
    idx = idx[idx >= 0]
    idx = idx[~done[idx]]
    lb = _box_sums(st, tuple(c[idx] for c in sset.cols), caps[idx // sset.block])
    under = np.isfinite(lb)
    _best_first(st, sset, keep, idx[under], lb[under] * _LB_SHRINK, bests, done)


def _box_all(st: _Stroke, sset: _Set, keep: int, bests: _Bests, done: np.ndarray) -> None:
    """The refinement's box bound: every strand not ``done`` whose box bound over every stroke
    point is at most its group's cap, evaluated in one pass against the caps (its given seed
    has made them near-final, so the sorting of a best-first pass would buy nothing)."""
    caps = bests.caps(keep)
    lb = _box_sums(st, sset.cols, np.where(sset.valid & ~done, np.repeat(caps, sset.block),
                                           -1.0))
    idx = np.flatnonzero(np.isfinite(lb))
    _evaluate_into(st, sset, idx, caps[idx // sset.block], bests, done)


def _box_sums(st: _Stroke, cols: tuple, thr: np.ndarray) -> np.ndarray:
    """:func:`box_bound_sums` of the boxes ``cols`` (lo_x, lo_y, hi_x, hi_y), on two threads
    when there are many."""
    cols = tuple(np.ascontiguousarray(c) for c in cols)
    thr = np.ascontiguousarray(thr, dtype=np.float64)
    return _in_halves(lambda a, b: box_bound_sums(st.uv, st.order, *(c[a:b] for c in cols),
                                                  thr[a:b]), len(thr), st.m)


def _box_is_cheaper(thr: float, pairs: int, limit: int) -> bool:
    """Whether the box bound over every stroke point (:func:`_box_search`, :func:`_box_all`)
    should replace the sample bound at ``thr``: when the latter would need ``pairs`` >
    ``limit`` (stroke point, sample) pairs (a long stroke, or one far from the strands: its
    pairs grow with the points and R^2, the box bound's cost with the points alone) and thr
    is finite (the box bound's passes stop at it)."""
    return bool(np.isfinite(thr)) and pairs > limit


def _open_groups(example_lb: np.ndarray | None, caps: np.ndarray) -> np.ndarray:
    """(G,) bool: the groups whose example bound (None: no bound) is at most their cap (a
    group above it has every strand's D > its cap: it cannot change the result)."""
    return np.ones(len(caps), dtype=bool) if example_lb is None else example_lb <= caps


def _best_first(st: _Stroke, sset: _Set, keep: int, idx: np.ndarray, lb: np.ndarray,
                bests: _Bests, done: np.ndarray) -> None:
    """§3.4 step 3: evaluate the candidate strands ``idx`` (their LBs ``lb``, in any order)
    best first, in chunks of the CHUNK smallest LBs left (each sorted), until the smallest LB
    left exceeds the ``keep``-th best; a strand is evaluated only if its LB is at most its
    own group's best too (with keep = all groups the keep-th best is the worst group's, far
    above most groups' own). Evaluated strands are marked ``done``.

    Chunks are picked by partition, not by sorting every candidate: a far stroke has tens of
    thousands, of which the threshold soon leaves a few (72,500 candidates, 10,700 evaluated:
    a stable sort of them all took 8.5 ms, the 3 partitions take about 1)."""
    thr = bests.threshold(keep)
    live = lb <= thr
    idx, lb = idx[live], lb[live]
    while len(idx):
        if len(idx) > CHUNK:
            part = np.argpartition(lb, CHUNK - 1)
            take, rest = part[:CHUNK], part[CHUNK:]
        else:
            take, rest = np.arange(len(idx)), np.zeros(0, dtype=np.int64)
        take = take[np.argsort(lb[take], kind="stable")]
        sel = idx[take]
        own = bests.caps(keep, thr)[sel // sset.block]
        useful = lb[take] <= own
        _evaluate_into(st, sset, sel[useful], own[useful], bests, done)
        thr = bests.threshold(keep)
        idx, lb = idx[rest], lb[rest]
        live = lb <= thr
        idx, lb = idx[live], lb[live]


# ----------------------------------------------------------------------------------------------
# Retrieval
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Candidate:
    """One example's best strand for a stroke.

    Attributes
    ----------
    example : database example index (mirrors included).
    strand : full-resolution root index of the strand.
    distance : D (px), Eq. 1 (or the direction-aware variant).
    level : "full" (searched over every full-resolution strand) or "coarse" (coarse copy).
    """

    example: int
    strand: int
    distance: float
    level: str


@dataclass(frozen=True)
class RetrievalResult:
    """The label of one stroke (§3.1): example E_k and its best strand S_k.

    Attributes
    ----------
    example, strand : the pick; ``strand`` is a full-resolution root index.
    distance : D(U, S_k), px; ``mean_distance`` = D / m, px.
    level : "full" or "coarse" (no full-resolution strands given).
    coarse_strand : index into the coarse copy's S' of the example's best coarse strand.
    candidates : the next examples, best first (refined ones, then coarse ones).
    evaluated : strands evaluated in chunks (coarse + full; some stopped after the 12 bound
        points once their partial sum exceeded the threshold).
    """

    example: int
    strand: int
    distance: float
    mean_distance: float
    level: str
    coarse_strand: int
    candidates: tuple[Candidate, ...]
    evaluated: int


def _coarse_ranking(projected: ProjectedDatabase, st: _Stroke, keep: int, pin: int | None,
                    grid: bool = True):
    """Exact coarse pass: [(example, coarse strand, D)] best first, and the evaluated count."""
    sset = projected.coarse_set()
    offset = 0
    if pin is not None:
        sset, offset, keep = sset.part(pin), pin, 1
    bests = _search(st, sset, keep, grid=grid)
    order = np.lexsort((np.arange(len(bests.d)), bests.d))[:keep]
    ranked = [(int(g) + offset, int(bests.arg[g] % sset.block), float(bests.d[g]))
              for g in order if np.isfinite(bests.d[g])]
    return ranked, bests.evaluated


def _refine(projected: ProjectedDatabase, st: _Stroke, ranked, refine: int):
    """Full-resolution pass over the ``refine`` best examples: [Candidate], evaluated count."""
    out, evaluated = [], 0
    for e, s, _ in ranked[:refine]:
        sset = projected.full_set(e)
        root = int(projected.root_index[s])
        extra = [root] if root < len(sset.valid) else []
        bests = _search(st, sset, 1, extra)
        evaluated += bests.evaluated
        if np.isfinite(bests.d[0]):
            out.append(Candidate(e, int(bests.arg[0]), float(bests.d[0]), "full"))
    out.sort(key=lambda c: (c.distance, c.example))
    return out, evaluated


def retrieve(
    stroke: np.ndarray,
    projected: ProjectedDatabase,
    *,
    keep: int = 4,
    refine: int = 4,
    pin: int | None = None,
    direction: bool = False,
    lambda_o: float = LAMBDA_O,
    lambda_r: float = LAMBDA_R,
    sample_bound: bool = True,
) -> RetrievalResult:
    """Eq. 2 for one stroke: the best example and strand, by exact best-first search (§3.4).

    Parameters
    ----------
    stroke : (m, 2) float, px, prepared (§3.2), root -> tip.
    projected : the photo's :class:`ProjectedDatabase` (:func:`project_coarse`).
    keep : examples whose exact coarse best strand is kept (the pick and the report).
    refine : of those, how many are searched again over all full-resolution strands
        (0, or no ``full_strands`` in ``projected``: the coarse result is returned).
    pin : force this example index (only its strands are searched).
    direction : the §3.3 direction-aware variant (``lambda_o``, ``lambda_r``).
    sample_bound : prune the coarse pass with the sample bound (default); False uses the box
        bound alone (same result, slower; kept for comparison).

    Returns
    -------
    :class:`RetrievalResult`.

    Raises
    ------
    RetrievalError : bad stroke, ``pin`` out of range, ``keep`` < 1, or no valid strand.
    """
    st = _as_stroke(stroke, direction, lambda_o, lambda_r)
    if int(keep) < 1 or int(refine) < 0:
        raise RetrievalError(f"keep must be >= 1 and refine >= 0, got {keep} / {refine}")
    if pin is not None and not 0 <= int(pin) < projected.examples:
        raise RetrievalError(f"pin {pin} is not an example index (0..{projected.examples - 1})")
    ranked, evaluated = _coarse_ranking(projected, st, int(keep), pin, bool(sample_bound))
    if not ranked:
        raise RetrievalError("no valid strand to retrieve from")
    coarse = [Candidate(e, int(projected.root_index[s]), d, "coarse") for e, s, d in ranked]
    full: list[Candidate] = []
    if projected.full_strands is not None and refine > 0:
        full, n_full = _refine(projected, st, ranked, int(refine))
        evaluated += n_full
    refined = {e for e, _, _ in ranked[:refine]} if full else set()
    picks = full + [c for c in coarse if c.example not in refined]
    best = picks[0]
    coarse_strand = next(s for e, s, _ in ranked if e == best.example)
    return RetrievalResult(best.example, best.strand, best.distance, best.distance / st.m,
                           best.level, coarse_strand, tuple(picks[1:]), evaluated)


def coarse_distances(
    stroke: np.ndarray,
    projected: ProjectedDatabase,
    limit: np.ndarray | None = None,
    *,
    direction: bool = False,
    lambda_o: float = LAMBDA_O,
    lambda_r: float = LAMBDA_R,
) -> np.ndarray:
    """Every example's D on the coarse copy: the exact distance (Eq. 1, or the §3.3 variant)
    of its best coarse strand, as :func:`retrieve` with ``keep`` = every example ranks them.

    Parameters
    ----------
    stroke : (m, 2) float, px, prepared (§3.2) and resampled as the coarse pass takes it.
    projected : the photo's :class:`ProjectedDatabase`.
    limit : (E,) float64 px or None. Given, an example is searched only up to its limit
        (-inf: not at all), which is much faster when most limits are low: its D is exact
        where D <= limit, and inf where D > limit.
    direction, lambda_o, lambda_r : as in :func:`retrieve`.

    Returns
    -------
    (E,) float64 px (inf for an example without a valid strand, or over its limit).
    """
    st = _as_stroke(stroke, direction, lambda_o, lambda_r)
    if limit is not None:
        limit = np.asarray(limit, np.float64)
        if limit.shape != (projected.examples,):
            raise RetrievalError(f"limit must be ({projected.examples},), got {limit.shape}")
    sset = projected.coarse_set()
    searched = None if limit is None else np.flatnonzero(limit >= 0)
    if searched is not None and len(searched) <= _FEW_EXAMPLES:
        # One example's strands alone: no pass over the other examples' samples.
        out = np.full(projected.examples, np.inf)
        for e in searched:
            out[e] = _search(st, sset.part(int(e)), 1, limit=limit[e:e + 1]).d[0]
    else:
        out = _search(st, sset, projected.examples, limit=limit).d.copy()
    if limit is not None:
        out[~(out <= limit)] = np.inf
    return out


def refine_examples(
    stroke: np.ndarray,
    projected: ProjectedDatabase,
    seeds: list[tuple[int, int]],
    *,
    direction: bool = False,
    lambda_o: float = LAMBDA_O,
    lambda_r: float = LAMBDA_R,
) -> list[Candidate | None]:
    """The full-resolution pass alone: per ``(example, strand)`` of ``seeds``, the example's
    exact best full-resolution strand for the stroke, searched as ``retrieve(stroke,
    projected, keep=1, refine=1, pin=example)`` searches it, with ``strand`` (a
    full-resolution root index, e.g. the coarse pass's best strand of the example) as the
    seed instead of a pinned coarse pass of its own. Seeds only lower the search's starting
    threshold, so the result is the same strand and distance, without the pinned pass.

    Parameters
    ----------
    stroke : (m, 2) float, px, prepared (§3.2), root -> tip.
    projected : the photo's :class:`ProjectedDatabase`, with ``full_strands``.
    seeds : [(example index, full-resolution root index)].
    direction, lambda_o, lambda_r : as in :func:`retrieve`.

    Returns
    -------
    One :class:`Candidate` (level "full") per seed, in the order given; None where the
    example has no usable full-resolution strand (``retrieve`` then falls back to the coarse
    copy: call it for those).
    """
    st = _as_stroke(stroke, direction, lambda_o, lambda_r)
    out: list[Candidate | None] = []
    for e, root in seeds:
        sset = projected.full_set(int(e))
        extra = [int(root)] if 0 <= int(root) < len(sset.valid) else []
        bests = _search(st, sset, 1, extra)
        found = np.isfinite(bests.d[0])
        out.append(Candidate(int(e), int(bests.arg[0]), float(bests.d[0]), "full")
                   if found else None)
    return out
