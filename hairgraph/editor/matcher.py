"""Per-stroke retrieval for the editor: the graph's Retrieve, one stroke at a time.

The photo's projected database (:class:`hairgraph.hair.retrieval.ProjectedDatabase`) is
loaded once, from the memo piece the graph's Retrieve node builds and reads, and kept in
memory; each stroke is then ranked by Retrieve's own :func:`rank_stroke` with the node's
params, so a stroke gives the result the graph gives for the same SVG. Results are memoised
per (prepared stroke points, pin): undo, redo and pins on other strokes cost nothing; so is
the ranking against the preferred example that Retrieve's near-tie preference needs
(:meth:`StrokeMatcher.prefer`, asked for every stroke after every edit).

Warm-up (:meth:`StrokeMatcher.start_warm_up`): a background thread ranks one long throwaway
stroke (a session's first ranking pays for first page reads and starting threads), then stores
the projected full-resolution strands of every example (Retrieve's memo pieces, ~21 MB on
disk each at 10,000 x 100: 3.4 GB for the 164 examples of the built-in database, per photo)
while no stroke is being ranked, so a stroke never pays the first projection of the examples
it refines (~0.3-0.5 s each on the built-in database), and opens each (memory-mapped, so a
stroke does not spend 3-10 ms reading its arrays' headers and building its set). It keeps no
more in memory than one example's strands at a time (~25 MB) and the pages strokes read, and
a later session on the same photo finds them all stored.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..errors import DataError

#: Projected full-resolution examples kept open without a store to map them from (in memory,
#: ~21 MB each at 10,000 x 100). With Retrieve's memo pieces (as the editor has) every example
#: is kept open: memory-mapped, so only the pages read take (reclaimable) memory, and a stroke
#: never re-opens an example's ten arrays.
FULL_CACHE = 32
#: Entries each of the matcher's memos (rankings, pinned rankings, coarse rankings, bounds)
#: holds before it is emptied.
MEMO_LIMIT = 2048


class StrokeRejected(DataError):
    """A stroke retrieval cannot use (nowhere near any strand of the database)."""


@dataclass(frozen=True)
class Match:
    """One stroke's ranked examples (``retrieval.Candidate``: example, strand, D px), best
    first (the first is the pick), and the seconds the ranking took (0 when memoised)."""

    ranked: tuple
    seconds: float


class StrokeMatcher:
    """Ranks strokes against the photo's projected database with Retrieve's params.

    Parameters
    ----------
    ctx : the Retrieve node's context (:func:`hairgraph.editor.loader.node_context`) with
        inputs database and camera.
    """

    def __init__(self, ctx) -> None:
        from hairgraph_nodes.retrieve import load_projection, projection_parts

        self.db, self.camera = ctx.inputs["database"], ctx.inputs["camera"]
        self.params = dict(ctx.params)
        full = functools.lru_cache(maxsize=16)(self.db.strands)
        self.strands = full
        self.projected = load_projection(ctx, projection_parts(ctx, self.db, self.camera),
                                         self.db, self.camera, full)
        # Strokes come back to the same examples (undo, redo, small changes): keep more of
        # the projected full-resolution examples than a one-shot cook does.
        self.projected.full_cache = (len(self.db) if self.projected.full_store is not None
                                     else FULL_CACHE)
        self.projected.add_stroke_indexes()  # many strokes against one photo: worth its 0.5 s
        self.names: list[str] = list(self.db.names)
        self._memo: dict[tuple[bytes, int | None], Match] = {}
        self._pinned: dict[tuple[bytes, int], list] = {}
        self._bounds: dict = {}  # prepared stroke -> its StrokeBounds
        self._coarse: dict = {}  # prepared stroke -> Retrieve's coarse ranking of it (Eq. 1)
        self._idle = threading.Event()  # set while no stroke is being ranked
        self._idle.set()
        self._thrown = threading.Event()  # set once the warm-up's throwaway ranking is done
        self._thrown.set()
        self._busy_lock, self._busy_count = threading.Lock(), 0
        self.warm_up_thread: threading.Thread | None = None
        self.warmed = 0  # examples the warm-up has made sure are stored

    @contextlib.contextmanager
    def _busy(self):
        """Retrieval running: the warm-up waits (several may nest across threads). It starts
        after the warm-up's throwaway ranking: beside it, the two would share retrieval's
        worker threads (and, on a fresh install, compile its kernels at once)."""
        self._thrown.wait()
        with self._busy_lock:
            self._busy_count += 1
            self._idle.clear()
        try:
            yield
        finally:
            with self._busy_lock:
                self._busy_count -= 1
                if self._busy_count == 0:
                    self._idle.set()

    def start_warm_up(self, log=None) -> threading.Thread:
        """Store every example's projected full-resolution strands in a background thread
        (daemon, lowest priority, pausing while a stroke is ranked); ``log(text)`` gets one
        line when it is done."""
        self.warm_up_thread = threading.Thread(target=self._warm_up, args=(log,), daemon=True,
                                               name="retrieval-warm-up")
        self._thrown.clear()
        self.warm_up_thread.start()
        return self.warm_up_thread

    def _warm_up(self, log) -> None:
        # The throwaway ranking first, at normal priority: threads it starts (retrieval's
        # worker pool, which later strokes use) would inherit this thread's nice value.
        try:
            self._first_ranking()
        finally:
            self._thrown.set()
        try:  # the thread's own nice value (Linux: a thread is a task)
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
        except (AttributeError, OSError):
            pass
        start, projected = time.perf_counter(), 0
        for e in range(len(self.names)):
            self._idle.wait()
            projected += self.projected.store_full(e, self.db.strands)
            if self.projected.full_cache >= len(self.names):
                # opened too (memory-mapped: a few MB of memory each): a stroke refining it
                # then skips the 3-10 ms of reading its arrays' headers and building its set
                self._idle.wait()
                self.projected.full_set(e)
            self.warmed = e + 1
        if log is not None:
            log(f"hairgraph edit: the full-resolution projections of all {len(self.names)} "
                f"examples are stored ({projected} projected now, in "
                f"{time.perf_counter() - start:.0f} s)")

    def _first_ranking(self) -> None:
        """Rank one throwaway stroke (not memoised): a session's first ranking otherwise pays
        for the first page reads of the coarse copy and the stroke indexes, and for starting
        retrieval's worker threads and their first memory. The stroke is the coarse copy's
        longest projected strand, so that it takes the long strokes' paths, which run on
        those threads (measured on the editor benchmark's first stroke, 138 points, ranked
        again in 37-42 ms: 58-69 ms the first time after the 4-point throwaway taken before,
        which started no thread; 48-62 ms after this one, 6 ms less in each of 4 pairs of
        runs)."""
        from hairgraph.hair.strokes import prepare_strokes
        from hairgraph_nodes.retrieve import rank_stroke

        uv = longest_strand(self.projected.uv, self.projected.valid)
        if uv is None:
            return
        with contextlib.suppress(Exception):  # a warm-up only: a stroke will say what is wrong
            (stroke,) = prepare_strokes([uv], spacing_px=5.0, source="warm-up")
            rank_stroke(stroke, self.projected, None, self.params)

    def nearest(self, prepared: list[np.ndarray]) -> int:
        """NearestExample's choice for these prepared strokes: the example whose Eq. 2
        distances summed over them are smallest, by branch and bound
        (:func:`hairgraph.hair.nearest.nearest_choice`) on per-stroke distance bounds kept
        between edits. A stroke :meth:`match` has ranked starts its bounds from that ranking's
        coarse pass (its best examples exact) instead of a coarse search of their own."""
        from hairgraph.hair.nearest import nearest_choice
        from hairgraph_nodes.nearest_example import stroke_bounds

        bounds = []
        with self._busy():
            for stroke in prepared:
                key = stroke_key(stroke)
                if key not in self._bounds:
                    remember(self._bounds, key, stroke_bounds(stroke, self.projected,
                                                              self._coarse.get(key)))
                bounds.append(self._bounds[key])
            return nearest_choice(bounds)

    def prefer(self, match: Match, stroke: np.ndarray, example: int) -> Match:
        """``match`` with Retrieve's near-tie preference for ``example`` applied."""
        from hairgraph_nodes.retrieve import prefer_near_tie

        ranked = prefer_near_tie(list(match.ranked), stroke, self.projected, example,
                                 self.params, rank=self._rank_pinned)
        return Match(tuple(ranked), match.seconds)

    def _rank_pinned(self, stroke: np.ndarray, projected, pin: int, params: dict) -> list:
        """Retrieve's ``rank_stroke`` for a pinned stroke, memoised per (stroke, pin)."""
        from hairgraph_nodes.retrieve import rank_stroke

        key = (stroke_key(stroke), int(pin))
        if key not in self._pinned:
            with self._busy():
                remember(self._pinned, key, rank_stroke(stroke, projected, pin, params))
        return self._pinned[key]

    def match(self, stroke: np.ndarray, pin: int | None, number: int) -> Match:
        """Rank one prepared stroke (m, 2) float32 px; ``pin`` an example index or None;
        ``number`` the 1-based stroke number for messages. :class:`StrokeRejected` when
        its best D/m is over Retrieve's ``max_mean_distance``."""
        from hairgraph.hair.retrieval import RetrievalError
        from hairgraph_nodes.retrieve import coarse_ranking, far_stroke_problem, rank_stroke

        points = stroke_key(stroke)
        key = (points, pin)
        hit = self._memo.get(key)
        if hit is not None:
            return Match(hit.ranked, 0.0)
        start = time.perf_counter()
        try:
            with self._busy():
                coarse = None if pin is not None else coarse_ranking(stroke, self.projected,
                                                                     self.params)
                ranked = tuple(rank_stroke(stroke, self.projected, pin, self.params, coarse))
        except RetrievalError as exc:
            raise StrokeRejected(f"stroke {number}: {exc}") from None
        if coarse is not None and not self.params["direction"]:  # NearestExample's Eq. 1
            remember(self._coarse, points, coarse)
        problem = far_stroke_problem(number - 1, ranked[0], len(stroke), self.names,
                                     self.params["max_mean_distance"])
        if problem is not None:  # Retrieve's own check, pinned or not (a drawn stroke)
            raise StrokeRejected(problem + "; draw it over the hair, root to tip")
        found = Match(ranked, time.perf_counter() - start)
        remember(self._memo, key, found)
        return found

    def strand_uv(self, example: int, strand: int) -> np.ndarray:
        """The full-resolution strand's projection (n, 2) px."""
        return self.camera.project(self.strands(example)[0][strand])[0]


def stroke_key(stroke: np.ndarray) -> bytes:
    """The memo key of a prepared stroke (m, 2) px: its float32 points' bytes."""
    return np.ascontiguousarray(stroke, np.float32).tobytes()


def remember(memo: dict, key, value) -> None:
    """``memo[key] = value``, the memo emptied first once it holds over :data:`MEMO_LIMIT`
    entries (a long session's strokes do not pile up)."""
    if len(memo) > MEMO_LIMIT:
        memo.clear()
    memo[key] = value


def longest_strand(uv: np.ndarray, valid: np.ndarray) -> np.ndarray | None:
    """The valid strand of ``uv`` (E, S, n, 2) px (``valid`` (E, S) bool) whose polyline is
    longest, (n, 2) px root to tip; None when no valid strand has a finite, positive length."""
    length = np.linalg.norm(np.diff(np.asarray(uv, np.float32), axis=2), axis=3).sum(axis=2)
    length[~np.asarray(valid, bool) | ~np.isfinite(length)] = -1.0
    e, s = np.unravel_index(int(np.argmax(length)), length.shape)
    return np.asarray(uv[e, s]) if length[e, s] > 0 else None
