"""Roots and scalp regions: per-root scalp coordinates, region weights, tie points."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hairgraph.hair.head import SCALP_CENTER, scalp_coordinates

from ._common import normalise

# Region centres as (|azimuth|, elevation) in degrees of the scalp coordinates (head.py).
_REGION_CENTRES = {
    "fringe": (0.0, 52.0),
    "top": (0.0, 0.0),
    "crown": (180.0, 40.0),
    "sides": (90.0, 82.0),
    "back": (180.0, 82.0),
    "nape": (180.0, 118.0),
}
_REGION_SIGMA_DEG = 24.0
HEAD_RADIUS = 95.0  # mm, converts scalp angles to approximate scalp distances

def root_arrays(roots) -> tuple[np.ndarray, np.ndarray]:
    """(positions (R, 3) float64, unit normals (R, 3) float64) from a roots object.

    Accepts an object with ``positions`` and ``normals`` attributes (``scalp_roots``), a
    mapping with those keys, or a tuple ``(positions, normals, ...)``.
    """
    if isinstance(roots, dict):
        pos, nrm = roots["positions"], roots["normals"]
    elif hasattr(roots, "positions"):
        pos, nrm = roots.positions, roots.normals
    else:
        pos, nrm = roots[0], roots[1]
    pos = np.asarray(pos, dtype=np.float64).reshape(-1, 3)
    nrm = normalise(np.asarray(nrm, dtype=np.float64).reshape(-1, 3))
    if len(pos) != len(nrm) or len(pos) == 0:
        raise ValueError("styles: roots need matching, non-empty positions and normals (R, 3)")
    return pos, nrm


@dataclass(frozen=True, eq=False)
class Scalp:
    """Per-root scalp quantities shared by every rule."""

    pos: np.ndarray  # (R, 3)
    nrm: np.ndarray  # (R, 3)
    phi: np.ndarray  # (R,) azimuth, rad, 0 at the face, +pi/2 at +x
    psi: np.ndarray  # (R,) elevation from the crown, rad
    above_mm: np.ndarray  # (R,) approximate scalp distance above the lower hairline
    layer: np.ndarray  # (R,) 0 at the hairline .. 1 at the top
    weights: dict  # region name -> (R,) partition of unity


def scalp_direction(abs_phi_deg: np.ndarray, psi_deg: np.ndarray) -> np.ndarray:
    a, s = np.radians(abs_phi_deg), np.radians(psi_deg)
    return np.stack([np.sin(s) * np.sin(a), np.cos(s), np.sin(s) * np.cos(a)], axis=-1)


def region_weights(positions: np.ndarray) -> dict[str, np.ndarray]:
    """Smooth scalp region weights, a partition of unity, symmetric in x.

    Parameters
    ----------
    positions : (R, 3) float, mm, points on the scalp.

    Returns
    -------
    dict region name (fringe, top, crown, sides, back, nape) -> (R,) float64 in [0, 1].
    """
    uv = scalp_coordinates(positions)
    u = scalp_direction(np.degrees(np.abs(uv[:, 0])), np.degrees(uv[:, 1]))
    raw = {}
    for name, (a, s) in _REGION_CENTRES.items():
        c = scalp_direction(np.array(a), np.array(s))
        ang = np.arccos(np.clip(u @ c, -1.0, 1.0))
        raw[name] = np.exp(-0.5 * (np.degrees(ang) / _REGION_SIGMA_DEG) ** 2) + 1e-9
    total = sum(raw.values())
    return {k: v / total for k, v in raw.items()}


def scalp_of(pos: np.ndarray, nrm: np.ndarray) -> Scalp:
    uv = scalp_coordinates(pos)
    phi, psi = uv[:, 0], uv[:, 1]
    # Lower hairline elevation per azimuth bin: the largest elevation of any root there.
    nb = 72
    b = np.clip(((phi + np.pi) / (2 * np.pi) * nb).astype(int), 0, nb - 1)
    hair = np.full(nb, np.nan)
    np.fmax.at(hair, b, psi)
    good = ~np.isnan(hair)
    if not good.all():
        xs = np.flatnonzero(good)
        hair = np.interp(np.arange(nb), xs, hair[good], period=nb)
    ker = np.array([1.0, 2.0, 3.0, 2.0, 1.0])
    hair = np.convolve(np.r_[hair[-2:], hair, hair[:2]], ker / ker.sum(), mode="valid")
    psi_h = np.maximum(hair[b], psi)
    above = (psi_h - psi) * HEAD_RADIUS
    layer = np.clip(1.0 - psi / np.maximum(psi_h, 1e-6), 0.0, 1.0)
    return Scalp(pos, nrm, phi, psi, above, layer, region_weights(pos))


def tie_point_on(scalp: Scalp, phi_deg: float, psi_deg: float, offset: float):
    """Tie point (3,) ``offset`` mm off the scalp at scalp direction (phi, psi), and its normal."""
    want = scalp_direction(np.array(abs(phi_deg)), np.array(psi_deg))
    want[0] *= np.sign(phi_deg) if phi_deg != 0 else 1.0
    rel = normalise(scalp.pos - SCALP_CENTER)
    i = int(np.argmax(rel @ want))
    pos, n = scalp.pos[i].copy(), scalp.nrm[i].copy()
    if phi_deg % 180.0 == 0.0:  # a tie on the midline stays on it (symmetric styles)
        pos[0], n[0] = 0.0, 0.0
        n /= np.linalg.norm(n)
    return pos + offset * n, n


# ---------------------------------------------------------------------------------------------
# Per-root rules: length, comb direction, lift.
# ---------------------------------------------------------------------------------------------
