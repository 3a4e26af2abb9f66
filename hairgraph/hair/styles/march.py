"""The growth core: every strand marches from its root, all in step (the compiled loop of
:mod:`.march_kernels`; this module plans the march and lays out its state).

Each step goes along the comb / flow / lift / gravity direction (or toward its tie for a
gathered strand, or along its bundle once tied), is pushed out of the head, the body and the
face keep-out zone, and ends the strand at its target length, the hem or the fringe cut.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import march_kernels as mk
from ._common import MIN_STEPS, STEP_MM
from .collide import body_sampler
from .comb import flow_vector
from .fringes import fringe_cut_line
from .gathers import Gather
from .params import StyleParams
from .scalp import Scalp

_PHASE0_MAX_MM = 600.0  # a gathered strand not at its tie by then ends where it is


@dataclass(frozen=True)
class _Plan:
    """Constants of one march (mm unless stated)."""

    kmax: int  # step limit
    gap: float  # a vertex is stored every ``gap`` mm of growth (and each strand's last point)
    hem_top: float | None  # no point above this height can be below the hem; None: no hem
    flow_vec: np.ndarray  # (3,) float32 unit global flow
    flow_w: float  # its weight
    comb_len: float  # how long a strand keeps its root comb
    hold: float  # 0..1, flow kept off the head
    curl_env: float  # a curly strand's centreline stays this much further out


def _step_sizes(length: np.ndarray, gather: Gather | None) -> np.ndarray:
    """(R,) base step (mm): 1 mm, finer for short hair (at least ``MIN_STEPS`` steps)."""
    h = np.where(length > 0, np.minimum(STEP_MM, length / MIN_STEPS), STEP_MM)
    if gather is not None:
        h[gather.mask] = STEP_MM
    return h


def _plan(p: StyleParams, length, valid, h, gather: Gather | None, keep: int) -> _Plan:
    steps = np.ceil(np.where(valid, length / np.maximum(h, 1e-9), 0)).astype(np.int64)
    kmax = int(steps.max(initial=0))
    if gather is not None:
        kmax = max(kmax, int(_PHASE0_MAX_MM + np.ceil(gather.tail_len.max())) + 1)
    gap = max(float(np.max(np.where(valid, length, 0.0), initial=0.0)) / (1.5 * keep), STEP_MM)
    if gather is not None:
        gap = max(gap, (_PHASE0_MAX_MM / 2 + float(gather.tail_len.max())) / (1.5 * keep))
    hem_top = None
    if p.hem_y_mm is not None:
        hem_top = p.hem_y_mm + abs(p.hem_tilt) * 150.0 + 1.0
    flow_vec, flow_w = flow_vector(p)
    return _Plan(
        kmax=kmax, gap=gap, hem_top=hem_top, flow_vec=flow_vec.astype(np.float32),
        flow_w=flow_w, comb_len=max(p.comb_mm, 1.0), hold=float(np.clip(p.flow_hold, 0.0, 1.0)),
        curl_env=1.2 * p.curl_radius_mm * (1.0 + max(p.curl_growth, 0.0)),
    )


def _start(p: StyleParams, sc: Scalp, inputs: tuple, gather: Gather | None, gap: float, rng):
    """Initial state ``(V, S, B, ids)`` of the valid roots (:mod:`.march_kernels` layout;
    draws the per-strand noise from ``rng``)."""
    length, comb, lift, fringe, h, valid = inputs
    r = len(length)
    grav = np.maximum(p.gravity * (1.0 + 0.12 * p.noise * rng.standard_normal(r)), 0.0)
    stiff = p.stiffness_mm * np.exp(0.1 * p.noise * rng.standard_normal(r))
    shell_max = 1.0 + p.volume_mm * sc.layer * (0.75 + 0.5 * rng.random(r))
    ramp = 3.0 * p.volume_mm * sc.layer + 6.0
    hug = np.full(r, float(np.clip(p.hug, 0.0, 1.0)))
    gathered = np.zeros(r, dtype=bool)
    if gather is not None:
        gathered = gather.mask.copy()
        shell_max[gathered] = 1.0 + 2.5 * sc.layer[gathered]
        hug[gathered] = 1.0
    a = np.flatnonzero(valid)
    v = np.zeros((a.size, 6, 3), dtype=np.float32)
    v[:, mk.POS], v[:, mk.NRM], v[:, mk.COMB] = sc.pos[a], sc.nrm[a], comb[a]
    if gather is not None:
        v[:, mk.TARGET] = gather.target[a]
        v[:, mk.AIM] = np.where(gather.use_via[a, None], gather.via[a], gather.target[a])
    s = np.zeros((a.size, mk.N_SCALARS), dtype=np.float32)
    for col, values in ((mk.LIFT, lift), (mk.GRAV, grav), (mk.STIFF, stiff),
                        (mk.SHELL_MAX, shell_max), (mk.RAMP, ramp), (mk.HUG, hug), (mk.H, h),
                        (mk.LENGTH, length)):
        s[:, col] = values[a]
    s[:, mk.NEXT] = gap
    if gather is not None:
        s[:, mk.TAIL_LEN] = gather.tail_len[a]
    b = np.zeros((a.size, 4), dtype=bool)
    b[:, mk.FRINGE], b[:, mk.GATHERED] = fringe[a], gathered[a]
    return v, s, b, a


def _grids(head, body) -> tuple:
    """The head and body grid samplers as the kernels take them: (htab, btab, gp, gd)."""
    gp = np.zeros((2, 7), dtype=np.float32)
    gd = np.zeros((2, 3), dtype=np.int64)
    for w, sampler in ((mk.HEAD, head), (mk.BODY, body)):
        if not sampler.grid:
            raise ValueError("styles: the head SDF must be a grid (origin, spacing, values)")
        gp[w] = (*sampler.origin32, *sampler.upper32, np.float32(1.0 / sampler.h))
        gd[w] = sampler.shape
    return head.flat, body.flat, gp, gd


def _gather_fields(gather: Gather | None) -> tuple:
    """A gather as the kernels take it: (table, tail of each root, offset of each root)."""
    if gather is None:
        return np.zeros((2, 10)), np.zeros(1, dtype=np.int64), np.zeros((1, 2))
    return gather.table, gather.tie.astype(np.int64), gather.offset.astype(np.float64)


def _constants(p: StyleParams, plan: _Plan, gather: Gather | None) -> tuple:
    """(cf float32, ci int64, flow (3,) float32) of one march (:mod:`.march_kernels`)."""
    cf = np.zeros(mk.N_FLOATS, dtype=np.float64)
    cf[[mk.FLOW_W, mk.COMB_LEN, mk.HOLD, mk.CURL_ENV, mk.GAP]] = (
        plan.flow_w, plan.comb_len, plan.hold, plan.curl_env, plan.gap)
    if p.curl_start_mm != 0.0:
        cf[mk.CURL_INV] = 1.0 / p.curl_start_mm
    ci = np.zeros(mk.N_INTS, dtype=np.int64)
    ci[[mk.KMAX, mk.HAS_ENV, mk.CURL_STEP]] = plan.kmax, plan.curl_env > 0, p.curl_start_mm == 0.0
    if plan.hem_top is not None:
        ci[mk.HAS_HEM] = 1
        cf[[mk.HEM_TOP, mk.HEM_Y, mk.HEM_TILT, mk.HEM_FRONT, mk.HEM_V]] = (
            plan.hem_top, p.hem_y_mm, p.hem_tilt, p.hem_front_mm, p.hem_v_mm)
    ci[mk.FRINGE_KIND] = mk.FRINGE_KINDS[p.fringe]
    cf[mk.FR_A], cf[mk.FR_B] = fringe_cut_line(p)
    if gather is not None:
        k = gather.centre.shape[1]
        ci[mk.TAIL_K], cf[mk.KCLIP] = k, k - 1.001
    return cf.astype(np.float32), ci, plan.flow_vec


def _store(pos: np.ndarray, plan: _Plan) -> tuple[np.ndarray, np.ndarray]:
    """(points (R, cols, 3) float32 with each root in column 0, count (R,) int64 of 1)."""
    cols = int(np.ceil(plan.kmax * STEP_MM / plan.gap)) + 4
    points = np.empty((len(pos), cols, 3), dtype=np.float32)
    points[:, 0] = pos
    return points, np.ones(len(pos), dtype=np.int64)


def march(p: StyleParams, sc: Scalp, length, comb, lift, fringe, gather, sampler, rng, keep):
    """Grow every strand from its root.

    ``keep`` is the number of vertices per strand needed downstream: a vertex is stored
    every ``gap`` mm of growth (and each strand's last point), about 1.5 * keep vertices at
    most.

    Returns (points (P, 3) float32 CSR, counts (R,) int64, grown (R,) bool, arc length (mm)
    at which each gathered strand reached its tie (R,), 0 for loose strands).
    """
    valid = length > 0
    if gather is not None:
        valid = valid | gather.mask
    h = _step_sizes(length, gather)
    plan = _plan(p, length, valid, h, gather, keep)
    points, count = _store(sc.pos, plan)
    tie_arc = np.zeros(len(length))  # arc length at which a gathered strand reached its tie
    v, s, b, ids = _start(p, sc, (length, comb, lift, fringe, h, valid), gather, plan.gap, rng)
    s[:, mk.D], v[:, mk.G] = sampler(v[:, mk.POS].copy())
    mk.grow(v, s, b, ids, _constants(p, plan, gather), _grids(sampler, body_sampler()),
            _gather_fields(gather), (points, count, tie_arc), np.arange(len(ids)))
    if count.max() > points.shape[1]:
        raise IndexError("march: more stored vertices than planned")
    counts = np.where(valid, count, 1)
    mask = np.arange(points.shape[1])[None, :] < counts[:, None]
    return points[mask], counts, valid, tie_arc
