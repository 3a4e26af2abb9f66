"""The growth core: every strand marches from its root at once, vectorised over roots.

Each step goes along the comb / flow / lift / gravity direction (or toward its tie for a
gathered strand, or along its bundle once tied), is pushed out of the head, the body and the
face keep-out zone, and ends the strand at its target length, the hem or the fringe cut.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ._common import MIN_STEPS, STEP_MM, dot, smoothstep
from .collide import BODY_MARGIN, BODY_TOP_Y, FACE_Z0, body_sampler, face_push
from .comb import flow_vector
from .cuts import hem_height
from .fringes import fringe_cut
from .gathers import Gather, gather_direction, tail_point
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


@dataclass
class _Strands:
    """Per-strand state of the growing strands (float32), compacted as strands finish."""

    ids: np.ndarray  # (A,) int64 root index
    pos: np.ndarray  # (A, 3) current point
    nrm: np.ndarray  # (A, 3) root normal
    comb: np.ndarray  # (A, 3) root comb direction
    lift: np.ndarray  # (A,) lift length scale
    grav: np.ndarray  # (A,) gravity
    stiff: np.ndarray  # (A,) stiffness length
    shell_max: np.ndarray  # (A,) final shell above the head
    ramp: np.ndarray  # (A,) arc length over which the shell grows to shell_max
    hug: np.ndarray  # (A,) friction on the upper head
    h: np.ndarray  # (A,) base step
    length: np.ndarray  # (A,) target length
    fringe: np.ndarray  # (A,) bool, a fringe root
    gathered: np.ndarray  # (A,) bool, goes to a tie
    arc: np.ndarray  # (A,) arc length grown
    next_store: np.ndarray  # (A,) arc length of the next stored vertex
    fin: np.ndarray  # (A,) bool, finished, awaiting compaction
    phase: np.ndarray  # (A,) bool, following its gather's tail
    t_tail: np.ndarray  # (A,) arc length along the tail
    # Distance a strand can travel before it may come within its shell of the head (free) or
    # the body (bfree); both fields are 1-Lipschitz, so the checks wait until it is spent.
    free: np.ndarray
    bfree: np.ndarray
    target: np.ndarray | None  # (A, 3) point in the tie (gathers only)
    aim: np.ndarray | None  # (A, 3) current aim: the ear detour, then the target
    tail_len: np.ndarray | None  # (A,) tail length
    d: np.ndarray | None = None  # (A,) head distance at pos (as of its last check)
    g: np.ndarray | None = None  # (A, 3) head gradient there

    def compact(self, keep: np.ndarray) -> _Strands:
        """The strands where ``keep (A,)`` is True."""
        return _Strands(**{
            f.name: None if getattr(self, f.name) is None else getattr(self, f.name)[keep]
            for f in fields(self)
        })


def _f32(v: np.ndarray) -> np.ndarray:
    return v.astype(np.float32) if v.dtype == np.float64 else v


def _start(p: StyleParams, sc: Scalp, inputs: tuple, gather: Gather | None, gap: float, rng):
    """Initial :class:`_Strands` of the valid roots (draws the per-strand noise from ``rng``)."""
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
    n = len(a)
    target = aim = tail_len = None
    if gather is not None:
        target = _f32(gather.target[a])
        aim = _f32(np.where(gather.use_via[a, None], gather.via[a], gather.target[a]))
        tail_len = _f32(gather.tail_len[a])
    zeros = _f32(np.zeros(n))
    return _Strands(
        ids=a, pos=_f32(sc.pos[a].copy()), nrm=_f32(sc.nrm[a]), comb=_f32(comb[a]),
        lift=_f32(lift[a]), grav=_f32(grav[a]), stiff=_f32(stiff[a]),
        shell_max=_f32(shell_max[a]), ramp=_f32(ramp[a]), hug=_f32(hug[a]), h=_f32(h[a]),
        length=_f32(length[a]), fringe=fringe[a], gathered=gathered[a], arc=zeros.copy(),
        next_store=_f32(np.full(n, gap)), fin=np.zeros(n, dtype=bool),
        phase=np.zeros(n, dtype=bool), t_tail=zeros.copy(), free=zeros.copy(),
        bfree=zeros.copy(), target=target, aim=aim, tail_len=tail_len,
    )


class _Store:
    """Stored vertices of every strand: (R, cols, 3) float32 rows and a count per root."""

    def __init__(self, pos: np.ndarray, plan: _Plan) -> None:
        cols = int(np.ceil(plan.kmax * STEP_MM / plan.gap)) + 4
        self.points = np.empty((len(pos), cols, 3), dtype=np.float32)
        self.points[:, 0] = pos
        self.count = np.ones(len(pos), dtype=np.int64)

    def add(self, ids: np.ndarray, pos: np.ndarray) -> None:
        self.points[ids, self.count[ids]] = pos
        self.count[ids] += 1

    def ragged(self, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(points (P, 3) float32 CSR, counts (R,) int64; 1 for invalid roots)."""
        counts = np.where(valid, self.count, 1)
        mask = np.arange(self.points.shape[1])[None, :] < counts[:, None]
        return self.points[mask], counts


def _step_lengths(st: _Strands, few: float) -> np.ndarray:
    """(A,) this step's length: 2 or 4 mm away from the head (all but the first few cm)."""
    arc, free = st.arc, st.free
    hh = st.h * np.where(
        (free > 6.0 * STEP_MM) & (arc > 80.0),
        np.float32(4.0),
        np.where((free > 1.0) & (arc > 20.0), np.float32(2.0), np.float32(1.0)),
    )
    if st.ids.size < few:  # the last few slow strands: cheaper to finish in 2 mm steps
        hh = np.where(arc > 40.0, np.maximum(hh, np.float32(2.0)), hh)
    return hh


def _shell(p: StyleParams, plan: _Plan, st: _Strands) -> np.ndarray:
    """(A,) clearance each strand keeps from the head at its arc length."""
    shell = 1.0 + (st.shell_max - 1.0) * np.minimum(1.0, st.arc / st.ramp)
    if plan.curl_env > 0:  # a curly strand's centreline stays a curl radius further out
        env = np.where(st.gathered, np.float32(0.0), np.float32(plan.curl_env))
        shell = shell + env * smoothstep(0.0, p.curl_start_mm, st.arc)
    return shell


def _direction(plan: _Plan, st: _Strands, shell: np.ndarray, gather) -> np.ndarray:
    """(A, 3) unnormalised step direction.

    On the head the comb follows the surface (projected on its tangent plane) and, where the
    scalp faces up and carries the hair, friction ("hug") holds back the sliding part of
    gravity; below the widest point the hair falls freely. A strand keeps its root comb for
    about comb_mm, then follows the global flow (both tangent to the head where it touches).
    """
    arc, d, g = st.arc, st.d, st.g
    near = np.exp(-np.maximum(d - shell, 0.0) / 6.0)
    keep_root = np.exp(-arc / plan.comb_len)
    dirn = st.comb - (near * dot(st.comb, g))[:, None] * g
    dirn *= keep_root[:, None]
    fg = plan.flow_vec[None, :] - (near * dot(g, plan.flow_vec))[:, None] * g
    dirn += (plan.flow_w * (near + plan.hold * (1.0 - near)) * (1.0 - keep_root))[:, None] * fg
    dirn += st.nrm * (3.0 * np.exp(-arc / st.lift))[:, None]
    grav_l = st.grav * (arc / st.stiff) ** 2
    fr = st.hug * near * smoothstep(0.0, 0.35, g[:, 1])
    dirn[:, 1] -= grav_l * (1.0 - fr)
    dirn -= (grav_l * fr * g[:, 1])[:, None] * g
    if gather is not None:
        gi = np.flatnonzero(st.gathered & ~st.phase)
        if gi.size:
            dirn[gi] = gather_direction(st.pos[gi], g[gi], arc[gi], st.aim[gi])
    return dirn


def _advance(st: _Strands, hh: np.ndarray, dirn: np.ndarray, gather) -> np.ndarray:
    """(A, 3) next points; tied strands are placed on their bundle (``hh`` set to 4 mm)."""
    new = st.pos + (hh / np.maximum(np.sqrt(dot(dirn, dirn)), 1e-12))[:, None] * dirn
    if gather is not None:
        ti = np.flatnonzero(st.phase)
        if ti.size:
            # Tails are placed on their bundle curve, not integrated: long steps are exact.
            hh[ti] = 4.0 * STEP_MM
            st.t_tail[ti] += hh[ti]
            new[ti] = tail_point(gather, st.ids[ti], st.t_tail[ti])
    return new


def _collide_head(st: _Strands, new, shell, hh, sampler, plan: _Plan) -> None:
    """Push ``new`` out of the head to each strand's shell, where it may be that close."""
    st.free -= hh
    need = np.flatnonzero(st.free <= 0)
    if need.size:
        dn, gn = sampler(new[need])
        sh = shell[need]
        bad = dn < sh
        new[need[bad]] += (sh[bad] - dn[bad])[:, None] * gn[bad]
        dn[bad] = sh[bad]
        st.d[need], st.g[need] = dn, gn
        st.free[need] = dn - st.shell_max[need] - plan.curl_env - 0.5


def _collide_body(st: _Strands, new, shell, hh, body, plan: _Plan) -> None:
    """Push ``new`` out of the body (its 4 mm grid) by the shell plus a margin."""
    st.bfree -= hh
    low = np.flatnonzero((new[:, 1] < BODY_TOP_Y) & (st.bfree <= 0))
    if low.size:
        db, gb = body(new[low], raw=True)
        sh = shell[low] + BODY_MARGIN
        hit = np.flatnonzero(db < sh)
        gh = gb[hit]
        new[low[hit]] += ((sh[hit] - db[hit]) / np.maximum(dot(gh, gh), 0.2))[:, None] * gh
        st.bfree[low] = db - st.shell_max[low] - plan.curl_env - BODY_MARGIN - 0.5


def _capture(st: _Strands, tie_arc: np.ndarray) -> np.ndarray:
    """Gathered strands near their aim turn to the target; at the target they are tied.

    Returns the strands that never reached their tie (they end where they are).
    """
    pos, arc = st.pos, st.arc
    gi = np.flatnonzero(st.gathered & ~st.phase & ~st.fin)
    if gi.size == 0:
        return gi
    to_aim = st.aim[gi] - pos[gi]
    passed = gi[dot(to_aim, to_aim) < 12.0**2]
    st.aim[passed] = st.target[passed]
    miss = st.target[gi] - pos[gi]
    cap = gi[dot(miss, miss) < 1.5**2]
    pos[cap] = st.target[cap]
    st.phase[cap] = True
    tie_arc[st.ids[cap]] = arc[cap]
    return gi[arc[gi] > _PHASE0_MAX_MM - 2.0]


def _done(p: StyleParams, plan: _Plan, st: _Strands, gather, tie_arc) -> np.ndarray:
    """(A,) bool: strands that end at this step (length, tail, hem or fringe cut)."""
    pos, arc = st.pos, st.arc
    if gather is not None:
        lost = _capture(st, tie_arc)
        done = np.where(st.phase, st.t_tail >= st.tail_len, False)
        done[lost] = True
        loose = ~st.gathered
        done[loose] = arc[loose] >= st.length[loose] - 1e-9
    else:
        done = arc >= st.length - 1e-9
    if plan.hem_top is not None:
        low_y = np.flatnonzero(pos[:, 1] < plan.hem_top)
        if low_y.size:
            q = pos[low_y]
            done[low_y] |= (q[:, 1] < hem_height(p, q)) & (arc[low_y] >= 4.0) & ~st.phase[low_y]
    if p.fringe != "none":
        # The fringe is cut along a line across the face: any strand reaching it there
        # stops, and so do the fringe's own strands wherever they fall.
        in_face = (pos[:, 2] > FACE_Z0 + 15.0) & (np.abs(pos[:, 0]) < 60.0)
        fi = np.flatnonzero((in_face | st.fringe) & (arc >= 4.0))
        if fi.size:
            done[fi] |= pos[fi, 1] < fringe_cut(p, pos[fi])
    return done & ~st.fin


def _step(p, plan: _Plan, st: _Strands, gather, sampler, body, few) -> None:
    """Advance every growing strand by one step, with collisions (in place)."""
    hh = _step_lengths(st, few)
    shell = _shell(p, plan, st)
    new = _advance(st, hh, _direction(plan, st, shell, gather), gather)
    _collide_head(st, new, shell, hh, sampler, plan)
    _collide_body(st, new, shell, hh, body, plan)
    face_push(new)
    st.pos = new
    st.arc += hh


def _store_step(st: _Strands, store: _Store, done: np.ndarray, gap: float) -> _Strands:
    """Store due and final vertices; drop finished strands once compaction pays."""
    save = np.flatnonzero(((st.arc >= st.next_store) & ~st.fin) | done)
    if save.size:
        store.add(st.ids[save], st.pos[save])
        st.next_store[save] = st.arc[save] + gap
    # Finished strands ride along (unsaved) until enough of them make compaction pay.
    st.fin |= done
    nfin = int(np.count_nonzero(st.fin))
    if nfin and (nfin > 0.08 * len(st.fin) + 16 or nfin == len(st.fin)):
        return st.compact(~st.fin)
    return st


def march(p: StyleParams, sc: Scalp, length, comb, lift, fringe, gather, sampler, rng, keep):
    """Grow every strand from its root.

    ``keep`` is the number of vertices per strand needed downstream: every ``stride``-th
    step is stored (and each strand's last point), about 1.5 * keep vertices at most.

    Returns (points (P, 3) float32 CSR, counts (R,) int64, grown (R,) bool, arc length (mm)
    at which each gathered strand reached its tie (R,), 0 for loose strands).
    """
    valid = length > 0
    if gather is not None:
        valid = valid | gather.mask
    h = _step_sizes(length, gather)
    plan = _plan(p, length, valid, h, gather, keep)
    store = _Store(sc.pos, plan)
    tie_arc = np.zeros(len(length))  # arc length at which a gathered strand reached its tie
    st = _start(p, sc, (length, comb, lift, fringe, h, valid), gather, plan.gap, rng)
    st.d, st.g = sampler(st.pos)
    body = body_sampler()
    few = 0.03 * len(st.ids)
    k = 0
    while st.ids.size and k < plan.kmax:
        k += 1
        _step(p, plan, st, gather, sampler, body, few)
        st = _store_step(st, store, _done(p, plan, st, gather, tie_arc), plan.gap)
    ids = st.ids[~st.fin]
    if ids.size:  # strands still growing at the step limit end where they are
        store.add(ids, st.pos[~st.fin])
    flat, counts = store.ragged(valid)
    return flat, counts, valid, tie_arc
