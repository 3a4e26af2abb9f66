"""Comb directions (parting, flow, crown whorl) and lift per root."""

from __future__ import annotations

import numpy as np

from ._common import dot, normalise, smoothstep, tangent
from .fringes import fringe_comb
from .params import StyleParams
from .scalp import Scalp, tie_point_on


def comb_directions(p: StyleParams, sc: Scalp, fringe: np.ndarray, rng) -> np.ndarray:
    """(R, 3) unit comb directions tangent to the scalp."""
    pos, n = sc.pos, sc.nrm
    down = tangent((0.0, -1.0, 0.0), n)
    fv, flow_w = flow_vector(p)
    flow = tangent(fv, n)

    # Crown whorl: hair radiates from a point behind the top, with a twist.
    wc, _ = tie_point_on(sc, 180.0, 32.0, 0.0)
    wc = wc + np.array([6.0, 0.0, 0.0])
    rad = normalise(tangent(pos - wc, n), fallback=np.array([0.0, 0.0, -1.0]))
    swirl = np.cross(n, rad)
    whorl_dir = normalise(rad + p.whorl_swirl * swirl)
    dist = np.linalg.norm(pos - wc, axis=1)
    comb = flow_w * normalise(flow) * smoothstep(0.0, 0.3, np.sqrt(dot(flow, flow)))[:, None]
    if p.parting == "none" and p.flow == "down":
        # Unparted hair radiates from the whorl on top; it only falls "down" on the sides.
        comb *= smoothstep(35.0, 75.0, np.degrees(sc.psi))[:, None]

    if p.parting in ("centre", "left", "right"):
        xp = {"centre": 0.0, "left": p.part_x_mm, "right": -p.part_x_mm}[p.parting]
        side = np.where(pos[:, 0] >= xp, 1.0, -1.0)
        away = normalise(tangent(np.zeros(3), n) + side[:, None] * tangent((1.0, 0.0, 0.0), n))
        on_top = smoothstep(68.0, 40.0, np.degrees(sc.psi))
        before_end = smoothstep(p.part_end_z_mm - 25.0, p.part_end_z_mm + 15.0, pos[:, 2])
        w_part = 2.5 * np.exp(-np.abs(pos[:, 0] - xp) / 55.0) * on_top * before_end
        w_whorl = p.whorl * np.exp(-dist / 45.0) * (1.0 - before_end)
        comb = comb + w_part[:, None] * away + w_whorl[:, None] * whorl_dir
    else:
        comb = comb + p.whorl * (1.0 if p.parting == "none" else 0.3) * whorl_dir

    if fringe.any():
        comb[fringe] = fringe_comb(p, sc, fringe)
    jitter = tangent(rng.standard_normal((len(pos), 3)), n)
    comb = comb + 0.12 * p.noise * jitter * np.sqrt(dot(comb, comb))[:, None]
    fallback = normalise(down + 1e-3 * tangent((0.0, 0.0, -1.0), n))
    out = normalise(tangent(comb, n))
    bad = dot(comb, comb) < 1e-8
    out[bad] = fallback[bad]
    return out


_FLOW_VECTORS = {
    "down": (0.0, -1.0, 0.0),
    "back": (0.0, -0.25, -1.0),
    "forward": (0.0, -0.3, 1.0),
    "left": (1.0, -0.3, 0.0),
    "right": (-1.0, -0.3, 0.0),
    "up": (0.0, 1.0, -0.15),
}


def flow_vector(p: StyleParams) -> tuple[np.ndarray, float]:
    """The global flow direction (3,) (unit) and its weight."""
    if p.parting == "slick_back":
        return normalise(np.array([_FLOW_VECTORS["back"]]))[0], 2.0 * p.flow_weight
    return normalise(np.array([_FLOW_VECTORS[p.flow]]))[0], p.flow_weight


def lift_scales(p: StyleParams, sc: Scalp, fringe: np.ndarray) -> np.ndarray:
    """(R,) lift length scale (mm) per root, blended over the regions."""
    w = sc.weights
    per = {
        "fringe": p.lift_fringe_mm,
        "top": p.lift_top_mm,
        "crown": p.lift_crown_mm,
        "sides": p.lift_sides_mm,
        "back": p.lift_back_mm,
        "nape": p.lift_sides_mm,
    }
    lift = sum(w[k] * (p.lift_mm if v is None else v) for k, v in per.items())
    if p.lift_fringe_mm is not None and fringe.any():
        lift[fringe] = p.lift_fringe_mm
    return np.maximum(lift, 0.3)
