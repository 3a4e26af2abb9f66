"""Compiled growth loop of :mod:`.march`: every step of every strand, in float32.

The loop was vectorised numpy over the growing strands (~500 steps of ~100 small array
operations each, most of the time spent in per-call overhead and temporaries); here each
strand takes its step as a chain of scalar operations that round exactly as that numpy code
did (float32 throughout, numpy's float32 ``exp`` from :mod:`._exact`, the same operation
order), so the grown strands are bit for bit those of the vectorised version.

State layout (A growing strands, row j of each):

* ``V (A, 6, 3)`` float32 vectors: point, root normal, root comb, head gradient at the point
  (as of its last check), tie target, current aim (the last two for gathers only).
* ``S (A, 15)`` float32 scalars: see the ``D`` ... ``TAIL_LEN`` column numbers.
* ``B (A, 4)`` bool: fringe root, gathered, following its tail, finished.

Constants: ``cf`` float32 (``FLOW_W`` ... ``KCLIP``), ``ci`` int64 (``KMAX`` ...
``TAIL_K``), ``fv (3,)`` float32 unit flow.

Grids (the head's, number ``HEAD``, and the body's, ``BODY``): ``htab``, ``btab (N, 4)``
float32 value and gradient per node of each, ``gp (2, 7)`` float32 lower corner (mm), upper
corner (mm) and 1 / spacing of each, ``gd (2, 3)`` int64 dims of each. A gather: ``gtab
(T*K, 10)`` float64 rows [centre, u, v, spread] of its tails, ``gtie (R,)`` int64 tail of
each root, ``goff (R, 2)`` float64 offset (mm) of each root in its tail's frame.

Numba counts references to the arrays a compiled function takes whenever that function
branches (an atomic increment and decrement per array and call), which costs more than the
arithmetic. So the functions called per strand and step that take arrays are few or
branch-free (``select``, ``min``, ``max``); the branching logic lives in functions of
scalars.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._exact import exp32, select, smoothstep32
from .collide import BODY_MARGIN, BODY_TOP_Y, FACE_AXES, FACE_C, FACE_Z0

_F = np.float32
_ZERO, _ONE, _TWO, _THREE, _FOUR = _F(0.0), _F(1.0), _F(2.0), _F(3.0), _F(4.0)

# V rows
POS, NRM, COMB, G, TARGET, AIM = 0, 1, 2, 3, 4, 5
# S columns
(D, LIFT, GRAV, STIFF, SHELL_MAX, RAMP, HUG, H, LENGTH, ARC, NEXT, TTAIL, FREE,
 BFREE, TAIL_LEN) = range(15)
N_SCALARS = 15
# B columns
FRINGE, GATHERED, PHASE, FIN = 0, 1, 2, 3
# cf entries
(FLOW_W, COMB_LEN, HOLD, CURL_ENV, CURL_INV, GAP, HEM_TOP, HEM_Y, HEM_TILT,
 HEM_FRONT, HEM_V, FR_A, FR_B, KCLIP) = range(14)
N_FLOATS = 14
HEAD, BODY = 0, 1
# ci entries
KMAX, HAS_ENV, CURL_STEP, HAS_HEM, FRINGE_KIND, TAIL_K = range(6)
N_INTS = 6
FRINGE_KINDS = {"none": 0, "straight": 1, "side_swept": 2, "curtain": 3}

_INV_035 = _F(1.0 / 0.35)
_INV_CLOSE = _F(1.0 / (10.0 - 30.0))
_INV_STUCK = _F(1.0 / (320.0 - 250.0))
_INV_FRONT = _F(1.0 / (50.0 - -30.0))
_INV_BACK = _F(1.0 / (-90.0 - -20.0))
_BODY_TOP_Y = _F(BODY_TOP_Y)
_BODY_MARGIN = _F(BODY_MARGIN)
_FACE_Z0 = _F(FACE_Z0)
_FACE_Y0 = _F(FACE_C[1])
_FACE_A, _FACE_B = FACE_AXES[0] + 2.0, FACE_AXES[1] + 2.0  # collide.face_push's margin 2 mm


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _dot(a0, a1, a2, b0, b1, b2):  # pragma: no cover
    """float32 dot product in np.einsum's order."""
    return a0 * b0 + a1 * b1 + a2 * b2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _axis(u, hi):  # pragma: no cover
    """(lower node, fraction, inside) of voxel coordinate ``u`` on an axis of ``hi + 1``
    nodes (``grid.cell_of_columns``)."""
    uc = min(max(u, _ZERO), hi)
    fl = min(_F(np.int64(uc)), max(hi - _ONE, _ZERO))
    return np.int64(fl), uc - fl, uc == u


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _lerp(a, b, f):  # pragma: no cover
    return (b - a) * f + a


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _blend(table, b, sx, sy, sz, f0, f1, f2, ch):  # pragma: no cover
    """Separable trilinear lerps (z, then y, then x) of channel ``ch`` of the cell with lower
    corner ``b`` and axis strides ``sx, sy, sz`` (``grid.lerp_corners_into``)."""
    z00 = _lerp(table[b, ch], table[b + sz, ch], f2)
    z01 = _lerp(table[b + sy, ch], table[b + sy + sz, ch], f2)
    z10 = _lerp(table[b + sx, ch], table[b + sx + sz, ch], f2)
    z11 = _lerp(table[b + sx + sy, ch], table[b + sx + sy + sz, ch], f2)
    return _lerp(_lerp(z00, z01, f1), _lerp(z10, z11, f1), f0)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _trilinear4(table, gd, w, u0, u1, u2):  # pragma: no cover
    """The 4 channels of grid ``w`` blended at voxel coordinates, 0 outside the grid
    (``grid.trilinear_index``)."""
    n0, n1, n2 = gd[w, 0], gd[w, 1], gd[w, 2]
    i0, f0, in0 = _axis(u0, _F(n0 - 1))
    i1, f1, in1 = _axis(u1, _F(n1 - 1))
    i2, f2, in2 = _axis(u2, _F(n2 - 1))
    inside = in0 & in1 & in2
    sx, sy, sz = n1 * n2 * (n0 > 1), n2 * (n1 > 1), np.int64(n2 > 1)
    b = (i0 * n1 + i1) * n2 + i2
    return (select(inside, _blend(table, b, sx, sy, sz, f0, f1, f2, 0), _ZERO),
            select(inside, _blend(table, b, sx, sy, sz, f0, f1, f2, 1), _ZERO),
            select(inside, _blend(table, b, sx, sy, sz, f0, f1, f2, 2), _ZERO),
            select(inside, _blend(table, b, sx, sy, sz, f0, f1, f2, 3), _ZERO))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def sample_raw(table, gp, gd, w, p0, p1, p2):  # pragma: no cover
    """(q0, q1, q2, d, g0, g1, g2): the float32 point clamped to the box of grid ``w``, the
    trilinear value and gradient there (``SdfSampler(..., raw=True)`` plus the clamped
    point)."""
    q0 = min(max(p0, gp[w, 0]), gp[w, 3])
    q1 = min(max(p1, gp[w, 1]), gp[w, 4])
    q2 = min(max(p2, gp[w, 2]), gp[w, 5])
    inv = gp[w, 6]
    d, g0, g1, g2 = _trilinear4(table, gd, w, (q0 - gp[w, 0]) * inv, (q1 - gp[w, 1]) * inv,
                                (q2 - gp[w, 2]) * inv)
    return q0, q1, q2, d, g0, g1, g2


@njit(cache=True, nogil=True, error_model="numpy")
def _unit_far(p0, p1, p2, q0, q1, q2, d, g0, g1, g2):  # pragma: no cover
    """(d, unit gradient) from a raw sample at the clamped point q of p: the gradient
    normalised (+y if ~0), and outside the box the distance to it added."""
    n = math.sqrt(_dot(g0, g1, g2, g0, g1, g2))
    if n < _F(1e-9):
        g0, g1, g2 = _ZERO, _ONE, _ZERO
    else:
        n = max(n, _F(1e-12))
        g0, g1, g2 = g0 / n, g1 / n, g2 / n
    o0, o1, o2 = p0 - q0, p1 - q1, p2 - q2
    dist = math.sqrt(_dot(o0, o1, o2, o0, o1, o2))
    if dist > _ZERO:
        d = max(d, _ZERO) + dist
        m = max(d - dist, _ZERO)
        v0, v1, v2 = o0 + m * g0, o1 + m * g1, o2 + m * g2
        n = max(math.sqrt(_dot(v0, v1, v2, v0, v1, v2)), _F(1e-12))
        g0, g1, g2 = v0 / n, v1 / n, v2 / n
    return d, g0, g1, g2


@njit(cache=True, nogil=True, error_model="numpy")
def _face_push(x, y, z):  # pragma: no cover
    """(x, y) of a float32 point moved out of the face keep-out superellipse to its edge
    (``collide.face_push`` with its 2 mm margin)."""
    if not (z > _FACE_Z0 and abs(x) < _F(_FACE_A) and y < _F(50.0)):
        return x, y
    xs = x / _F(_FACE_A)
    ys = (y - _FACE_Y0) / _F(_FACE_B)
    s = math.pow(math.pow(xs, _FOUR) + math.pow(ys, _FOUR), _F(0.25))
    if not s < _ONE:
        return x, y
    xd = np.float64(xs)
    if abs(xs) < _F(1e-6):
        xd = 1e-3 if x >= _ZERO else -1e-3
    scale = _ONE / max(s, _F(1e-6))
    return _F(xd * np.float64(scale) * _FACE_A), _FACE_Y0 + ys * scale * _F(_FACE_B)


@njit(cache=True, nogil=True, error_model="numpy")
def _step_length(arc, free, h, n_act, few):  # pragma: no cover
    """This step's length (mm): 2 or 4 mm away from the head (``march._step_lengths``)."""
    m = _ONE
    if free > _F(6.0) and arc > _F(80.0):
        m = _FOUR
    elif free > _ONE and arc > _F(20.0):
        m = _TWO
    hh = h * m
    if n_act < few and arc > _F(40.0):
        hh = max(hh, _TWO)
    return hh


@njit(cache=True, nogil=True, error_model="numpy")
def _shell(arc, shell_max, ramp, env, inv, has_env, step):  # pragma: no cover
    """Clearance the strand keeps from the head at its arc length (``march._shell``);
    ``env`` its curl envelope, ramped in with ``inv = 1 / curl_start_mm`` (a step if
    ``step``)."""
    shell = _ONE + (shell_max - _ONE) * min(_ONE, arc / ramp)
    if has_env:
        if step:  # curl_start_mm == 0: smoothstep(0, 0, arc) is a step
            r = _ONE if arc >= _ZERO else _ZERO
        else:
            r = smoothstep32(_ZERO, inv, arc)
        shell = shell + env * r
    return shell


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _direction(V, S, j, shell, cf, fv):  # pragma: no cover
    """Unnormalised step direction of a loose strand (``march._direction``)."""
    arc = S[j, ARC]
    g0, g1, g2 = V[j, G, 0], V[j, G, 1], V[j, G, 2]
    c0, c1, c2 = V[j, COMB, 0], V[j, COMB, 1], V[j, COMB, 2]
    near = exp32(-max(S[j, D] - shell, _ZERO) / _F(6.0))
    keep = exp32(-arc / cf[COMB_LEN])
    k = near * _dot(c0, c1, c2, g0, g1, g2)
    d0, d1, d2 = (c0 - k * g0) * keep, (c1 - k * g1) * keep, (c2 - k * g2) * keep
    k = near * _dot(g0, g1, g2, fv[0], fv[1], fv[2])
    w = cf[FLOW_W] * (near + cf[HOLD] * (_ONE - near)) * (_ONE - keep)
    d0, d1, d2 = d0 + w * (fv[0] - k * g0), d1 + w * (fv[1] - k * g1), d2 + w * (fv[2] - k * g2)
    e = _THREE * exp32(-arc / S[j, LIFT])
    d0, d1, d2 = d0 + V[j, NRM, 0] * e, d1 + V[j, NRM, 1] * e, d2 + V[j, NRM, 2] * e
    r = arc / S[j, STIFF]
    grav = S[j, GRAV] * (r * r)
    fr = S[j, HUG] * near * smoothstep32(_ZERO, _INV_035, g1)
    d1 = d1 - grav * (_ONE - fr)
    k = grav * fr * g1
    return d0 - k * g0, d1 - k * g1, d2 - k * g2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _gather_direction(V, S, j):  # pragma: no cover
    """Direction of a strand steered over the scalp to its aim (``gathers``)."""
    arc = S[j, ARC]
    g0, g1, g2 = V[j, G, 0], V[j, G, 1], V[j, G, 2]
    t0, t1, t2 = (V[j, AIM, 0] - V[j, POS, 0], V[j, AIM, 1] - V[j, POS, 1],
                  V[j, AIM, 2] - V[j, POS, 2])
    dist = math.sqrt(_dot(t0, t1, t2, t0, t1, t2))
    m = max(dist, _F(1e-9))
    u0, u1, u2 = t0 / m, t1 / m, t2 / m
    k = _dot(u0, u1, u2, g0, g1, g2)
    v0, v1, v2 = u0 - k * g0, u1 - k * g1, u2 - k * g2
    n = math.sqrt(_dot(v0, v1, v2, v0, v1, v2))
    flat, n = n < _F(1e-9), max(n, _F(1e-12))
    v0, v1, v2 = select(flat, u0, v0 / n), select(flat, u1, v1 / n), select(flat, u2, v2 / n)
    close = smoothstep32(_F(30.0), _INV_CLOSE, dist)
    lift = _TWO * exp32(-arc / _TWO)
    stuck = smoothstep32(_F(250.0), _INV_STUCK, arc)
    a, s = _ONE - close, _ONE - stuck
    w = _F(0.3)
    a0 = a * (v0 - w * g0) + close * u0
    a1 = a * (v1 - w * g1) + close * u1
    a2 = a * (v2 - w * g2) + close * u2
    w = _F(0.8)
    return (s * a0 + stuck * (u0 + w * g0) + lift * g0,
            s * a1 + stuck * (u1 + w * g1) + lift * g1,
            s * a2 + stuck * (u2 + w * g2) + lift * g2)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _row_lerp(gtab, row, w, m):  # pragma: no cover
    return gtab[row, m] + w * (gtab[row + 1, m] - gtab[row, m])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _tail_point(gtab, gtie, goff, root, t, k, kclip):  # pragma: no cover
    """Point (float32 x3) of root ``root``'s strand at arc length ``t`` along its bundle
    (``gathers``: the tail's centreline plus the root's offset in its frame, scaled by the
    spread; float64 arithmetic)."""
    f = min(max(t, _ZERO), kclip)
    i0 = np.int64(f)
    row = gtie[root] * k + i0
    w = np.float64(f) - np.float64(i0)
    spread = _row_lerp(gtab, row, w, 9)
    o0, o1 = goff[root, 0] * spread, goff[root, 1] * spread
    return (_F(_row_lerp(gtab, row, w, 0) + o0 * _row_lerp(gtab, row, w, 3)
               + o1 * _row_lerp(gtab, row, w, 6)),
            _F(_row_lerp(gtab, row, w, 1) + o0 * _row_lerp(gtab, row, w, 4)
               + o1 * _row_lerp(gtab, row, w, 7)),
            _F(_row_lerp(gtab, row, w, 2) + o0 * _row_lerp(gtab, row, w, 5)
               + o1 * _row_lerp(gtab, row, w, 8)))


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _along(V, j, hh, d0, d1, d2):  # pragma: no cover
    """The strand's point moved ``hh`` mm along direction d."""
    s = hh / max(math.sqrt(_dot(d0, d1, d2, d0, d1, d2)), _F(1e-12))
    return V[j, POS, 0] + s * d0, V[j, POS, 1] + s * d1, V[j, POS, 2] + s * d2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _collide_head(V, S, j, n0, n1, n2, shell, htab, gp, gd, cf):  # pragma: no cover
    """The point pushed out of the head to the shell; the strand's head distance, gradient
    and free distance updated."""
    q0, q1, q2, d, g0, g1, g2 = sample_raw(htab, gp, gd, HEAD, n0, n1, n2)
    d, g0, g1, g2 = _unit_far(n0, n1, n2, q0, q1, q2, d, g0, g1, g2)
    push, k = d < shell, shell - d
    n0, n1, n2 = (select(push, n0 + k * g0, n0), select(push, n1 + k * g1, n1),
                  select(push, n2 + k * g2, n2))
    d = select(push, shell, d)
    S[j, D] = d
    V[j, G, 0], V[j, G, 1], V[j, G, 2] = g0, g1, g2
    S[j, FREE] = d - S[j, SHELL_MAX] - cf[CURL_ENV] - _F(0.5)
    return n0, n1, n2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _collide_body(S, j, n0, n1, n2, shell, btab, gp, gd, cf):  # pragma: no cover
    """The point pushed out of the body grid by the shell plus a margin; the strand's free
    distance to the body updated."""
    _, _, _, d, g0, g1, g2 = sample_raw(btab, gp, gd, BODY, n0, n1, n2)
    sh = shell + _BODY_MARGIN
    push = d < sh
    k = (sh - d) / max(_dot(g0, g1, g2, g0, g1, g2), _F(0.2))
    n0, n1, n2 = (select(push, n0 + k * g0, n0), select(push, n1 + k * g1, n1),
                  select(push, n2 + k * g2, n2))
    S[j, BFREE] = d - S[j, SHELL_MAX] - cf[CURL_ENV] - _BODY_MARGIN - _F(0.5)
    return n0, n1, n2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _near(a0, a1, a2, b0, b1, b2, r2):  # pragma: no cover
    """Whether points a and b are closer than sqrt(r2)."""
    t0, t1, t2 = b0 - a0, b1 - a1, b2 - a2
    return _dot(t0, t1, t2, t0, t1, t2) < r2


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _capture(V, S, j, live, root, tie_arc):  # pragma: no cover
    """A gathered strand near its aim turns to the target; at the target it is tied (only
    if ``live``: gathered and not yet tied). Returns (tied now, lost: never reached its tie)."""
    p0, p1, p2 = V[j, POS, 0], V[j, POS, 1], V[j, POS, 2]
    t0, t1, t2 = V[j, TARGET, 0], V[j, TARGET, 1], V[j, TARGET, 2]
    passed = live & _near(p0, p1, p2, V[j, AIM, 0], V[j, AIM, 1], V[j, AIM, 2], _F(144.0))
    V[j, AIM, 0] = select(passed, t0, V[j, AIM, 0])
    V[j, AIM, 1] = select(passed, t1, V[j, AIM, 1])
    V[j, AIM, 2] = select(passed, t2, V[j, AIM, 2])
    cap = live & _near(p0, p1, p2, t0, t1, t2, _F(2.25))
    V[j, POS, 0], V[j, POS, 1], V[j, POS, 2] = (select(cap, t0, p0), select(cap, t1, p1),
                                                select(cap, t2, p2))
    tie_arc[root] = select(cap, np.float64(S[j, ARC]), tie_arc[root])
    return cap, live & (S[j, ARC] > _F(598.0))


@njit(cache=True, nogil=True, error_model="numpy")
def _hem_cut(x, y, z, hem_y, tilt, front_mm, v_mm):  # pragma: no cover
    """Whether a point is below the hem (``cuts``: hem_y + tilt x - front - v-shape)."""
    front = smoothstep32(_F(-30.0), _INV_FRONT, z)
    t = x / _F(70.0)
    back = smoothstep32(_F(-20.0), _INV_BACK, z) * exp32(-(t * t))
    return y < hem_y + tilt * x - front_mm * front - v_mm * back


@njit(cache=True, nogil=True, error_model="numpy")
def _fringe_cut(x, y, kind, a, b):  # pragma: no cover
    """Whether a point is below the fringe's cut line (``fringes.fringe_cut_line``)."""
    if kind == 1:  # straight
        cut = a + _ZERO * x + b * (x * x)
    elif kind == 2:  # side-swept
        cut = a - b * x
    else:  # curtain
        cut = a - b * abs(x)
    return y < cut


@njit(cache=True, nogil=True, error_model="numpy")
def _cut(x, y, z, arc, phase, fringe, hem, hem_top, hem_y, tilt, front_mm, v_mm, kind, a,
         b):  # pragma: no cover
    """Whether a strand at (x, y, z) ends at the hem (``hem``: there is one) or the fringe
    cut (``kind``, ``a``, ``b``: ``fringes.fringe_cut_line``), both after >= 4 mm."""
    if arc < _FOUR:
        return False
    if hem and y < hem_top and not phase and _hem_cut(x, y, z, hem_y, tilt, front_mm, v_mm):
        return True
    in_face = z > _F(45.0) and abs(x) < _F(60.0)
    return kind != 0 and (in_face or fringe) and _fringe_cut(x, y, kind, a, b)


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _done(V, S, B, j, root, cf, ci, tie_arc):  # pragma: no cover
    """Whether the strand ends at this step (length, tail, hem or fringe cut); a gathered
    strand at its tie is tied (``B[j, PHASE]``)."""
    gathered = B[j, GATHERED]
    cap, lost = _capture(V, S, j, gathered & ~B[j, PHASE], root, tie_arc)
    B[j, PHASE] = B[j, PHASE] | cap
    arc = S[j, ARC]
    done = select(gathered, (B[j, PHASE] & (S[j, TTAIL] >= S[j, TAIL_LEN])) | lost,
                  arc >= S[j, LENGTH] - _F(1e-9))
    return done | _cut(V[j, POS, 0], V[j, POS, 1], V[j, POS, 2], arc, B[j, PHASE],
                       B[j, FRINGE], ci[HAS_HEM] != 0, cf[HEM_TOP], cf[HEM_Y], cf[HEM_TILT],
                       cf[HEM_FRONT], cf[HEM_V], ci[FRINGE_KIND], cf[FR_A], cf[FR_B])


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def _store(points, count, root, p0, p1, p2):  # pragma: no cover
    """Append a point to root ``root``'s stored vertices (past the last column: counted, and
    :func:`grow`'s caller raises)."""
    c = count[root]
    i = min(c, points.shape[1] - 1)
    points[root, i, 0], points[root, i, 1], points[root, i, 2] = p0, p1, p2
    count[root] = c + 1


@njit(cache=True, nogil=True, error_model="numpy")
def _compact(active, n, B):  # pragma: no cover
    """Drop finished strands from ``active[:n]`` (order kept); returns the new count."""
    m = 0
    for a in range(n):
        if not B[active[a], FIN]:
            active[m] = active[a]
            m += 1
    return m


@njit(cache=True, nogil=True, error_model="numpy")
def _steps(V, S, B, ids, active, consts, grids, gather, out, kmax):  # pragma: no cover
    """The step loop of :func:`grow`; returns the strands still growing (``active[:n]``).
    Each step of a strand: its length and shell, the next point (along its bundle, toward
    its tie or along its direction), collisions with the head, the body and the face, its
    end, and a stored vertex when due. (One function: see the module docstring.)"""
    cf, ci, fv = consts
    htab, btab, gp, gd = grids
    gtab, gtie, goff = gather
    points, count, tie_arc = out
    n, nfin, k = ids.size, 0, 0
    few = 0.03 * n
    while n and k < kmax:
        k += 1
        for a in range(n):
            j = active[a]
            if B[j, FIN]:
                continue
            root = ids[j]
            hh = _step_length(S[j, ARC], S[j, FREE], S[j, H], n, few)
            shell = _shell(S[j, ARC], S[j, SHELL_MAX], S[j, RAMP],
                           select(B[j, GATHERED], _ZERO, cf[CURL_ENV]), cf[CURL_INV],
                           ci[HAS_ENV] != 0, ci[CURL_STEP] != 0)
            if B[j, PHASE]:
                hh = _FOUR
                S[j, TTAIL] = S[j, TTAIL] + hh
                n0, n1, n2 = _tail_point(gtab, gtie, goff, root, S[j, TTAIL], ci[TAIL_K],
                                         cf[KCLIP])
            elif B[j, GATHERED]:
                d0, d1, d2 = _gather_direction(V, S, j)
                n0, n1, n2 = _along(V, j, hh, d0, d1, d2)
            else:
                d0, d1, d2 = _direction(V, S, j, shell, cf, fv)
                n0, n1, n2 = _along(V, j, hh, d0, d1, d2)
            S[j, FREE], S[j, BFREE] = S[j, FREE] - hh, S[j, BFREE] - hh
            if S[j, FREE] <= _ZERO:
                n0, n1, n2 = _collide_head(V, S, j, n0, n1, n2, shell, htab, gp, gd, cf)
            if n1 < _BODY_TOP_Y and S[j, BFREE] <= _ZERO:
                n0, n1, n2 = _collide_body(S, j, n0, n1, n2, shell, btab, gp, gd, cf)
            n0, n1 = _face_push(n0, n1, n2)
            V[j, POS, 0], V[j, POS, 1], V[j, POS, 2] = n0, n1, n2
            S[j, ARC] = S[j, ARC] + hh
            done = _done(V, S, B, j, root, cf, ci, tie_arc)
            if S[j, ARC] >= S[j, NEXT] or done:
                _store(points, count, root, V[j, POS, 0], V[j, POS, 1], V[j, POS, 2])
                S[j, NEXT] = S[j, ARC] + cf[GAP]
            B[j, FIN] = done
            nfin += done
        if nfin and (nfin > 0.08 * n + 16 or nfin == n):
            n, nfin = _compact(active, n, B), 0
    return n


@njit(cache=True, nogil=True, error_model="numpy")
def grow(V, S, B, ids, consts, grids, gather, out, order):  # pragma: no cover
    """Grow every strand to its end or the step limit (``march.march``), in place.

    ``V, S, B`` the state (module docstring), ``ids (A,)`` int64 root of each strand,
    ``consts = (cf, ci, fv)``, ``grids = (htab, btab, gp, gd)``, ``gather = (gtab, gtie,
    goff)``, ``out = (points (R, cols, 3) float32, count (R,) int64, tie_arc (R,) float64)``:
    each stored vertex is appended to its root's row (a count above ``cols`` means the row
    overflowed); tie_arc gets the arc length (mm) at which a gathered strand reached its tie.
    ``order (A,)`` int64: the order the strands are stepped in (any order gives the same
    result; nearby strands one after another share cache lines).

    Finished strands stay counted (as the vectorised loop carried them along) until more
    than 8 % + 16 of the strands have finished; the last 3 % take at least 2 mm steps.
    """
    active = order.copy()
    n = _steps(V, S, B, ids, active, consts, grids, gather, out, consts[1][KMAX])
    for a in range(n):  # strands still growing at the step limit end where they are
        j = active[a]
        if not B[j, FIN]:
            _store(out[0], out[1], ids[j], V[j, POS, 0], V[j, POS, 1], V[j, POS, 2])


@njit(cache=True, nogil=True, error_model="numpy")
def _dot64(a0, a1, a2, b0, b1, b2):  # pragma: no cover
    """float64 dot product in np.einsum's order for float64: (x0 y0 + x2 y2) + x1 y1."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@njit(cache=True, nogil=True, error_model="numpy")
def _unit64(v0, v1, v2, fallback):  # pragma: no cover
    """``_common.normalise`` of a float64 vector (+y below 1e-9 if ``fallback``)."""
    n = math.sqrt(_dot64(v0, v1, v2, v0, v1, v2))
    if fallback and n < 1e-9:
        return 0.0, 1.0, 0.0
    n = max(n, 1e-12)
    return v0 / n, v1 / n, v2 / n


@njit(cache=True, nogil=True, error_model="numpy")
def sample64(table, box, dims, p0, p1, p2):  # pragma: no cover
    """(d, unit gradient) of a float32 ``table`` grid at a float64 point
    (``SdfSampler.__call__`` in float64): ``box (7,)`` float64 lower corner, upper corner and
    1 / spacing, ``dims (3,)`` int64."""
    q0 = min(max(p0, box[0]), box[3])
    q1 = min(max(p1, box[1]), box[4])
    q2 = min(max(p2, box[2]), box[5])
    u0, u1, u2 = (q0 - box[0]) * box[6], (q1 - box[1]) * box[6], (q2 - box[2]) * box[6]
    i0, f0, in0 = _axis64(u0, np.float64(dims[0] - 1))
    i1, f1, in1 = _axis64(u1, np.float64(dims[1] - 1))
    i2, f2, in2 = _axis64(u2, np.float64(dims[2] - 1))
    sx, sy, sz = dims[1] * dims[2] * (dims[0] > 1), dims[2] * (dims[1] > 1), np.int64(dims[2] > 1)
    b = (i0 * dims[1] + i1) * dims[2] + i2
    c = np.zeros(4)
    if in0 and in1 and in2:
        for ch in range(4):
            c[ch] = _blend(table, b, sx, sy, sz, _F(f0), _F(f1), _F(f2), ch)
    g0, g1, g2 = _unit64(c[1], c[2], c[3], True)
    o0, o1, o2 = p0 - q0, p1 - q1, p2 - q2
    dist = math.sqrt(_dot64(o0, o1, o2, o0, o1, o2))
    d = c[0]
    if dist > 0:
        d = max(d, 0.0) + dist
        m = max(d - dist, 0.0)
        g0, g1, g2 = _unit64(o0 + m * g0, o1 + m * g1, o2 + m * g2, False)
    return d, g0, g1, g2


@njit(cache=True, nogil=True, error_model="numpy")
def _axis64(u, hi):  # pragma: no cover
    """:func:`_axis` in float64."""
    uc = min(max(u, 0.0), hi)
    fl = min(np.floor(uc), max(hi - 1.0, 0.0))
    return np.int64(fl), uc - fl, uc == u


@njit(cache=True, nogil=True, error_model="numpy")
def falling_tail(t0, n0, gravity, clear, grids, out):  # pragma: no cover
    """Fill ``out (k, 3)`` float64 with the centreline (1 mm steps, mm) of a falling bundle
    from tie point ``t0 (3,)`` leaving along unit ``n0 (3,)`` under ``gravity``, kept
    ``clear`` mm out of the head and the body (``gathers.falling_tail``). ``grids = (htab,
    hbox, hdims, btab, bbox, bdims)`` (:func:`sample64`)."""
    htab, hbox, hdims, btab, bbox, bdims = grids
    p0, p1, p2 = t0[0], t0[1], t0[2]
    out[0, 0], out[0, 1], out[0, 2] = p0, p1, p2
    side = -0.15 if n0[2] < 0.5 else -0.0
    for i in range(1, out.shape[0]):
        arc = float(i)
        e = 3.0 * math.exp(-arc / 18.0)
        s = gravity * ((arc / 35.0) * (arc / 35.0))
        v0, v1, v2 = _unit64(e * n0[0] + s * 0.0 + 0.0, e * n0[1] + s * -1.0 + 0.0,
                             e * n0[2] + s * 0.0 + side, False)
        p0, p1, p2 = p0 + v0 * 1.0, p1 + v1 * 1.0, p2 + v2 * 1.0
        d, g0, g1, g2 = sample64(htab, hbox, hdims, p0, p1, p2)
        if d < clear:
            p0, p1, p2 = p0 + (clear - d) * g0, p1 + (clear - d) * g1, p2 + (clear - d) * g2
        d, g0, g1, g2 = sample64(btab, bbox, bdims, p0, p1, p2)
        if d < clear:
            p0, p1, p2 = p0 + (clear - d) * g0, p1 + (clear - d) * g1, p2 + (clear - d) * g2
        out[i, 0], out[i, 1], out[i, 2] = p0, p1, p2
