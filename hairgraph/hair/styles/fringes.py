"""Fringes (straight, side-swept, curtain): which roots, their comb, the cut line."""

from __future__ import annotations

import numpy as np

from ._common import normalise, tangent
from .params import StyleParams
from .scalp import Scalp


def fringe_mask(p: StyleParams, sc: Scalp) -> np.ndarray:
    """(R,) bool, roots cut as the fringe (front hairline band)."""
    if p.fringe == "none":
        return np.zeros(len(sc.phi), dtype=bool)
    a = np.degrees(np.abs(sc.phi))
    half_width = 48.0 if p.fringe != "side_swept" else 55.0
    depth = p.fringe_depth_mm * (1.0 - 0.4 * (a / half_width) ** 2)
    return (a < half_width) & (sc.above_mm < depth)



def fringe_comb(p: StyleParams, sc: Scalp, fringe: np.ndarray) -> np.ndarray:
    n = sc.nrm[fringe]
    x = sc.pos[fringe, 0]
    if p.fringe == "straight":
        spread = 0.35 * tangent((1.0, 0.0, 0.0), n) * (x / 60.0)[:, None]
        v = tangent((0.0, -1.0, 0.8), n) + spread
    elif p.fringe == "side_swept":
        s = -1.0 if p.fringe_side == "right" else 1.0
        v = tangent((s * 1.0, -0.45, 0.55), n)
    else:  # curtain: parted in the middle, falling outward over the forehead corners
        side = np.where(x >= 0, 1.0, -1.0)[:, None]
        v = tangent((0.0, -1.0, 0.7), n) + side * tangent((0.55, 0.0, 0.0), n)
    return normalise(v)



def fringe_cut_line(p: StyleParams) -> tuple[float, float]:
    """The fringe's cut height (mm) at x (mm) as ``(a, b)``: straight ``a + b x^2`` (flat with
    rounded ends), side-swept ``a - b x`` (rising toward ``fringe_side``), curtain
    ``a - b |x|`` (an arch, longest at the temples); (0, 0) without a fringe. The growth
    kernel (:mod:`.march_kernels`) ends a strand that reaches the line in front of the face."""
    if p.fringe == "straight":
        return p.fringe_y_mm, 0.004
    if p.fringe == "side_swept":
        s = -1.0 if p.fringe_side == "right" else 1.0
        return p.fringe_y_mm + 8.0, 0.28 * s
    if p.fringe == "curtain":
        return p.fringe_y_mm + 24.0, 0.95
    return 0.0, 0.0


# ---------------------------------------------------------------------------------------------
