"""The example nearest all the strokes (NearestExample's choice), without every distance.

NearestExample (the fidelity baseline, ALGORITHMS §10) picks the example whose Eq. 2
distances summed over the strokes are smallest, ``argmin_e sum_k D_k(e)`` (ties: the lowest
index), and reports every example's sum, so it computes every ``D_k(e)`` exactly on the
coarse copy. The editor needs the choice alone, after every edit (Retrieve's near-tie
preference and the preview's fallback label both use it), and most examples are far from
some stroke: their sums cannot be the smallest, and proving that is cheap with a bound.

Branch and bound over examples: per stroke, :class:`StrokeBounds` holds a lower bound of
``D_k(e)`` for every example, exact where known. It starts from the stroke's best examples
(Retrieve's coarse ranking of the stroke when the caller has it, else one coarse search for
the best; the last one's D bounds every other example's from below). Each round takes the
smallest exact sum as the incumbent and, for each example whose summed lower bound is not
above it, searches each stroke's distance only up to what would still let that example win
(:func:`hairgraph.hair.retrieval.coarse_distances` with a per-example limit): an example
either becomes exact, or its bound rises above the incumbent. The result is exactly
NearestExample's choice (same distances, summed in the same order), and the bounds stay
valid for any later set of strokes, so the editor keeps them per stroke.
"""

from __future__ import annotations

import numpy as np

from .retrieval import RetrievalError, coarse_distances, retrieve

#: Relative slack added to each search limit: a pruned example's bound then ends strictly
#: above the incumbent, so no round repeats (the bound stays a true lower bound).
_SLACK = 1e-7


class StrokeBounds:
    """Lower bounds (px, at the stroke's own point count) of one stroke's coarse Eq. 2
    distance to every example of a projected database.

    Parameters
    ----------
    coarse_uv : (m', 2) float px, the stroke resampled for the coarse pass.
    scale : m / m', the factor from the coarse distance to the stroke's own (as
        NearestExample scales it).
    projected : the photo's :class:`~hairgraph.hair.retrieval.ProjectedDatabase`.
    ranked : optional ``[(example, D)]``, the exact best examples of a coarse pass of this
        ``coarse_uv`` (Eq. 1, not the direction-aware variant; ``D`` the coarse distance
        times ``scale``), best first, as many as that pass kept (e.g. Retrieve's ranking of
        the stroke): those examples start exact and every other one at the last ``D``. None:
        one coarse search for the best example is made here.

    Attributes
    ----------
    lower : (E,) float64 px, ``lower[e] <= D(e)``.  exact : (E,) bool, ``lower[e] == D(e)``.
    """

    def __init__(self, coarse_uv: np.ndarray, scale: float, projected, ranked=None) -> None:
        self.coarse_uv, self.scale, self.projected = coarse_uv, float(scale), projected
        if not ranked:
            best = retrieve(coarse_uv, projected, keep=1, refine=0)
            ranked = [(best.example, best.distance * self.scale)]
        examples = np.array([int(e) for e, _ in ranked])
        d = np.array([float(v) for _, v in ranked])
        # Every example outside a pass's exact best has D >= the last of them (rounding by
        # the same scale keeps the order).
        self.lower = np.full(projected.examples, d.max())
        self.exact = np.zeros(projected.examples, dtype=bool)
        self.lower[examples], self.exact[examples] = d, True

    def tighten(self, which: np.ndarray, limit: np.ndarray) -> None:
        """Search the examples ``which`` (E,) bool up to ``limit`` (E,) px: each becomes exact
        (D <= limit) or gets ``lower`` >= limit."""
        which = which & ~self.exact
        if not which.any():
            return
        coarse_limit = np.where(which, np.asarray(limit, np.float64) / self.scale, -np.inf)
        d = coarse_distances(self.coarse_uv, self.projected, coarse_limit)
        found = which & np.isfinite(d)
        self.lower[found], self.exact[found] = d[found] * self.scale, True
        # D > coarse_limit, and rounding is monotonic: D * scale >= coarse_limit * scale.
        over = which & ~found
        self.lower[over] = np.maximum(self.lower[over], coarse_limit[over] * self.scale)


def nearest_choice(bounds: list[StrokeBounds]) -> int:
    """The example index of ``argmin_e sum_k D_k(e)`` (the lowest index on ties), tightening
    ``bounds`` (one per stroke, in stroke order) only as far as the choice needs.

    Raises
    ------
    RetrievalError : no strokes, or no example with a finite sum.
    """
    if not bounds:
        raise RetrievalError("no strokes to choose the nearest example for")
    count = len(bounds[0].lower)
    while True:
        state = _State(bounds)
        if state.choice is None:  # the smallest bound's example, exactly, as the incumbent
            first = np.zeros(count, dtype=bool)
            first[int(np.argmin(state.lower))] = True
            if not np.isfinite(state.lower[first]).all():
                raise RetrievalError("no example has strands near every stroke")
            for b in bounds:
                b.tighten(first, np.full(count, np.inf))
            continue
        if not state.open.any():
            return state.choice
        # One stroke at a time, the state renewed after each: a stroke's search raises bounds
        # (and may lower the incumbent), so the next stroke has fewer examples left to search.
        for k in np.argsort([-np.sum(~b.exact & state.open) for b in bounds], kind="stable"):
            b = bounds[k]
            slack = _SLACK * max(abs(state.incumbent), 1.0)
            # What this stroke may add for an open example to still reach the incumbent (an
            # example with no strand has inf bounds and is never open).
            with np.errstate(invalid="ignore"):
                room = state.incumbent - (state.lower - b.lower) + slack
            b.tighten(state.open, np.where(state.open, room, -np.inf))
            state = _State(bounds)
            if not state.open.any():
                break


class _State:
    """The sums of ``bounds``: ``lower`` (E,) summed in stroke order (NearestExample's sums
    where every stroke is exact), the incumbent ``choice`` (smallest exact sum, lowest index;
    None when no example is exact on every stroke) and its sum ``incumbent``, and ``open``
    (E,) bool: the examples not exact whose bound does not rule them out."""

    def __init__(self, bounds: list[StrokeBounds]) -> None:
        self.lower = np.zeros(len(bounds[0].lower))
        for b in bounds:
            self.lower += b.lower
        exact = np.logical_and.reduce([b.exact for b in bounds])
        self.choice, self.incumbent = None, np.inf
        self.open = np.zeros(len(exact), dtype=bool)
        if exact.any():
            sums = np.where(exact, self.lower, np.inf)
            self.choice = int(np.argmin(sums))
            self.incumbent = float(sums[self.choice])
            if not np.isfinite(self.incumbent):
                raise RetrievalError("no example has strands near every stroke")
            self.open = ~exact & (self.lower <= self.incumbent)
