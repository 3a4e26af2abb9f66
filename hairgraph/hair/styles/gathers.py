"""Gathers (ponytails, pigtails, buns, half-up): tie points, bundle centrelines, steering."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgraph.hair.frames import frames_along

from ._common import normalise, smoothstep
from .collide import body_sampler
from .params import StyleParams
from .scalp import Scalp, tie_point_on


@dataclass(frozen=True, eq=False)
class Gather:
    mask: np.ndarray  # (R,) bool, gathered roots
    tie: np.ndarray  # (R,) int, which tail
    target: np.ndarray  # (R, 3) per-strand point in the tie
    offset: np.ndarray  # (R, 2) offsets in the tail frame
    tail_len: np.ndarray  # (R,) mm
    centre: np.ndarray  # (T, K, 3) tail centrelines, 1 mm spacing
    u: np.ndarray  # (T, K, 3) frames
    v: np.ndarray  # (T, K, 3)
    spread: np.ndarray  # (K,) bundle spread factor along the tail
    table: np.ndarray  # (T * K, 10) rows [centre, u, v, spread] for one gather per lookup
    via: np.ndarray  # (R, 3) first aim of strands rooted in front of an ear (above the ear)
    use_via: np.ndarray  # (R,) bool


TIES = {
    # gather -> list of (phi_deg, psi_deg) tie points on the scalp
    "ponytail_high": [(180.0, 42.0)],
    "ponytail_low": [(180.0, 102.0)],
    "ponytail_side": [(-118.0, 100.0)],
    "pigtails": [(-112.0, 92.0), (112.0, 92.0)],
    "bun_top": [(180.0, 14.0)],
    "bun_low": [(180.0, 98.0)],
    "half_up": [(180.0, 62.0)],
}
_TIE_RADIUS_MM = 8.0


def gather_of(p: StyleParams, sc: Scalp, fringe, valid, sampler, rng) -> Gather | None:
    if p.gather == "none":
        return None
    r = len(sc.phi)
    mask = valid & ~fringe
    if p.gather == "half_up":
        mask &= sc.pos[:, 1] > p.gather_split_y_mm
    ties = TIES[p.gather]
    tie = np.zeros(r, dtype=np.int64)
    if len(ties) == 2:
        tie = (sc.pos[:, 0] >= 0).astype(np.int64)
    bun = p.gather.startswith("bun")
    centres, us, vs = [], [], []
    kmax = int(np.ceil(p.tail_length_mm * 1.1)) + 2
    for phi, psi in ties:
        t0, n0 = tie_point_on(sc, phi, psi, p.tie_offset_mm)
        if bun:
            c = bun_coil(t0, n0, kmax)
        else:
            c = falling_tail(p, t0, n0, kmax, sampler)
        u, v = frames_along(c)
        centres.append(c)
        us.append(u)
        vs.append(v)
    rad = _TIE_RADIUS_MM * (1.4 if bun else 1.0) * np.sqrt(rng.random(r))
    ang = rng.random(r) * 2 * np.pi
    offset = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=1)
    centre, u, v = np.stack(centres), np.stack(us), np.stack(vs)
    target = centre[tie, 0] + offset[:, :1] * u[tie, 0] + offset[:, 1:] * v[tie, 0]
    if bun:
        tail_len = p.tail_length_mm * (0.8 + 0.2 * rng.random(r))
        spread = np.ones(kmax)
    else:
        tail_len = p.tail_length_mm * (0.72 + 0.3 * rng.random(r) ** 0.7)
        s = np.arange(kmax) / max(p.tail_length_mm, 1.0)
        spread = 1.0 + p.tail_flare * smoothstep(0.0, 0.35, s) * (0.7 + 0.6 * s)
    nt = centre.shape[0]
    table = np.concatenate([centre, u, v, np.broadcast_to(spread[None, :, None], (nt, kmax, 1))], 2)
    table = table.reshape(nt * kmax, 10)
    # Hair in front of an ear is first combed up over it (a straight pull would catch on it).
    x, y, z = sc.pos[:, 0], sc.pos[:, 1], sc.pos[:, 2]
    use_via = mask & (np.abs(x) > 42.0) & (z > -15.0) & (y < 55.0)
    via = np.stack([np.sign(x) * 68.0, np.full(r, 66.0), np.full(r, -22.0)], axis=1)
    if p.gather == "ponytail_side":  # the far side's hair crosses over the back of the head
        far = mask & (x > -10.0) & (z > -70.0)
        via[far] = (0.0, 40.0, -108.0)
        use_via |= far
    return Gather(
        mask, tie, target, offset, tail_len, centre, u, v, spread, table, via, use_via
    )


def falling_tail(p: StyleParams, t0: np.ndarray, n0: np.ndarray, k: int, sampler) -> np.ndarray:
    """(k, 3) centreline of a falling bundle from tie point t0 leaving along n0, 1 mm steps:
    each step along 3 exp(-arc / 18) n0 + gravity (arc / 35)^2 down (and slightly back where
    n0 does not face back), then pushed out of the head and the body to clear the bundle
    (:func:`.march_kernels.falling_tail`)."""
    from . import march_kernels as mk

    out = np.empty((k, 3))
    clear = _TIE_RADIUS_MM * 1.6 + 3.0 + 0.5 * p.volume_mm
    n0 = normalise(n0 + np.array([0.0, 0.25, 0.0]))
    grids = []
    for field in (sampler, body_sampler()):
        box = np.array([*field.origin, *field.upper, 1.0 / field.h])
        grids += [field.flat, box, np.asarray(field.shape, dtype=np.int64)]
    mk.falling_tail(np.asarray(t0, dtype=np.float64), n0, float(p.gravity), clear,
                    tuple(grids), out)
    return out


def bun_coil(t0: np.ndarray, n0: np.ndarray, k: int) -> np.ndarray:
    """(k, 3) centreline of a bun: a coil around the tie normal, rising away from the head."""
    a = normalise(n0[None])[0]
    e1 = normalise(np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])[None])[0]
    e2 = np.cross(a, e1)
    s = np.arange(k, dtype=np.float64)
    rho = 13.0 + 11.0 * np.clip(s / 220.0, 0, 1)
    theta = np.cumsum(np.r_[0.0, 1.0 / rho[1:]])
    rise = 24.0 * np.clip(s / k, 0, 1) ** 0.8
    base = t0 - rho[0] * e1
    ring = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
    return base + rho[:, None] * ring + rise[:, None] * a



# ---------------------------------------------------------------------------------------------
# Curl, clumping.
# ---------------------------------------------------------------------------------------------
