"""The public entry points: :func:`generate_style`, :func:`tie_points`, :func:`style_names`."""

from __future__ import annotations

import numpy as np

from hairgraph.hair.resample import resample_fixed, resample_ragged

from ._common import dot
from .catalogue import CATALOGUE
from .collide import MIN_CLEARANCE, SdfSampler, face_push, push_out
from .comb import comb_directions, lift_scales
from .curls import clump, clump_labels, curl, tip_in
from .cuts import target_lengths
from .fringes import fringe_mask
from .gathers import TIES, gather_of
from .march import march
from .params import GeneratedStyle, StyleParams
from .scalp import root_arrays, scalp_of, tie_point_on


def generate_style(params: StyleParams, head, roots, sdf, samples: int = 100) -> GeneratedStyle:
    """Grow a procedural hairstyle on the given roots.

    Parameters
    ----------
    params : StyleParams (its ``seed`` makes the result deterministic).
    head : StandardHead (only its frame matters; the collisions use ``sdf`` and
        :func:`hairgraph.hair.head.body_sdf`).
    roots : scalp roots: an object with ``positions (R, 3)`` and outward unit ``normals (R, 3)``
        (as :func:`hairgraph.hair.roots.scalp_roots` returns), a dict with those keys, or a
        tuple ``(positions, normals, ...)``; mm, frame H.
    sdf : the head SDF grid (:func:`hairgraph.hair.head.head_sdf_grid`, or any object with
        ``origin``, ``spacing`` and ``values``); the compiled growth samples its nodes.
    samples : points per strand, >= 2.

    Returns
    -------
    GeneratedStyle; strand i grows from root i (point 0 equals the root position exactly).
    Every other point lies at least about 0.5 mm outside the head and the body.

    Raises ValueError for an SDF that is not a grid.
    """
    if not isinstance(params, StyleParams):
        raise ValueError("generate_style: params must be a StyleParams")
    if samples < 2:
        raise ValueError(f"generate_style: samples must be >= 2, got {samples}")
    del head  # the frame is fixed (frame H); geometry comes from sdf and body_sdf
    pos, nrm = root_arrays(roots)
    rng = np.random.default_rng([int(params.seed) & 0xFFFFFFFF, 0x5EED])
    sc = scalp_of(pos, nrm)
    sampler = SdfSampler(sdf)
    length = target_lengths(params, sc, rng)
    fringe = fringe_mask(params, sc) & (length > 0)
    comb = comb_directions(params, sc, fringe, rng)
    lift = lift_scales(params, sc, fringe)
    gather = gather_of(params, sc, fringe, length > 0, sampler, rng)
    flat, counts, valid, tie_arc = march(
        params, sc, length, comb, lift, fringe, gather, sampler, rng, keep=samples
    )

    r = len(pos)
    grown = np.zeros(r)
    if valid.any():
        seg = np.diff(flat.astype(np.float64), axis=0)
        seglen = np.sqrt(dot(seg, seg))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        seglen[starts[1:] - 1] = 0.0
        cum = np.concatenate([[0.0], np.cumsum(seglen)])
        grown = cum[starts + counts - 1] - cum[starts]
    valid &= grown > 0.5
    out = np.repeat(pos.astype(np.float32)[:, None, :], samples, axis=1)
    lengths = np.zeros(r, dtype=np.float32)
    vi = np.flatnonzero(valid)
    if vi.size:
        sel = np.repeat(valid, counts)
        x = resample_ragged(flat[sel], counts[vi], samples)
        labels = clump_labels(sc, comb, valid, max(params.clump_count, 240), rng)
        x = curl(params, x, grown[vi], comb[vi], labels[vi], tie_arc[vi], rng)
        tip_in(params, x)
        x = clump(params, x, labels[vi], np.ones(vi.size, dtype=bool))
        y = resample_fixed(x, samples).astype(np.float64)  # even again after curl and clumps
        y[:, 0] = pos[vi]
        tail = y[:, 1:].reshape(-1, 3)
        face_push(tail, margin=1.0)
        push_out(tail, sampler, MIN_CLEARANCE + 0.1)
        y[:, 1:] = tail.reshape(vi.size, samples - 1, 3)
        out[vi] = y.astype(np.float32)
        out[vi, 0] = pos[vi].astype(np.float32)
        seg = np.diff(out[vi].astype(np.float64), axis=1)
        lengths[vi] = np.sqrt(dot(seg, seg)).sum(axis=1)
    return GeneratedStyle(points=out, valid=valid, length_mm=lengths, params=params.to_dict())


def tie_points(params: StyleParams, roots) -> np.ndarray:
    """Tie points of a style's gather (ponytail, pigtails, bun, half-up), frame H, mm.

    Returns (T, 3) float64: T = 0 without a gather, 2 for pigtails ([right (x < 0), left]).
    """
    if params.gather == "none":
        return np.zeros((0, 3))
    pos, nrm = root_arrays(roots)
    sc = scalp_of(pos, nrm)
    ties = TIES[params.gather]
    return np.array([tie_point_on(sc, a, b, params.tie_offset_mm)[0] for a, b in ties])


def style_names() -> list[str]:
    """Names of the catalogue styles, in catalogue order."""
    return list(CATALOGUE)


# ---------------------------------------------------------------------------------------------
# The catalogue.
# ---------------------------------------------------------------------------------------------
