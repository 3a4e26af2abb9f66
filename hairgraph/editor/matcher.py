"""Per-stroke retrieval for the editor: the graph's Retrieve, one stroke at a time.

The photo's projected database (:class:`hairgraph.hair.retrieval.ProjectedDatabase`) is
loaded once, from the memo piece the graph's Retrieve node builds and reads, and kept in
memory; each stroke is then ranked by Retrieve's own :func:`rank_stroke` with the node's
params, so a stroke gives the result the graph gives for the same SVG. Results are memoised
per (prepared stroke points, pin): undo, redo and pins on other strokes cost nothing.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass

import numpy as np

from ..errors import DataError

#: Projected full-resolution examples kept in memory (memory-mapped memo pieces, ~10 MB each
#: at 10,000 x 100).
FULL_CACHE = 32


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
        self.projected.full_cache = FULL_CACHE
        self.names: list[str] = list(self.db.names)
        self._memo: dict[tuple[bytes, int | None], Match] = {}
        self._distances: dict[bytes, np.ndarray] = {}

    def nearest(self, prepared: list[np.ndarray]) -> int:
        """NearestExample's choice for these prepared strokes: the example whose Eq. 2
        distances summed over them are smallest (each stroke's distances memoised)."""
        from hairgraph_nodes.nearest_example import example_distances

        total = np.zeros(len(self.names))
        for stroke in prepared:
            key = np.ascontiguousarray(stroke, np.float32).tobytes()
            if key not in self._distances:
                if len(self._distances) > 2048:
                    self._distances.clear()
                self._distances[key] = example_distances(stroke, self.projected)
            total += self._distances[key]
        return int(np.argmin(total))

    def prefer(self, match: Match, stroke: np.ndarray, example: int) -> Match:
        """``match`` with Retrieve's near-tie preference for ``example`` applied."""
        from hairgraph_nodes.retrieve import prefer_near_tie

        ranked = prefer_near_tie(list(match.ranked), stroke, self.projected, example,
                                 self.params)
        return Match(tuple(ranked), match.seconds)

    def match(self, stroke: np.ndarray, pin: int | None, number: int) -> Match:
        """Rank one prepared stroke (m, 2) float32 px; ``pin`` an example index or None;
        ``number`` the 1-based stroke number for messages. :class:`StrokeRejected` when
        its best D/m is over Retrieve's ``max_mean_distance``."""
        from hairgraph.hair.retrieval import RetrievalError
        from hairgraph_nodes.retrieve import rank_stroke

        key = (np.ascontiguousarray(stroke, np.float32).tobytes(), pin)
        hit = self._memo.get(key)
        if hit is not None:
            return Match(hit.ranked, 0.0)
        start = time.perf_counter()
        try:
            ranked = tuple(rank_stroke(stroke, self.projected, pin, self.params))
        except RetrievalError as exc:
            raise StrokeRejected(f"stroke {number}: {exc}") from None
        mean, limit = ranked[0].distance / len(stroke), self.params["max_mean_distance"]
        if not mean <= limit:  # as Retrieve checks it, pinned or not
            raise StrokeRejected(
                f"stroke {number}: no strand of the database comes near it (best: "
                f"{self.names[ranked[0].example]}, D/m = {mean:.1f} px, over Retrieve's "
                f"max_mean_distance = {limit:g} px); draw it over the hair, root to tip")
        found = Match(ranked, time.perf_counter() - start)
        if len(self._memo) > 2048:
            self._memo.clear()
        self._memo[key] = found
        return found

    def strand_uv(self, example: int, strand: int) -> np.ndarray:
        """The full-resolution strand's projection (n, 2) px."""
        return self.camera.project(self.strands(example)[0][strand])[0]
