"""NearestExample: the single database example closest to all the strokes (the baseline).

The fidelity benchmark's baseline (ALGORITHMS §10, issue "Fidelity" (a)): instead of one
example per stroke combined by the MRF, the one example whose Eq. 2 distances summed over
all strokes are smallest, its strands as the database holds them (regrown from the standard
roots). Retrieval's own machinery ranks every example for each stroke (the coarse pass of
:func:`hairgraph.hair.retrieval.retrieve` with ``keep`` = every example: exact on the coarse
copy), through the same stored per-photo projection as Retrieve.
"""

from __future__ import annotations

import functools

import numpy as np

from hairgraph.errors import NodeFailure
from hairgraph.node import Context, Input, Node, Output
from hairgraph_nodes.retrieve import (
    _check_inputs,
    coarse_stroke,
    load_projection,
    projection_parts,
)


class NearestExample(Node):
    """Pick the one database example nearest all the strokes (summed Eq. 2): the baseline."""

    version = 2
    inputs = [
        Input("database", "Database", "the hairstyle database"),
        Input("camera", "Camera", "the photo's camera, posed on the database's head"),
        Input("strokes", "Strokes", "the root-to-tip strokes (px)"),
    ]
    outputs = [
        Output("hair", "Strands", "the chosen example's strands on the standard roots "
               "(exampleId = the example)"),
        Output("ranking", "Json", "every example's summed distance (px) over the strokes, "
               "best first"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.strands import Strands

        db, camera, strokes = (ctx.inputs[k] for k in ("database", "camera", "strokes"))
        _check_inputs(ctx.inputs)
        full = functools.lru_cache(maxsize=2)(db.strands)
        ctx.progress(0.0, "projecting the coarse copy")
        projected = load_projection(ctx, projection_parts(ctx, db, camera), db, camera, full)
        totals = np.zeros(len(db))
        for k, stroke in enumerate(strokes.strokes):
            ctx.progress(0.1 + 0.8 * k / len(strokes), f"stroke {k + 1} of {len(strokes)}")
            totals += example_distances(stroke, projected)
        if not np.isfinite(totals).any():
            raise NodeFailure("no example has strands near every stroke",
                              field="inputs.strokes")
        best = int(np.argmin(totals))
        x, valid = full(best)
        hair = Strands.from_fixed(x, valid, primvars={
            "exampleId": np.full(len(valid), best, np.int32)})
        order = np.argsort(totals, kind="stable")
        ranking = {"strokes": len(strokes), "choice": db.names[best],
                   "examples": [{"name": db.names[e], "index": int(e),
                                 "distance_px": float(totals[e])} for e in order]}
        return {"hair": hair, "ranking": ranking}


def example_distances(stroke: np.ndarray, projected) -> np.ndarray:
    """(E,) float: Eq. 2 distance (px, at the stroke's own point count) from ``stroke`` (m, 2)
    to every example of ``projected``, exact on the coarse copy; inf for an example with no
    valid strand."""
    from hairgraph.hair.retrieval import coarse_distances

    coarse_uv, scale = coarse_stroke(stroke)
    return coarse_distances(coarse_uv, projected) * scale


def stroke_bounds(stroke: np.ndarray, projected, ranked=None):
    """The :class:`~hairgraph.hair.nearest.StrokeBounds` of ``stroke`` (m, 2) px: what
    :func:`~hairgraph.hair.nearest.nearest_choice` needs to give this node's choice without
    every example's distance. ``ranked``: Retrieve's coarse ranking of the stroke
    (:func:`hairgraph_nodes.retrieve.coarse_ranking`, without the direction-aware variant),
    which saves the bounds their own coarse search."""
    from hairgraph.hair.nearest import StrokeBounds

    return StrokeBounds(*coarse_stroke(stroke), projected,
                        None if ranked is None else [(c.example, c.distance) for c in ranked])
