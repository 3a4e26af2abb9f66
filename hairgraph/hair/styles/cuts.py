"""Cuts: per-root target lengths, hard (bald / shaved / undercut / mohawk) regions, the hem
of bobs and long blunt cuts."""

from __future__ import annotations

import numpy as np

from hairgraph.hair.head import SCALP_CENTER

from ._common import normalise, smoothstep
from .params import StyleParams
from .scalp import HEAD_RADIUS, Scalp, scalp_direction


def target_lengths(p: StyleParams, sc: Scalp, rng: np.random.Generator) -> np.ndarray:
    """(R,) target lengths in mm (0 in hard regions)."""
    w = sc.weights
    offs = {
        "fringe": p.length_fringe_mm,
        "top": p.length_top_mm,
        "crown": p.length_crown_mm,
        "sides": p.length_sides_mm,
        "back": p.length_back_mm,
        "nape": p.length_nape_mm,
    }
    length = p.length_mm + sum(w[k] * v for k, v in offs.items())
    jitter = np.clip(1.0 + p.length_noise * rng.standard_normal(len(length)), 0.6, 1.4)
    length = np.maximum(length, 0.0) * jitter
    return np.where(hard_region(p, sc), 0.0, length)


def hard_region(p: StyleParams, sc: Scalp) -> np.ndarray:
    """(R,) bool, roots that grow nothing."""
    x, y = sc.pos[:, 0], sc.pos[:, 1]
    a = np.degrees(np.abs(sc.phi))
    bald = np.zeros(len(x), dtype=bool)
    if p.undercut_y_mm is not None:
        bald |= y < p.undercut_y_mm
    if p.shaved_side is not None:
        side = 1.0 if p.shaved_side == "left" else -1.0
        bald |= (side * x > 12.0) & (y < p.shave_y_mm)
    if p.receding_mm > 0:
        # Deeper at the temples than at the centre (an M-shaped hairline).
        temple = 0.35 + 0.65 * smoothstep(5.0, 38.0, a)
        depth = p.receding_mm * temple * (1 - smoothstep(65.0, 90.0, a))
        bald |= sc.above_mm < depth
    if p.bald_crown_mm > 0:
        crown = scalp_direction(np.array(180.0), np.array(30.0))
        rel = normalise(sc.pos - SCALP_CENTER)
        ang = np.arccos(np.clip(rel @ crown, -1, 1)) * HEAD_RADIUS
        bald |= ang < p.bald_crown_mm
    if p.mohawk_halfwidth_mm is not None:
        bald |= np.abs(x) > p.mohawk_halfwidth_mm
    return bald
