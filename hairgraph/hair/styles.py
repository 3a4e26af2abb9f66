"""Procedural hairstyles: a groomer's parameters grown into strands on the standard roots.

The database source that replaces the paper's 343 artist hairstyles (HAIRSTYLES.md). A style is
a :class:`StyleParams` of readable numbers (lengths per scalp region in mm, parting, flow, lift,
gravity, curl, clumping, gathers, fringe); :func:`generate_style` grows one strand per root.

Frame H, millimetres: +y up, +z out of the face, +x toward the subject's left, x = 0 the
symmetry plane. "left"/"right" always mean the subject's left (+x) / right (-x).

Growth (HAIRSTYLES.md "Growing a strand"; all strands march together, vectorised over roots):
each step goes along normalise(lift(l) n + comb(l) + gravity(l) (0, -1, 0) + gather pull), with
l the arc length grown (mm), n the root normal, comb the root's comb direction (away from the
part, blended with the global flow and a crown whorl) fading after ``comb_mm`` into the global
flow, both kept tangent to the head where the strand touches it, and gravity growing as
(l / stiffness)^2, partly held by friction (``hug``) where the scalp carries the hair. Steps are
1 mm near the scalp (the first 20 mm and whenever a strand is within ~1 mm of its shell), 2 mm
once clear of the head, 4 mm when far from it (tails of gathers are placed on their bundle
curve). After each step the point is pushed out of the head (SDF grid, to a per-strand shell
that gives the top layers volume), the body (a 4 mm grid of :func:`body_sdf`) and a keep-out
zone in front of the face. Then curl (a helix in the parallel-transport frame), clumping, a
last collision pass (head grid and the analytic body, >= 0.5 mm clearance) and resampling to
``samples`` points uniform in arc length.
"""

from __future__ import annotations

import functools
import weakref
from dataclasses import asdict, dataclass, fields, replace

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from hairgraph.hair.head import SCALP_CENTER, body_sdf, scalp_coordinates
from hairgraph.hair.resample import resample_fixed, resample_ragged

__all__ = [
    "CATALOGUE",
    "FLOWS",
    "FRINGES",
    "GATHERS",
    "PARTINGS",
    "GeneratedStyle",
    "StyleParams",
    "generate_style",
    "region_weights",
    "style_names",
    "tie_points",
]

PARTINGS = ("none", "centre", "left", "right", "slick_back")
FLOWS = ("down", "back", "forward", "left", "right", "up")
FRINGES = ("none", "straight", "side_swept", "curtain")
GATHERS = (
    "none",
    "ponytail_high",
    "ponytail_low",
    "ponytail_side",
    "pigtails",
    "bun_top",
    "bun_low",
    "half_up",
)
SIDES = ("left", "right")
REGIONS = ("fringe", "top", "crown", "sides", "back", "nape")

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

# Keep-out zone in front of the face (front view superellipse, active for z > _FACE_Z0):
# hair slides around the eyes, nose and mouth instead of hanging over them.
_FACE_C = (0.0, -32.0)  # x, y centre, mm
_FACE_AXES = (50.0, 76.0)  # semi-axes, mm; top edge y = 44 (brows at ~37)
_FACE_Z0 = 30.0
_HEAD_RADIUS = 95.0  # mm, converts scalp angles to approximate scalp distances
_STEP_MM = 1.0
_MIN_STEPS = 12  # every strand takes at least this many steps (short hair gets finer steps)
_MIN_CLEARANCE = 0.5  # mm, every point but the root ends at least this far out of the head
_CLUMP_REACH_MM = 25.0  # clumping fades for strands this far from their clump's mean


@dataclass(frozen=True)
class StyleParams:
    """A hairstyle as a groomer's parameters (frame H, millimetres; JSON-friendly values).

    Length map: a strand's length is ``length_mm`` plus the region offsets ``length_<region>_mm``
    blended smoothly over the scalp (fringe = front hairline, top, crown, sides/temples, back,
    nape; :func:`region_weights`), times a seeded noise of relative size ``length_noise``.
    ``hem_*`` make a blunt cut: a strand stops where it crosses the height ``hem_y_mm + hem_tilt
    * x - hem_front_mm * (at the face) - hem_v_mm * (at the back centre)`` (after >= 4 mm).

    Hard regions grow nothing (``valid = False``): ``undercut_y_mm`` (every root below that
    height), ``shaved_side`` (that side below ``shave_y_mm``), ``receding_mm`` (scalp distance
    above the front hairline, deeper at the temples), ``bald_crown_mm`` (radius around the
    crown), ``mohawk_halfwidth_mm`` (only a strip |x| <= it keeps hair).

    Parting / flow: ``parting`` is the part on top of the head (``left`` / ``right``: a side
    part ``part_x_mm`` from the midline on that side, running back to z = ``part_end_z_mm``;
    ``slick_back``: no part, hair combed back). Roots near the part are combed away from it;
    everywhere the comb blends ``flow`` (weight ``flow_weight``) and a crown ``whorl`` (radial +
    ``whorl_swirl`` twist). A strand keeps its root comb for about ``comb_mm``, then follows
    the global flow where it touches the head, and also off it by ``flow_hold`` (0..1, styling
    product: a quiff keeps flowing back in the air).

    Shape: ``lift_mm`` (and ``lift_<region>_mm`` overrides) is how far strands rise along the
    scalp normal before turning; ``volume_mm`` how far the top layers ride above the scalp;
    ``hug`` (0..1) the friction holding hair that lies on the upper head against gravity;
    ``gravity`` / ``stiffness_mm`` how quickly strands turn down (at an arc length of
    ``stiffness_mm`` gravity weighs ``gravity`` times the comb); ``tip_in_mm`` how far the ends
    turn under toward the neck (a bevelled bob).

    Curl: helix of radius ``curl_radius_mm`` and pitch ``curl_pitch_mm`` around the grown
    centreline, ramping in over ``curl_start_mm`` (from the tie for gathered hair), radius
    growing by the factor ``1 + curl_growth`` toward the tip; the strands of one clump share a
    phase by ``curl_phase_shared`` (0..1), so curls read as locks.

    Clumping: ``clump_count`` clumps (k-means of the roots) pull their strands toward the clump
    mean by up to ``clump_strength``, reached at the fraction ``clump_ramp`` of the length.

    Gathers (``gather``): ``ponytail_high/low/side``, ``pigtails``, ``bun_top/low``,
    ``half_up`` (only roots above ``gather_split_y_mm``): strands are steered over the scalp to
    a tie point ``tie_offset_mm`` off the scalp, then follow a falling bundle (ponytails, spread
    by ``tail_flare`` toward the ends) or a coil (buns) of about ``tail_length_mm``.

    Fringe: ``straight`` (blunt, cut at ``fringe_y_mm``), ``side_swept`` (toward
    ``fringe_side``), ``curtain`` (parted in the middle, longer toward the temples); the
    fringe's roots lie within ``fringe_depth_mm`` of the front hairline, and any strand that
    reaches the cut line in front of the face stops there.

    ``noise`` (0..1) scales the seeded variation of directions, gravity and a gentle wobble.
    """

    name: str = "custom"
    seed: int = 0
    # length map
    length_mm: float = 120.0
    length_fringe_mm: float = 0.0
    length_top_mm: float = 0.0
    length_crown_mm: float = 0.0
    length_sides_mm: float = 0.0
    length_back_mm: float = 0.0
    length_nape_mm: float = 0.0
    length_noise: float = 0.05
    hem_y_mm: float | None = None
    hem_tilt: float = 0.0
    hem_front_mm: float = 0.0
    hem_v_mm: float = 0.0
    # hard regions (zero length)
    undercut_y_mm: float | None = None
    shaved_side: str | None = None
    shave_y_mm: float = 110.0
    receding_mm: float = 0.0
    bald_crown_mm: float = 0.0
    mohawk_halfwidth_mm: float | None = None
    # parting and flow
    parting: str = "none"
    part_x_mm: float = 32.0
    part_end_z_mm: float = -30.0
    flow: str = "down"
    flow_weight: float = 1.0
    flow_hold: float = 0.0
    whorl: float = 1.0
    whorl_swirl: float = 0.3
    # lift, volume, gravity
    lift_mm: float = 4.0
    lift_fringe_mm: float | None = None
    lift_top_mm: float | None = None
    lift_crown_mm: float | None = None
    lift_sides_mm: float | None = None
    lift_back_mm: float | None = None
    volume_mm: float = 6.0
    hug: float = 0.6
    gravity: float = 1.0
    stiffness_mm: float = 45.0
    tip_in_mm: float = 0.0
    comb_mm: float = 150.0
    # curl
    curl_radius_mm: float = 0.0
    curl_pitch_mm: float = 60.0
    curl_growth: float = 0.5
    curl_start_mm: float = 20.0
    curl_phase_shared: float = 0.85
    # clumping
    clump_count: int = 0
    clump_strength: float = 0.0
    clump_ramp: float = 1.0
    # gathers
    gather: str = "none"
    tie_offset_mm: float = 12.0
    tail_length_mm: float = 250.0
    tail_flare: float = 1.0
    gather_split_y_mm: float = 55.0
    # fringe
    fringe: str = "none"
    fringe_y_mm: float = 50.0
    fringe_depth_mm: float = 45.0
    fringe_side: str = "right"
    # variation
    noise: float = 0.3

    def __post_init__(self) -> None:
        checks = (
            ("parting", self.parting, PARTINGS),
            ("flow", self.flow, FLOWS),
            ("fringe", self.fringe, FRINGES),
            ("gather", self.gather, GATHERS),
            ("fringe_side", self.fringe_side, SIDES),
        )
        for field_name, value, allowed in checks:
            if value not in allowed:
                raise ValueError(
                    f"StyleParams {self.name}: {field_name}={value!r}, not in {allowed}"
                )
        if self.shaved_side is not None and self.shaved_side not in SIDES:
            raise ValueError(f"StyleParams {self.name}: shaved_side={self.shaved_side!r}")
        if self.length_mm < 0 or self.stiffness_mm <= 0 or self.lift_mm <= 0:
            raise ValueError(
                f"StyleParams {self.name}: length_mm >= 0, stiffness_mm > 0, lift_mm > 0 needed"
            )
        if self.curl_radius_mm > 0 and self.curl_pitch_mm <= 0:
            raise ValueError(f"StyleParams {self.name}: curl_pitch_mm must be > 0")

    def to_dict(self) -> dict:
        """JSON-serialisable dict of every parameter (for the example layer's metadata)."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> StyleParams:
        """Inverse of :meth:`to_dict`; unknown keys raise ValueError."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"StyleParams: unknown parameters {unknown}")
        return cls(**data)


@dataclass(frozen=True, eq=False)
class GeneratedStyle:
    """One grown hairstyle, strand i from root i.

    Attributes
    ----------
    points : (R, samples, 3) float32, mm, frame H; uniform in arc length, root first. Invalid
        strands are copies of their root.
    valid : (R,) bool, False where the style grows nothing (hard regions).
    length_mm : (R,) float32, arc length of each strand (0 where invalid).
    params : dict, ``StyleParams.to_dict()`` of the style (name and seed included).
    """

    points: np.ndarray
    valid: np.ndarray
    length_mm: np.ndarray
    params: dict


# ---------------------------------------------------------------------------------------------
# Small helpers.
# ---------------------------------------------------------------------------------------------


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    """0 at e0, 1 at e1 (either order), smooth in between; a step when e0 == e1."""
    x = np.asarray(x)
    if x.dtype != np.float32:
        x = x.astype(np.float64)
    if e0 == e1:
        return (x >= e1).astype(x.dtype)
    t = np.clip((x - e0) * (1.0 / (e1 - e0)), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _normalise(v: np.ndarray, fallback: np.ndarray | None = None) -> np.ndarray:
    n = np.sqrt(_dot(v, v))[..., None]
    out = v / np.maximum(n, 1e-12)
    if fallback is not None:
        bad = n[..., 0] < 1e-9
        out[bad] = np.broadcast_to(fallback, out.shape)[bad]
    return out


def _tangent(v, n: np.ndarray) -> np.ndarray:
    """Component of ``v`` (3,) or (R, 3) tangent to unit normals ``n`` (R, 3), not normalised."""
    v = np.broadcast_to(np.asarray(v, dtype=np.float64), n.shape)
    return v - _dot(v, n)[:, None] * n


class _Sampler:
    """Fast trilinear head SDF + gradient (one gather of a 4-channel grid per query).

    Distances equal ``SDFGrid.sample`` inside the grid box; outside the box the distance is a
    lower bound (distance to the box plus the clamped box value), enough for collisions.
    """

    _cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def __init__(self, sdf) -> None:
        self.sdf = sdf
        self.grid = all(hasattr(sdf, a) for a in ("values", "origin", "spacing"))
        if not self.grid:
            return
        try:
            packed = _Sampler._cache.get(sdf)
        except TypeError:
            packed = None
        if packed is None:
            vals = np.asarray(sdf.values, dtype=np.float32)
            g = np.gradient(vals, float(sdf.spacing))
            packed = np.stack([vals, *g], axis=-1).astype(np.float32)
            try:
                _Sampler._cache[sdf] = packed
            except TypeError:
                pass
        shape = np.array(packed.shape[:3], dtype=np.int64)
        self.flat = packed.reshape(-1, 4)
        self.shape = shape
        self.origin = np.asarray(sdf.origin, dtype=np.float64)
        self.h = float(sdf.spacing)
        self.upper = self.origin + self.h * (shape - 1)
        self.origin32 = self.origin.astype(np.float32)
        self.upper32 = self.upper.astype(np.float32)
        sy, sz = shape[1] * shape[2], shape[2]
        self.strides = np.array([sy, sz, 1], dtype=np.int64)
        self.corners = np.array([0, 1, sz, sz + 1, sy, sy + 1, sy + sz, sy + sz + 1])

    def maybe_below(self, p: np.ndarray, level: float) -> np.ndarray:
        """(N,) bool, conservative: False only where the distance is surely >= ``level``.

        Uses the nearest node; a distance field changes by at most the node spacing times
        sqrt(3) / 2 between a point and its nearest node.
        """
        if not self.grid:
            return np.ones(len(p), dtype=bool)
        q = np.clip(p, self.origin, self.upper)
        i = np.rint((q - self.origin) * (1.0 / self.h)).astype(np.int64)
        near = np.take(self.flat[:, 0], i @ self.strides)
        out = p - q
        return near + np.sqrt(_dot(out, out)) < level + 0.9 * self.h

    def __call__(self, p: np.ndarray, raw: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(d (N,) mm, grad (N, 3)) at points p (N, 3) mm, in p's float precision.

        The gradient is a unit vector, or the interpolated gradient itself when ``raw``.
        """
        if not self.grid:
            d, g = self.sdf.sample(p)
            return np.asarray(d, dtype=np.float64), np.asarray(g, dtype=np.float64)
        single = p.dtype == np.float32
        lo, hi = (self.origin32, self.upper32) if single else (self.origin, self.upper)
        q = np.clip(p, lo, hi)
        f = (q - lo) * (1.0 / self.h)
        i0 = np.minimum(f.astype(np.int64), self.shape - 2)
        t = (f - i0).astype(np.float32)
        # Corner-major gather (8, N, 4): the lerps below then run on contiguous blocks.
        c = np.take(self.flat, self.corners[:, None] + (i0 @ self.strides)[None, :], axis=0)
        c = c[0::2] + t[:, 2:3] * (c[1::2] - c[0::2])
        c = c[0::2] + t[:, 1:2] * (c[1::2] - c[0::2])
        c = c[0] + t[:, 0:1] * (c[1] - c[0])
        ft = np.float32 if single else np.float64
        d = c[:, 0].astype(ft)
        if raw:
            return d, c[:, 1:].astype(ft)
        g = _normalise(c[:, 1:].astype(ft), fallback=np.array([0.0, 1.0, 0.0], dtype=ft))
        out = p - q
        dist = np.sqrt(_dot(out, out))
        far = np.flatnonzero(dist > 0)
        if far.size:
            d[far] = np.maximum(d[far], 0.0) + dist[far]
            g[far] = _normalise(out[far] + np.maximum(d[far] - dist[far], 0.0)[:, None] * g[far])
        return d, g


_BODY_TOP_Y = -80.0  # body_sdf cannot be < 12 mm above this height
_BODY_BOX = ((-240.0, -720.0, -210.0), (240.0, -60.0, 170.0))
_BODY_GRID_MM = 4.0
# Extra clearance from the body while growing: the grid's error (< ~1 mm) then never lets a
# strand touch the analytic body, so the last collision pass rarely needs it.
_BODY_MARGIN = 1.5


@dataclass(frozen=True, eq=False)
class _Grid:
    origin: np.ndarray
    spacing: float
    values: np.ndarray


@functools.lru_cache(maxsize=1)
def _body_sampler() -> _Sampler:
    """Trilinear sampler of :func:`body_sdf` on a 4 mm grid, built once per process (~0.5 s).

    The analytic body is smooth (radii >= 46 mm), so trilinear interpolation of it is within
    ~0.05 mm; the final collision pass uses the analytic :func:`body_sdf` anyway.
    """
    lo, hi = np.array(_BODY_BOX[0]), np.array(_BODY_BOX[1])
    n = np.ceil((hi - lo) / _BODY_GRID_MM).astype(int) + 1
    axes = [lo[i] + _BODY_GRID_MM * np.arange(n[i]) for i in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    vals = body_sdf(pts).reshape(tuple(n)).astype(np.float32)
    return _Sampler(_Grid(origin=lo, spacing=_BODY_GRID_MM, values=vals))


def _push_out(p: np.ndarray, sampler: _Sampler, clear: float, rounds: int = 2) -> np.ndarray:
    """Project points (N, 3) out of the head (grid) and the analytic body to ``clear`` mm.

    In place. Rounds alternate the two fields (they meet at the neck); after the first, only
    the points moved by the previous round are checked again.
    """
    body = _body_sampler()
    check = np.arange(len(p))
    for _ in range(rounds):
        moved = np.zeros(len(p), dtype=bool)
        todo = check[sampler.maybe_below(p[check], clear)]
        for _ in range(3):
            if todo.size == 0:
                break
            q = p[todo]
            d, g = sampler(q)
            bad = d < clear
            q[bad] += (clear - d[bad] + 0.05)[:, None] * g[bad]
            p[todo] = q
            moved[todo[bad]] = True
            todo = todo[bad]
        low = check[p[check, 1] < _BODY_TOP_Y]
        low = low[body.maybe_below(p[low], clear + 1.5)]
        todo = low[body(p[low])[0] < clear + 1.5]  # the body grid is within ~1 mm of body_sdf
        for _ in range(5):
            if todo.size == 0:
                break
            q = p[todo]
            d = body_sdf(q)
            bad = d < clear
            if bad.any():
                # body_sdf is not a true distance (its gradient can be ~0.5): Newton steps.
                _, g = body(q[bad], raw=True)
                g2 = np.maximum(_dot(g, g), 0.2)
                q[bad] += ((clear - d[bad] + 0.05) / g2)[:, None] * g
            p[todo] = q
            moved[todo[bad]] = True
            todo = todo[bad]
        check = np.flatnonzero(moved)
        if check.size == 0:
            break
    return p


def _face_push(p: np.ndarray, margin: float = 2.0) -> None:
    """Move points inside the face keep-out zone to its edge (x-y plane), in place."""
    sel = np.flatnonzero(
        (p[:, 2] > _FACE_Z0) & (np.abs(p[:, 0]) < _FACE_AXES[0] + margin) & (p[:, 1] < 50.0)
    )
    if sel.size == 0:
        return
    a, b = _FACE_AXES[0] + margin, _FACE_AXES[1] + margin
    x = p[sel, 0] / a
    y = (p[sel, 1] - _FACE_C[1]) / b
    s = (x**4 + y**4) ** 0.25
    inside = s < 1.0
    if not inside.any():
        return
    idx = sel[inside]
    x, y, s = x[inside], y[inside], s[inside]
    # Radial projection of the superellipse; a point on the centre line goes sideways.
    x = np.where(np.abs(x) < 1e-6, np.where(p[idx, 0] >= 0, 1e-3, -1e-3), x)
    scale = 1.0 / np.maximum(s, 1e-6)
    p[idx, 0] = x * scale * a
    p[idx, 1] = _FACE_C[1] + y * scale * b


# ---------------------------------------------------------------------------------------------
# Roots and scalp regions.
# ---------------------------------------------------------------------------------------------


def _root_arrays(roots) -> tuple[np.ndarray, np.ndarray]:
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
    nrm = _normalise(np.asarray(nrm, dtype=np.float64).reshape(-1, 3))
    if len(pos) != len(nrm) or len(pos) == 0:
        raise ValueError("styles: roots need matching, non-empty positions and normals (R, 3)")
    return pos, nrm


@dataclass(frozen=True, eq=False)
class _Scalp:
    """Per-root scalp quantities shared by every rule."""

    pos: np.ndarray  # (R, 3)
    nrm: np.ndarray  # (R, 3)
    phi: np.ndarray  # (R,) azimuth, rad, 0 at the face, +pi/2 at +x
    psi: np.ndarray  # (R,) elevation from the crown, rad
    above_mm: np.ndarray  # (R,) approximate scalp distance above the lower hairline
    layer: np.ndarray  # (R,) 0 at the hairline .. 1 at the top
    weights: dict  # region name -> (R,) partition of unity


def _direction(abs_phi_deg: np.ndarray, psi_deg: np.ndarray) -> np.ndarray:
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
    u = _direction(np.degrees(np.abs(uv[:, 0])), np.degrees(uv[:, 1]))
    raw = {}
    for name, (a, s) in _REGION_CENTRES.items():
        c = _direction(np.array(a), np.array(s))
        ang = np.arccos(np.clip(u @ c, -1.0, 1.0))
        raw[name] = np.exp(-0.5 * (np.degrees(ang) / _REGION_SIGMA_DEG) ** 2) + 1e-9
    total = sum(raw.values())
    return {k: v / total for k, v in raw.items()}


def _scalp(pos: np.ndarray, nrm: np.ndarray) -> _Scalp:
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
    above = (psi_h - psi) * _HEAD_RADIUS
    layer = np.clip(1.0 - psi / np.maximum(psi_h, 1e-6), 0.0, 1.0)
    return _Scalp(pos, nrm, phi, psi, above, layer, region_weights(pos))


def _tie_point(scalp: _Scalp, phi_deg: float, psi_deg: float, offset: float):
    """Tie point (3,) ``offset`` mm off the scalp at scalp direction (phi, psi), and its normal."""
    want = _direction(np.array(abs(phi_deg)), np.array(psi_deg))
    want[0] *= np.sign(phi_deg) if phi_deg != 0 else 1.0
    rel = _normalise(scalp.pos - SCALP_CENTER)
    i = int(np.argmax(rel @ want))
    pos, n = scalp.pos[i].copy(), scalp.nrm[i].copy()
    if phi_deg % 180.0 == 0.0:  # a tie on the midline stays on it (symmetric styles)
        pos[0], n[0] = 0.0, 0.0
        n /= np.linalg.norm(n)
    return pos + offset * n, n


# ---------------------------------------------------------------------------------------------
# Per-root rules: length, comb direction, lift.
# ---------------------------------------------------------------------------------------------


def _lengths(p: StyleParams, sc: _Scalp, rng: np.random.Generator) -> np.ndarray:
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
    return np.where(_hard_region(p, sc), 0.0, length)


def _hard_region(p: StyleParams, sc: _Scalp) -> np.ndarray:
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
        temple = 0.35 + 0.65 * _smoothstep(5.0, 38.0, a)
        depth = p.receding_mm * temple * (1 - _smoothstep(65.0, 90.0, a))
        bald |= sc.above_mm < depth
    if p.bald_crown_mm > 0:
        crown = _direction(np.array(180.0), np.array(30.0))
        rel = _normalise(sc.pos - SCALP_CENTER)
        ang = np.arccos(np.clip(rel @ crown, -1, 1)) * _HEAD_RADIUS
        bald |= ang < p.bald_crown_mm
    if p.mohawk_halfwidth_mm is not None:
        bald |= np.abs(x) > p.mohawk_halfwidth_mm
    return bald


def _fringe_mask(p: StyleParams, sc: _Scalp) -> np.ndarray:
    """(R,) bool, roots cut as the fringe (front hairline band)."""
    if p.fringe == "none":
        return np.zeros(len(sc.phi), dtype=bool)
    a = np.degrees(np.abs(sc.phi))
    half_width = 48.0 if p.fringe != "side_swept" else 55.0
    depth = p.fringe_depth_mm * (1.0 - 0.4 * (a / half_width) ** 2)
    return (a < half_width) & (sc.above_mm < depth)


def _comb(p: StyleParams, sc: _Scalp, fringe: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(R, 3) unit comb directions tangent to the scalp."""
    pos, n = sc.pos, sc.nrm
    down = _tangent((0.0, -1.0, 0.0), n)
    fv, flow_w = _flow_vector(p)
    flow = _tangent(fv, n)

    # Crown whorl: hair radiates from a point behind the top, with a twist.
    wc, _ = _tie_point(sc, 180.0, 32.0, 0.0)
    wc = wc + np.array([6.0, 0.0, 0.0])
    rad = _normalise(_tangent(pos - wc, n), fallback=np.array([0.0, 0.0, -1.0]))
    swirl = np.cross(n, rad)
    whorl_dir = _normalise(rad + p.whorl_swirl * swirl)
    dist = np.linalg.norm(pos - wc, axis=1)
    comb = flow_w * _normalise(flow) * _smoothstep(0.0, 0.3, np.sqrt(_dot(flow, flow)))[:, None]
    if p.parting == "none" and p.flow == "down":
        # Unparted hair radiates from the whorl on top; it only falls "down" on the sides.
        comb *= _smoothstep(35.0, 75.0, np.degrees(sc.psi))[:, None]

    if p.parting in ("centre", "left", "right"):
        xp = {"centre": 0.0, "left": p.part_x_mm, "right": -p.part_x_mm}[p.parting]
        side = np.where(pos[:, 0] >= xp, 1.0, -1.0)
        away = _normalise(_tangent(np.zeros(3), n) + side[:, None] * _tangent((1.0, 0.0, 0.0), n))
        on_top = _smoothstep(68.0, 40.0, np.degrees(sc.psi))
        before_end = _smoothstep(p.part_end_z_mm - 25.0, p.part_end_z_mm + 15.0, pos[:, 2])
        w_part = 2.5 * np.exp(-np.abs(pos[:, 0] - xp) / 55.0) * on_top * before_end
        w_whorl = p.whorl * np.exp(-dist / 45.0) * (1.0 - before_end)
        comb = comb + w_part[:, None] * away + w_whorl[:, None] * whorl_dir
    else:
        comb = comb + p.whorl * (1.0 if p.parting == "none" else 0.3) * whorl_dir

    if fringe.any():
        comb[fringe] = _fringe_comb(p, sc, fringe)
    jitter = _tangent(rng.standard_normal((len(pos), 3)), n)
    comb = comb + 0.12 * p.noise * jitter * np.sqrt(_dot(comb, comb))[:, None]
    fallback = _normalise(down + 1e-3 * _tangent((0.0, 0.0, -1.0), n))
    out = _normalise(_tangent(comb, n))
    bad = _dot(comb, comb) < 1e-8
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


def _flow_vector(p: StyleParams) -> tuple[np.ndarray, float]:
    """The global flow direction (3,) (unit) and its weight."""
    if p.parting == "slick_back":
        return _normalise(np.array([_FLOW_VECTORS["back"]]))[0], 2.0 * p.flow_weight
    return _normalise(np.array([_FLOW_VECTORS[p.flow]]))[0], p.flow_weight


def _fringe_comb(p: StyleParams, sc: _Scalp, fringe: np.ndarray) -> np.ndarray:
    n = sc.nrm[fringe]
    x = sc.pos[fringe, 0]
    if p.fringe == "straight":
        spread = 0.35 * _tangent((1.0, 0.0, 0.0), n) * (x / 60.0)[:, None]
        v = _tangent((0.0, -1.0, 0.8), n) + spread
    elif p.fringe == "side_swept":
        s = -1.0 if p.fringe_side == "right" else 1.0
        v = _tangent((s * 1.0, -0.45, 0.55), n)
    else:  # curtain: parted in the middle, falling outward over the forehead corners
        side = np.where(x >= 0, 1.0, -1.0)[:, None]
        v = _tangent((0.0, -1.0, 0.7), n) + side * _tangent((0.55, 0.0, 0.0), n)
    return _normalise(v)


def _lift(p: StyleParams, sc: _Scalp, fringe: np.ndarray) -> np.ndarray:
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


def _hem(p: StyleParams, pts: np.ndarray) -> np.ndarray:
    """(N,) hem height (mm) at points (N, 3); -inf without a hem."""
    if p.hem_y_mm is None:
        return np.full(len(pts), -np.inf)
    x, z = pts[:, 0], pts[:, 2]
    front = _smoothstep(-30.0, 50.0, z)
    back = _smoothstep(-20.0, -90.0, z) * np.exp(-((x / 70.0) ** 2))
    return p.hem_y_mm + p.hem_tilt * x - p.hem_front_mm * front - p.hem_v_mm * back


def _fringe_cut(p: StyleParams, pts: np.ndarray) -> np.ndarray:
    """(N,) fringe cut height (mm) at points (N, 3)."""
    x = pts[:, 0]
    if p.fringe == "straight":
        return p.fringe_y_mm + 0.0 * x + 0.004 * x**2
    if p.fringe == "side_swept":
        s = -1.0 if p.fringe_side == "right" else 1.0
        return p.fringe_y_mm + 8.0 - 0.28 * s * x
    return p.fringe_y_mm + 24.0 - 0.95 * np.abs(x)  # curtain: an arch, longest at the temples


# ---------------------------------------------------------------------------------------------
# Gathers: tie points, bundle centrelines.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Gather:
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


_TIES = {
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


def _gather(p: StyleParams, sc: _Scalp, fringe, valid, sampler, rng) -> _Gather | None:
    if p.gather == "none":
        return None
    r = len(sc.phi)
    mask = valid & ~fringe
    if p.gather == "half_up":
        mask &= sc.pos[:, 1] > p.gather_split_y_mm
    ties = _TIES[p.gather]
    tie = np.zeros(r, dtype=np.int64)
    if len(ties) == 2:
        tie = (sc.pos[:, 0] >= 0).astype(np.int64)
    bun = p.gather.startswith("bun")
    centres, us, vs = [], [], []
    kmax = int(np.ceil(p.tail_length_mm * 1.1)) + 2
    for phi, psi in ties:
        t0, n0 = _tie_point(sc, phi, psi, p.tie_offset_mm)
        if bun:
            c = _coil(t0, n0, kmax)
        else:
            c = _falling_tail(p, t0, n0, kmax, sampler)
        u, v = _frames_single(c)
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
        spread = 1.0 + p.tail_flare * _smoothstep(0.0, 0.35, s) * (0.7 + 0.6 * s)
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
    return _Gather(
        mask, tie, target, offset, tail_len, centre, u, v, spread, table, via, use_via
    )


def _falling_tail(p: StyleParams, t0: np.ndarray, n0: np.ndarray, k: int, sampler) -> np.ndarray:
    """(k, 3) centreline of a falling bundle from tie point t0 leaving along n0, 1 mm steps."""
    out = np.empty((k, 3))
    out[0] = t0
    pt = t0.copy()
    clear = _TIE_RADIUS_MM * 1.6 + 3.0 + 0.5 * p.volume_mm
    down = np.array([0.0, -1.0, 0.0])
    body = _body_sampler()
    n0 = _normalise(n0 + np.array([0.0, 0.25, 0.0]))
    for i in range(1, k):
        arc = float(i)
        d = 3.0 * np.exp(-arc / 18.0) * n0 + p.gravity * (arc / 35.0) ** 2 * down
        d += 0.15 * np.array([0.0, 0.0, -1.0]) * (n0[2] < 0.5)
        pt = pt + _normalise(d[None])[0] * _STEP_MM
        for field in (sampler, body):
            dd, gg = field(pt[None])
            if dd[0] < clear:
                pt = pt + (clear - dd[0]) * gg[0]
        out[i] = pt
    return out


def _coil(t0: np.ndarray, n0: np.ndarray, k: int) -> np.ndarray:
    """(k, 3) centreline of a bun: a coil around the tie normal, rising away from the head."""
    a = _normalise(n0[None])[0]
    e1 = _normalise(np.cross(a, [0.0, 0.0, 1.0] if abs(a[2]) < 0.9 else [1.0, 0.0, 0.0])[None])[0]
    e2 = np.cross(a, e1)
    s = np.arange(k, dtype=np.float64)
    rho = 13.0 + 11.0 * np.clip(s / 220.0, 0, 1)
    theta = np.cumsum(np.r_[0.0, 1.0 / rho[1:]])
    rise = 24.0 * np.clip(s / k, 0, 1) ** 0.8
    base = t0 - rho[0] * e1
    ring = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
    return base + rho[:, None] * ring + rise[:, None] * a


def _frames_single(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parallel-transport frame (u, v) (K, 3) along one polyline (K, 3)."""
    u, v = _transport(c[None], None)
    return u[0], v[0]


# ---------------------------------------------------------------------------------------------
# Growth.
# ---------------------------------------------------------------------------------------------


def _march(p: StyleParams, sc: _Scalp, length, comb, lift, fringe, gather, sampler, rng, keep):
    """Grow every strand from its root.

    ``keep`` is the number of vertices per strand needed downstream: every ``stride``-th
    step is stored (and each strand's last point), about 1.5 * keep vertices at most.

    Returns (points (P, 3) float32 CSR, counts (R,) int64, grown (R,) bool, arc length (mm)
    at which each gathered strand reached its tie (R,), 0 for loose strands).
    """
    r = len(length)
    valid = length > 0
    if gather is not None:
        valid = valid | gather.mask
    h = np.where(length > 0, np.minimum(_STEP_MM, length / _MIN_STEPS), _STEP_MM)
    if gather is not None:
        h[gather.mask] = _STEP_MM
    steps = np.ceil(np.where(valid, length / np.maximum(h, 1e-9), 0)).astype(np.int64)
    kmax = int(steps.max(initial=0))
    phase0_max = 600.0  # mm: a gathered strand not at its tie by then ends where it is
    if gather is not None:
        kmax = max(kmax, int(phase0_max + np.ceil(gather.tail_len.max())) + 1)
    # Store a vertex every `gap` mm of growth (and each strand's last point).
    gap = max(float(np.max(np.where(valid, length, 0.0), initial=0.0)) / (1.5 * keep), _STEP_MM)
    if gather is not None:
        gap = max(gap, (phase0_max / 2 + float(gather.tail_len.max())) / (1.5 * keep))
    store = np.empty((r, int(np.ceil(kmax * _STEP_MM / gap)) + 4, 3), dtype=np.float32)
    store[:, 0] = sc.pos
    count = np.ones(r, dtype=np.int64)
    tie_arc = np.zeros(r)  # arc length at which a gathered strand reached its tie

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
    hem_active = p.hem_y_mm is not None
    if hem_active:  # no point above this height can be below the hem
        hem_top = p.hem_y_mm + abs(p.hem_tilt) * 150.0 + 1.0
    flow_vec, flow_w = _flow_vector(p)
    flow_vec = flow_vec.astype(np.float32)
    comb_len = max(p.comb_mm, 1.0)
    hold = float(np.clip(p.flow_hold, 0.0, 1.0))
    curl_env = 1.2 * p.curl_radius_mm * (1.0 + max(p.curl_growth, 0.0))
    alive = np.flatnonzero(valid)
    # Per-strand state of the growing strands, compacted as strands finish.
    st = {
        "ids": alive,
        "pos": sc.pos[alive].copy(),
        "nrm": sc.nrm[alive],
        "comb": comb[alive],
        "lift": lift[alive],
        "grav": grav[alive],
        "stiff": stiff[alive],
        "shell_max": shell_max[alive],
        "ramp": ramp[alive],
        "hug": hug[alive],
        "h": h[alive],
        "length": length[alive],
        "fringe": fringe[alive],
        "gathered": gathered[alive],
        "arc": np.zeros(len(alive)),
        "next_store": np.full(len(alive), gap),
        "fin": np.zeros(len(alive), dtype=bool),  # finished, awaiting compaction
        "phase": np.zeros(len(alive), dtype=bool),  # True: following its gather's tail
        "t_tail": np.zeros(len(alive)),
        # Distance (mm) a strand can travel before it may come within its shell of the head
        # or the body (both fields are 1-Lipschitz): the checks are skipped until it is spent.
        "free": np.zeros(len(alive)),
        "bfree": np.zeros(len(alive)),
    }
    if gather is not None:
        st["target"] = gather.target[alive]
        st["aim"] = np.where(gather.use_via[alive, None], gather.via[alive], gather.target[alive])
        st["tail_len"] = gather.tail_len[alive]
    # float32 state: half the memory traffic; 0.03 mm resolution at 1 m is plenty.
    st = {k: v.astype(np.float32) if v.dtype == np.float64 else v for k, v in st.items()}
    st["d"], st["g"] = sampler(st["pos"])
    body = _body_sampler()
    few = 0.03 * len(alive)
    k = 0
    while st["ids"].size and k < kmax:
        k += 1
        pos, arc, d, g, free = st["pos"], st["arc"], st["d"], st["g"], st["free"]
        # Away from the head (all but the first few cm) a strand takes 2 or 4 mm steps.
        hh = st["h"] * np.where(
            (free > 6.0 * _STEP_MM) & (arc > 80.0),
            np.float32(4.0),
            np.where((free > 1.0) & (arc > 20.0), np.float32(2.0), np.float32(1.0)),
        )
        if st["ids"].size < few:  # the last few slow strands: cheaper to finish in 2 mm steps
            hh = np.where(arc > 40.0, np.maximum(hh, np.float32(2.0)), hh)
        shell = 1.0 + (st["shell_max"] - 1.0) * np.minimum(1.0, arc / st["ramp"])
        if curl_env > 0:  # a curly strand's centreline stays a curl radius further out
            env = np.where(st["gathered"], np.float32(0.0), np.float32(curl_env))
            shell = shell + env * _smoothstep(0.0, p.curl_start_mm, arc)
        # On the head the comb follows the surface (projected on its tangent plane) and,
        # where the scalp faces up and carries the hair, friction ("hug") holds back the
        # sliding part of gravity; below the widest point the hair falls freely.
        # A strand keeps its root comb for about comb_mm, then follows the global flow
        # (both tangent to the head where it touches).
        near = np.exp(-np.maximum(d - shell, 0.0) / 6.0)
        comb_i = st["comb"]
        keep_root = np.exp(-arc / comb_len)
        dirn = comb_i - (near * _dot(comb_i, g))[:, None] * g
        dirn *= keep_root[:, None]
        fg = flow_vec[None, :] - (near * _dot(g, flow_vec))[:, None] * g
        dirn += (flow_w * (near + hold * (1.0 - near)) * (1.0 - keep_root))[:, None] * fg
        dirn += st["nrm"] * (3.0 * np.exp(-arc / st["lift"]))[:, None]
        grav_l = st["grav"] * (arc / st["stiff"]) ** 2
        fr = st["hug"] * near * _smoothstep(0.0, 0.35, g[:, 1])
        dirn[:, 1] -= grav_l * (1.0 - fr)
        dirn -= (grav_l * fr * g[:, 1])[:, None] * g
        if gather is not None:
            gi = np.flatnonzero(st["gathered"] & ~st["phase"])
            if gi.size:
                dirn[gi] = _gather_dir(pos[gi], g[gi], arc[gi], st["aim"][gi])
        new = pos + (hh / np.maximum(np.sqrt(_dot(dirn, dirn)), 1e-12))[:, None] * dirn
        if gather is not None:
            ti = np.flatnonzero(st["phase"])
            if ti.size:
                # Tails are placed on their bundle curve, not integrated: long steps are exact.
                hh[ti] = 4.0 * _STEP_MM
                st["t_tail"][ti] += hh[ti]
                new[ti] = _tail_point(gather, st["ids"][ti], st["t_tail"][ti])
        free -= hh
        need = np.flatnonzero(free <= 0)
        if need.size:
            dn, gn = sampler(new[need])
            sh = shell[need]
            bad = dn < sh
            new[need[bad]] += (sh[bad] - dn[bad])[:, None] * gn[bad]
            dn[bad] = sh[bad]
            d[need], g[need] = dn, gn
            free[need] = dn - st["shell_max"][need] - curl_env - 0.5
        bfree = st["bfree"]
        bfree -= hh
        low = np.flatnonzero((new[:, 1] < _BODY_TOP_Y) & (bfree <= 0))
        if low.size:
            db, gb = body(new[low], raw=True)
            sh = shell[low] + _BODY_MARGIN
            hit = np.flatnonzero(db < sh)
            gh = gb[hit]
            new[low[hit]] += ((sh[hit] - db[hit]) / np.maximum(_dot(gh, gh), 0.2))[:, None] * gh
            bfree[low] = db - st["shell_max"][low] - curl_env - _BODY_MARGIN - 0.5
        _face_push(new)
        st["pos"] = pos = new
        arc += hh
        if gather is not None:
            gi = np.flatnonzero(st["gathered"] & ~st["phase"] & ~st["fin"])
            if gi.size:
                to_aim = st["aim"][gi] - pos[gi]
                passed = gi[_dot(to_aim, to_aim) < 12.0**2]
                st["aim"][passed] = st["target"][passed]
                miss = st["target"][gi] - pos[gi]
                cap = gi[_dot(miss, miss) < 1.5**2]
                pos[cap] = st["target"][cap]
                st["phase"][cap] = True
                tie_arc[st["ids"][cap]] = arc[cap]
                lost = gi[arc[gi] > phase0_max - 2.0]  # never reached its tie: ends there
            done = np.where(st["phase"], st["t_tail"] >= st["tail_len"], False)
            if gi.size:
                done[lost] = True
            loose = ~st["gathered"]
            done[loose] = arc[loose] >= st["length"][loose] - 1e-9
        else:
            done = arc >= st["length"] - 1e-9
        if hem_active:
            low_y = np.flatnonzero(pos[:, 1] < hem_top)
            if low_y.size:
                q = pos[low_y]
                done[low_y] |= (q[:, 1] < _hem(p, q)) & (arc[low_y] >= 4.0) & ~st["phase"][low_y]
        if p.fringe != "none":
            # The fringe is cut along a line across the face: any strand reaching it there
            # stops, and so do the fringe's own strands wherever they fall.
            in_face = (pos[:, 2] > _FACE_Z0 + 15.0) & (np.abs(pos[:, 0]) < 60.0)
            fi = np.flatnonzero((in_face | st["fringe"]) & (arc >= 4.0))
            if fi.size:
                done[fi] |= pos[fi, 1] < _fringe_cut(p, pos[fi])
        ids = st["ids"]
        fin = st["fin"]
        done &= ~fin
        save = np.flatnonzero(((arc >= st["next_store"]) & ~fin) | done)
        if save.size:
            si = ids[save]
            store[si, count[si]] = pos[save]
            count[si] += 1
            st["next_store"][save] = arc[save] + gap
        # Finished strands ride along (unsaved) until enough of them make compaction pay.
        fin |= done
        nfin = int(np.count_nonzero(fin))
        if nfin and (nfin > 0.08 * len(fin) + 16 or nfin == len(fin)):
            keep_ = ~fin
            st = {key: val[keep_] for key, val in st.items()}
    ids = st["ids"][~st["fin"]]
    if ids.size:  # strands still growing at the step limit end where they are
        store[ids, count[ids]] = st["pos"][~st["fin"]]
        count[ids] += 1
    counts = np.where(valid, count, 1)
    mask = np.arange(store.shape[1])[None, :] < counts[:, None]
    return store[mask], counts, valid, tie_arc


def _gather_dir(pos, g, arc, target) -> np.ndarray:
    """Direction of strands being steered over the scalp to their tie point."""
    to = target - pos
    dist = np.sqrt(_dot(to, to))
    unit = to / np.maximum(dist, 1e-9)[:, None]
    tang = _normalise(unit - _dot(unit, g)[:, None] * g, fallback=unit)
    close = _smoothstep(30.0, 10.0, dist)[:, None]
    lift = 2.0 * np.exp(-arc / 2.0)[:, None] * g
    # A strand caught in a hollow (behind an ear) after a long way floats off and goes straight.
    stuck = _smoothstep(250.0, 320.0, arc)[:, None]
    along = (1.0 - close) * (tang - 0.3 * g) + close * unit
    return (1.0 - stuck) * along + stuck * (unit + 0.8 * g) + lift


def _tail_point(gather: _Gather, ids: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Points (N, 3) of strands ``ids`` at arc length ``t`` (mm) along their bundle."""
    k = gather.centre.shape[1]
    f = np.clip(t / _STEP_MM, 0.0, k - 1.001)
    i0 = f.astype(np.int64)
    row = gather.tie[ids] * k + i0
    a = np.take(gather.table, row, axis=0)
    c = a + (f - i0)[:, None] * (np.take(gather.table, row + 1, axis=0) - a)
    off = gather.offset[ids] * c[:, 9:10]
    return c[:, 0:3] + off[:, :1] * c[:, 3:6] + off[:, 1:] * c[:, 6:9]


# ---------------------------------------------------------------------------------------------
# Curl, clumping.
# ---------------------------------------------------------------------------------------------


def _tangents(x: np.ndarray) -> np.ndarray:
    """Unit tangents (S, M, 3) of polylines x (S, M, 3) by central differences."""
    t = np.empty_like(x)
    t[:, 1:-1] = x[:, 2:] - x[:, :-2]
    t[:, 0] = x[:, 1] - x[:, 0]
    t[:, -1] = x[:, -1] - x[:, -2]
    return _normalise(t, fallback=np.array([0.0, -1.0, 0.0]))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (faster than np.cross for large stacks)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _transport(x: np.ndarray, u0: np.ndarray | None, coarse: int = 40):
    """Parallel-transport (Bishop) frames along polylines.

    The transport runs on at most ``coarse`` vertices; the frame is interpolated in between
    and re-orthogonalised against the local tangent (the centrelines are smooth).

    Parameters
    ----------
    x : (S, M, 3) float, M >= 2.  u0 : (S, 3) initial reference, or None (any perpendicular).

    Returns
    -------
    u, v : (S, M, 3) float32 unit vectors perpendicular to the tangent at each vertex.
    """
    x = np.asarray(x, dtype=np.float32)
    s, m = x.shape[:2]
    t = _tangents(x)
    sel = np.unique(np.round(np.linspace(0, m - 1, min(m, coarse))).astype(np.int64))
    tc = np.take(t, sel, axis=1)
    if u0 is None:
        u0 = np.broadcast_to(np.array([1.0, 0.0, 0.0]), (s, 3))
    u = np.asarray(u0, dtype=np.float32) - _dot(u0, tc[:, 0]).astype(np.float32)[:, None] * tc[:, 0]
    alt = _cross(tc[:, 0], np.array([0.0, 0.0, 1.0], dtype=np.float32))
    u = np.where((_dot(u, u) < 1e-8)[:, None], alt, u)
    u = _normalise(u, fallback=np.array([0.0, 1.0, 0.0]))
    uc = np.empty((s, sel.size, 3), dtype=np.float32)
    uc[:, 0] = u
    for j in range(1, sel.size):
        a, b = tc[:, j - 1], tc[:, j]
        c = 1.0 + _dot(a, b)
        ok = c > 1e-6
        ab = a + b
        rot = u - (_dot(ab, u) / np.where(ok, c, 1.0))[:, None] * ab + 2.0 * _dot(a, u)[:, None] * b
        u = np.where(ok[:, None], rot, u)
        u = _normalise(u - _dot(u, b)[:, None] * b, fallback=np.array([0.0, 1.0, 0.0]))
        uc[:, j] = u
    if sel.size < m:
        pos = np.interp(np.arange(m), sel, np.arange(sel.size))
        j0 = np.minimum(pos.astype(np.int64), sel.size - 2)
        w = (pos - j0).astype(np.float32)[None, :, None]
        a = np.take(uc, j0, axis=1)
        us = a + w * (np.take(uc, j0 + 1, axis=1) - a)
    else:
        us = uc
    us -= _dot(us, t)[..., None] * t
    us = _normalise(us, fallback=np.array([0.0, 1.0, 0.0]))
    return us, _cross(t, us)


def _clusters(sc: _Scalp, comb: np.ndarray, valid: np.ndarray, count: int, rng) -> np.ndarray:
    """(R,) int clump label: a few Lloyd iterations on root positions (+ comb, so a clump never
    straddles the part)."""
    r = len(valid)
    idx = np.flatnonzero(valid)
    labels = np.zeros(r, dtype=np.int64)
    if idx.size == 0:
        return labels
    count = int(min(max(count, 1), max(idx.size // 3, 1)))
    feat = np.hstack([sc.pos, 25.0 * comb])
    centres = feat[rng.choice(idx, count, replace=False)]
    for _ in range(4):
        _, lab = cKDTree(centres).query(feat[idx])
        w = np.bincount(lab, minlength=count).astype(np.float64)
        sums = np.stack([np.bincount(lab, feat[idx, c], minlength=count) for c in range(6)], 1)
        keep = w > 0
        centres[keep] = sums[keep] / w[keep, None]
    _, lab = cKDTree(centres).query(feat)
    return lab.astype(np.int64)


def _curl(p, x, length, comb, labels, start, rng) -> np.ndarray:
    """Add curl and a gentle seeded wobble to centrelines x (R, M, 3) float32.

    ``start`` (R,) mm: where each strand's curl begins (the tie of a gathered strand: the hair
    pulled over the scalp stays smooth).

    With a curl the vertices are first moved along the centreline so that the curled strand
    comes out evenly spaced in arc length (the helix speed is sqrt(1 + (2 pi r / pitch)^2)).
    Returns the curled strands (R, M, 3) float32.
    """
    wobble = 1.2 * p.noise
    # Only strands long enough to show a curl or a wobble are worth framing.
    sub = np.flatnonzero(length > (8.0 if p.curl_radius_mm > 0 else 40.0))
    if (p.curl_radius_mm <= 0 and wobble <= 0) or sub.size == 0:
        return x
    if sub.size < len(x):
        x[sub] = _curl(p, x[sub], length[sub], comb[sub], labels[sub], start[sub], rng)
        return x
    r, m = x.shape[:2]
    s = (np.linspace(0.0, 1.0, m, dtype=np.float32)[None, :] * length[:, None]).astype(np.float32)
    nlab = int(labels.max()) + 1
    clump_phase = rng.random(nlab) * 2 * np.pi
    own = rng.random(r) * 2 * np.pi
    share = np.clip(p.curl_phase_shared, 0.0, 1.0)
    phase = (clump_phase[labels] + (1.0 - share) * (own - np.pi)).astype(np.float32)
    off = np.zeros((r, m, 2), dtype=np.float32)
    if p.curl_radius_mm > 0:
        rad0 = p.curl_radius_mm * np.exp(0.15 * rng.standard_normal(nlab))[labels]
        pitch = p.curl_pitch_mm * np.exp(0.08 * rng.standard_normal(nlab))[labels]
        rad0, pitch = rad0.astype(np.float32), pitch.astype(np.float32)

        begin = start.astype(np.float32)[:, None]

        def radius(sv):
            ramp = _smoothstep(0.0, 1.0, (sv - begin) / max(p.curl_start_mm, 1e-3))
            grow = 1.0 + p.curl_growth * sv / np.maximum(length[:, None], 1e-9)
            return (rad0[:, None] * ramp * grow).astype(np.float32)

        speed = np.sqrt(1.0 + (2 * np.pi * radius(s) / pitch[:, None]) ** 2)
        s = _even_arc(x, s, speed)
        x = _along(x, s / np.maximum(length[:, None], 1e-9) * (m - 1))
        rad = radius(s)
        th = 2 * np.pi * s / pitch[:, None] + phase[:, None]
        off[..., 0] += rad * np.cos(th)
        off[..., 1] += rad * np.sin(th)
        u, v = _transport(x, comb)
    else:  # a wobble needs no twist-free frame: any smooth perpendicular pair will do
        t = _tangents(x)
        u = _cross(t, comb[:, None, :].astype(np.float32))
        u = _normalise(u, fallback=np.array([1.0, 0.0, 0.0]))
        v = _cross(t, u)
    if wobble > 0:
        wl = rng.uniform(60.0, 160.0, (r, 2)).astype(np.float32)
        ph = (rng.random((r, 2)) * 2 * np.pi).astype(np.float32)
        amp = (wobble * _smoothstep(0.0, 40.0, s)).astype(np.float32)
        off[..., 0] += amp * np.sin(2 * np.pi * s / wl[:, :1] + ph[:, :1])
        off[..., 1] += amp * np.sin(2 * np.pi * s / wl[:, 1:] + ph[:, 1:])
    return (x + off[..., :1] * u + off[..., 1:] * v).astype(np.float32)


def _even_arc(x: np.ndarray, s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Centreline positions (R, M) at which a curve of the given speed (R, M) (arc length of
    the curled strand per mm of centreline) is evenly spaced in its own arc length."""
    r, m = s.shape
    ds = np.diff(s, axis=1)
    cum = np.zeros((r, m), dtype=np.float64)
    np.cumsum(0.5 * (speed[:, 1:] + speed[:, :-1]) * ds, axis=1, out=cum[:, 1:])
    total = cum[:, -1:]
    target = np.linspace(0.0, 1.0, m)[None, :] * total
    # One global search: offset each row so that all rows form one increasing sequence.
    big = float(total.max()) + 1.0
    rows = (np.arange(r) * big)[:, None]
    idx = np.searchsorted((cum + rows).ravel(), (target + rows).ravel(), side="right") - 1
    idx = np.clip(idx.reshape(r, m) - (np.arange(r) * m)[:, None], 0, m - 2)
    c0 = np.take_along_axis(cum, idx, 1)
    c1 = np.take_along_axis(cum, idx + 1, 1)
    w = np.clip((target - c0) / np.maximum(c1 - c0, 1e-12), 0.0, 1.0)
    s0 = np.take_along_axis(s, idx, 1)
    s1 = np.take_along_axis(s, idx + 1, 1)
    out = (s0 + w * (s1 - s0)).astype(np.float32)
    out[:, 0], out[:, -1] = s[:, 0], s[:, -1]
    return out


def _along(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Points of polylines x (R, M, 3) at fractional vertex indices f (R, K)."""
    m = x.shape[1]
    i0 = np.clip(f.astype(np.int64), 0, m - 2)
    w = (f - i0).astype(np.float32)[..., None]
    a = np.take_along_axis(x, i0[..., None], 1)
    b = np.take_along_axis(x, i0[..., None] + 1, 1)
    return a + w * (b - a)


def _tip_in(p: StyleParams, x: np.ndarray) -> None:
    """Turn the last third of each strand (R, M, 3) under, toward the neck axis, in place."""
    if p.tip_in_mm <= 0:
        return
    m = x.shape[1]
    w = p.tip_in_mm * _smoothstep(0.65, 1.0, np.linspace(0.0, 1.0, m))
    rel = x[..., [0, 2]] - np.array([0.0, -10.0])
    rel /= np.maximum(np.sqrt((rel**2).sum(-1)), 1e-9)[..., None]
    x[..., 0] -= w * rel[..., 0]
    x[..., 2] -= w * rel[..., 1]


def _clump(p, x, labels, valid) -> np.ndarray:
    """Pull strands toward their clump's mean strand, more toward the tips, in place."""
    if p.clump_count <= 0 or p.clump_strength <= 0:
        return x
    r, m = x.shape[:2]
    nlab = int(labels.max()) + 1
    w = valid.astype(np.float64)
    a = sparse.csr_matrix((w, (labels, np.arange(r))), shape=(nlab, r))
    tot = np.asarray(a.sum(axis=1)).ravel()
    mean = (a @ x.reshape(r, -1)) / np.maximum(tot, 1e-9)[:, None]
    mean = mean.reshape(nlab, m, 3)
    t = np.linspace(0.0, 1.0, m, dtype=np.float32)
    pull = p.clump_strength * _smoothstep(0.0, max(p.clump_ramp, 1e-3), t) ** 0.8
    to = mean[labels].astype(np.float32) - x
    # Strands that parted ways (one in front of a shoulder, one behind) do not clump.
    apart = 1.0 / (1.0 + _dot(to, to) * (1.0 / _CLUMP_REACH_MM**2))
    x += (pull[None, :] * apart)[..., None] * to
    return x


# ---------------------------------------------------------------------------------------------
# Public entry point.
# ---------------------------------------------------------------------------------------------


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
    sdf : the head SDF (:func:`hairgraph.hair.head.head_sdf_grid`), or any object with
        ``sample(points) -> (d, grad)``.
    samples : points per strand, >= 2.

    Returns
    -------
    GeneratedStyle; strand i grows from root i (point 0 equals the root position exactly).
    Every other point lies at least about 0.5 mm outside the head and the body.
    """
    if not isinstance(params, StyleParams):
        raise ValueError("generate_style: params must be a StyleParams")
    if samples < 2:
        raise ValueError(f"generate_style: samples must be >= 2, got {samples}")
    del head  # the frame is fixed (frame H); geometry comes from sdf and body_sdf
    pos, nrm = _root_arrays(roots)
    rng = np.random.default_rng([int(params.seed) & 0xFFFFFFFF, 0x5EED])
    sc = _scalp(pos, nrm)
    sampler = _Sampler(sdf)
    length = _lengths(params, sc, rng)
    fringe = _fringe_mask(params, sc) & (length > 0)
    comb = _comb(params, sc, fringe, rng)
    lift = _lift(params, sc, fringe)
    gather = _gather(params, sc, fringe, length > 0, sampler, rng)
    flat, counts, valid, tie_arc = _march(
        params, sc, length, comb, lift, fringe, gather, sampler, rng, keep=samples
    )

    r = len(pos)
    grown = np.zeros(r)
    if valid.any():
        seg = np.diff(flat.astype(np.float64), axis=0)
        seglen = np.sqrt(_dot(seg, seg))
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
        labels = _clusters(sc, comb, valid, max(params.clump_count, 240), rng)
        x = _curl(params, x, grown[vi], comb[vi], labels[vi], tie_arc[vi], rng)
        _tip_in(params, x)
        x = _clump(params, x, labels[vi], np.ones(vi.size, dtype=bool))
        y = resample_fixed(x, samples).astype(np.float64)  # even again after curl and clumps
        y[:, 0] = pos[vi]
        tail = y[:, 1:].reshape(-1, 3)
        _face_push(tail, margin=1.0)
        _push_out(tail, sampler, _MIN_CLEARANCE + 0.1)
        y[:, 1:] = tail.reshape(vi.size, samples - 1, 3)
        out[vi] = y.astype(np.float32)
        out[vi, 0] = pos[vi].astype(np.float32)
        seg = np.diff(out[vi].astype(np.float64), axis=1)
        lengths[vi] = np.sqrt(_dot(seg, seg)).sum(axis=1)
    return GeneratedStyle(points=out, valid=valid, length_mm=lengths, params=params.to_dict())


def tie_points(params: StyleParams, roots) -> np.ndarray:
    """Tie points of a style's gather (ponytail, pigtails, bun, half-up), frame H, mm.

    Returns (T, 3) float64: T = 0 without a gather, 2 for pigtails ([right (x < 0), left]).
    """
    if params.gather == "none":
        return np.zeros((0, 3))
    pos, nrm = _root_arrays(roots)
    sc = _scalp(pos, nrm)
    ties = _TIES[params.gather]
    return np.array([_tie_point(sc, a, b, params.tie_offset_mm)[0] for a, b in ties])


def style_names() -> list[str]:
    """Names of the catalogue styles, in catalogue order."""
    return list(CATALOGUE)


# ---------------------------------------------------------------------------------------------
# The catalogue.
# ---------------------------------------------------------------------------------------------


def _catalogue() -> dict[str, StyleParams]:
    """The named base styles (a salon menu); seeds are assigned in order."""
    styles: list[StyleParams] = []

    def add(name: str, base: StyleParams | None = None, **kw) -> StyleParams:
        s = replace(base, name=name, **kw) if base is not None else StyleParams(name=name, **kw)
        styles.append(s)
        return s

    # --- very short and short ---------------------------------------------------------------
    buzz = add("buzz_cut", length_mm=5.0, lift_mm=2.0, gravity=0.0, stiffness_mm=200,
               volume_mm=0.3, hug=0.8, noise=0.2, length_noise=0.1)
    add("buzz_receding", buzz, receding_mm=28.0, bald_crown_mm=0.0)
    crew = add("crew_cut", length_mm=16.0, length_top_mm=14.0, length_fringe_mm=10.0,
               length_sides_mm=-8.0, length_nape_mm=-9.0, length_back_mm=-5.0, lift_mm=4.0,
               lift_top_mm=8.0, gravity=0.15, stiffness_mm=80, volume_mm=1.5, hug=0.5,
               whorl=1.0)
    add("crew_cut_side_part", crew, parting="left", length_top_mm=22.0, lift_top_mm=5.0)
    add("ivy_league", crew, parting="right", length_top_mm=34.0, length_fringe_mm=30.0,
        lift_top_mm=6.0, gravity=0.25, volume_mm=3.0)
    add("caesar_cut", crew, length_mm=20.0, length_top_mm=10.0, length_fringe_mm=6.0,
        flow="forward", flow_weight=1.5, lift_top_mm=3.0, fringe="straight", fringe_y_mm=78.0)
    add("french_crop", crew, length_top_mm=24.0, length_fringe_mm=20.0, flow="forward",
        flow_weight=1.5, fringe="straight", fringe_y_mm=72.0, clump_count=700,
        clump_strength=0.25, lift_top_mm=5.0)
    add("textured_crop", crew, length_mm=22.0, length_top_mm=34.0, length_fringe_mm=24.0,
        flow="forward", flow_weight=1.2, lift_top_mm=10.0, noise=0.8, clump_count=600,
        clump_strength=0.35, gravity=0.25, fringe="straight", fringe_y_mm=66.0)
    add("messy_spiky", crew, length_mm=26.0, length_top_mm=30.0, lift_mm=14.0, lift_top_mm=30.0,
        gravity=0.05, noise=1.2, clump_count=260, clump_strength=0.7, volume_mm=3.0)
    add("side_part_short_left", crew, parting="left", length_mm=30.0, length_top_mm=35.0,
        length_fringe_mm=35.0, length_sides_mm=-14.0, length_nape_mm=-16.0, lift_top_mm=6.0,
        gravity=0.3, volume_mm=4.0, hug=0.7)
    add("side_part_short_right", crew, parting="right", length_mm=30.0, length_top_mm=35.0,
        length_fringe_mm=35.0, length_sides_mm=-14.0, length_nape_mm=-16.0, lift_top_mm=6.0,
        gravity=0.3, volume_mm=4.0, hug=0.7)
    slick = add("slick_back_short", crew, parting="slick_back", length_mm=45.0,
                length_top_mm=45.0, length_fringe_mm=50.0, length_sides_mm=-28.0,
                length_nape_mm=-30.0, length_back_mm=-10.0, lift_mm=2.0, lift_top_mm=3.0,
                gravity=0.3, volume_mm=3.0, hug=1.0, stiffness_mm=70, noise=0.15, comb_mm=50.0)
    add("slick_back_long", slick, length_mm=120.0, length_top_mm=40.0, length_fringe_mm=50.0,
        length_sides_mm=-20.0, length_nape_mm=-10.0, gravity=0.9, stiffness_mm=50,
        volume_mm=5.0, hem_y_mm=-70.0, tip_in_mm=10.0)
    add("quiff", crew, length_mm=18.0, length_top_mm=45.0, length_fringe_mm=85.0,
        length_sides_mm=-8.0, length_nape_mm=-8.0, parting="slick_back", flow_weight=0.5,
        lift_mm=3.0, lift_fringe_mm=40.0, lift_top_mm=8.0, gravity=0.1, volume_mm=10.0,
        stiffness_mm=100, hug=0.8, clump_count=400, clump_strength=0.3, comb_mm=25.0,
        flow_hold=0.9)
    add("pompadour", crew, length_mm=20.0, length_top_mm=65.0, length_fringe_mm=95.0,
        length_sides_mm=-10.0, length_nape_mm=-10.0, parting="slick_back", flow_weight=0.6,
        lift_mm=3.0, lift_fringe_mm=45.0, lift_top_mm=18.0, gravity=0.2, volume_mm=18.0,
        stiffness_mm=110, hug=0.8, comb_mm=30.0, flow_hold=1.0)
    add("undercut_long_top", crew, length_mm=90.0, length_top_mm=50.0, length_fringe_mm=60.0,
        undercut_y_mm=80.0, parting="left", part_x_mm=26.0, gravity=0.9, stiffness_mm=45,
        volume_mm=5.0, lift_top_mm=5.0, hem_y_mm=None)
    add("undercut_slick_back", slick, length_mm=90.0, length_top_mm=20.0, length_fringe_mm=40.0,
        undercut_y_mm=80.0, gravity=0.35, volume_mm=5.0)
    add("undercut_side_part", crew, length_mm=45.0, length_top_mm=20.0, length_fringe_mm=30.0,
        undercut_y_mm=78.0, parting="right", part_x_mm=28.0, gravity=0.4, volume_mm=5.0,
        lift_top_mm=7.0, hug=0.6)
    add("mohawk_strip", crew, length_mm=60.0, length_top_mm=20.0, length_fringe_mm=-10.0,
        length_nape_mm=-20.0, mohawk_halfwidth_mm=22.0, lift_mm=60.0, lift_top_mm=60.0,
        gravity=0.02, stiffness_mm=300, whorl=0.0, flow="back", flow_weight=0.3,
        volume_mm=1.0, hug=0.0, clump_count=120, clump_strength=0.6, noise=0.3)
    add("mohawk_short", crew, length_mm=30.0, length_top_mm=10.0, mohawk_halfwidth_mm=30.0,
        lift_mm=20.0, lift_top_mm=25.0, gravity=0.05, whorl=0.0, volume_mm=1.0, hug=0.0,
        flow="up", flow_weight=1.0,
        clump_count=250, clump_strength=0.4)
    add("faux_hawk", crew, length_mm=12.0, length_top_mm=45.0, length_fringe_mm=40.0,
        length_sides_mm=-4.0, lift_mm=3.0, lift_top_mm=12.0, gravity=0.05, whorl=0.1,
        flow="up", flow_weight=1.6, clump_count=400, clump_strength=0.4, volume_mm=2.0,
        comb_mm=15.0, flow_hold=0.7)
    add("receding_short", crew, receding_mm=32.0, length_top_mm=8.0, parting="none",
        flow="back", flow_weight=0.6)
    add("receding_crown_bald", crew, receding_mm=40.0, bald_crown_mm=48.0, length_mm=14.0,
        length_top_mm=4.0, flow="back", flow_weight=0.5)
    add("shaved_side_long", StyleParams(), length_mm=170.0, length_sides_mm=-30.0,
        shaved_side="right", shave_y_mm=118.0, parting="none", flow="left", flow_weight=2.5,
        whorl=0.2,
        gravity=1.1, stiffness_mm=40, volume_mm=5.0, hem_y_mm=-110.0)
    # --- curly / coily short ----------------------------------------------------------------
    add("short_curly", crew, length_mm=30.0, length_top_mm=20.0, length_fringe_mm=10.0,
        length_sides_mm=-10.0, length_nape_mm=-12.0, lift_mm=10.0, lift_top_mm=14.0,
        gravity=0.2, volume_mm=6.0, curl_radius_mm=4.5, curl_pitch_mm=14.0, curl_start_mm=3.0,
        clump_count=500, clump_strength=0.45)
    add("coily_short", crew, length_mm=16.0, length_top_mm=6.0, length_fringe_mm=0.0,
        length_sides_mm=-4.0, length_nape_mm=-6.0, lift_mm=25.0, lift_top_mm=25.0,
        gravity=0.02, volume_mm=2.0, curl_radius_mm=2.2, curl_pitch_mm=5.0, curl_start_mm=1.0,
        curl_growth=0.2, clump_count=900, clump_strength=0.35, hug=0.0, whorl=0.1)
    afro = add("afro", crew, length_mm=80.0, length_top_mm=25.0, length_fringe_mm=-25.0,
               length_sides_mm=-5.0, length_nape_mm=-35.0, lift_mm=60.0, lift_top_mm=80.0,
               gravity=0.12, stiffness_mm=90, volume_mm=4.0, hug=0.0, whorl=0.0,
               curl_radius_mm=3.5, curl_pitch_mm=8.0, curl_start_mm=2.0, curl_growth=0.3,
               clump_count=900, clump_strength=0.35, noise=0.5)
    add("afro_large", afro, length_mm=105.0, length_top_mm=30.0, length_fringe_mm=-30.0,
        length_nape_mm=-50.0, curl_radius_mm=4.0, curl_pitch_mm=9.0)
    # --- ear length, bobs, lobs ------------------------------------------------------------
    ear = StyleParams(length_mm=160.0, length_nape_mm=-20.0, hem_y_mm=-15.0, gravity=1.0,
                      stiffness_mm=40.0, volume_mm=5.0, hug=0.6)
    add("bowl_cut", ear, fringe="straight", fringe_y_mm=55.0, parting="none", whorl=0.8)
    add("ear_length_centre_part", ear, parting="centre", hem_y_mm=-25.0, volume_mm=6.0)
    add("ear_length_side_part_wavy", ear, parting="left", hem_y_mm=-25.0, curl_radius_mm=4.0,
        curl_pitch_mm=45.0, clump_count=300, clump_strength=0.3)
    pixie = add("pixie", crew, length_mm=40.0, length_top_mm=40.0, length_fringe_mm=55.0,
                length_sides_mm=-20.0, length_nape_mm=-26.0, length_back_mm=-10.0,
                parting="left", part_x_mm=30.0, fringe="side_swept", fringe_side="right",
                fringe_y_mm=48.0, gravity=0.5, stiffness_mm=50, volume_mm=5.0, lift_top_mm=8.0,
                hug=0.7, clump_count=350, clump_strength=0.3)
    add("pixie_curly", pixie, fringe="none", length_top_mm=30.0, curl_radius_mm=5.0,
        curl_pitch_mm=16.0, curl_start_mm=6.0, clump_count=450, clump_strength=0.45,
        lift_top_mm=12.0, volume_mm=8.0)
    bob = StyleParams(length_mm=300.0, length_nape_mm=-40.0, hem_y_mm=-95.0, gravity=1.1,
                      stiffness_mm=38.0, volume_mm=6.0, hug=0.6, parting="centre", tip_in_mm=10.0,
                      clump_count=260, clump_strength=0.2)
    add("bob_chin", bob)
    add("bob_chin_fringe", bob, fringe="straight", parting="none")
    add("bob_chin_fringe_wavy", bob, fringe="straight", parting="none", curl_radius_mm=5.0,
        curl_pitch_mm=50.0, volume_mm=8.0, clump_strength=0.3)
    add("bob_chin_side_part", bob, parting="right", part_x_mm=34.0)
    add("bob_asymmetric", bob, parting="left", part_x_mm=34.0, hem_y_mm=-80.0, hem_tilt=0.35)
    add("bob_a_line", bob, hem_y_mm=-80.0, hem_front_mm=45.0, length_nape_mm=-120.0)
    add("bob_stacked_short_nape", bob, hem_y_mm=-75.0, hem_front_mm=25.0,
        length_nape_mm=-230.0, length_back_mm=-140.0, parting="left", volume_mm=8.0)
    add("bob_curly", bob, hem_y_mm=-80.0, curl_radius_mm=7.0, curl_pitch_mm=24.0,
        curl_start_mm=12.0, volume_mm=10.0, clump_count=400, clump_strength=0.45)
    add("bob_side_swept_fringe", bob, parting="left", fringe="side_swept", fringe_side="right")
    lob = replace(bob, length_mm=340.0, hem_y_mm=-160.0)
    add("lob_centre_part", lob)
    add("lob_wavy_side_part", lob, parting="left", curl_radius_mm=6.0, curl_pitch_mm=55.0,
        volume_mm=8.0, clump_strength=0.3)
    add("lob_curtain_fringe", lob, fringe="curtain", fringe_y_mm=52.0)
    # --- shoulder length --------------------------------------------------------------------
    sh = StyleParams(length_mm=360.0, length_nape_mm=-30.0, hem_y_mm=-215.0, gravity=1.2,
                     stiffness_mm=36.0, volume_mm=7.0, hug=0.6, parting="centre",
                     clump_count=300, clump_strength=0.2)
    add("shoulder_straight_centre", sh)
    add("shoulder_straight_curtain_fringe", sh, fringe="curtain")
    add("shoulder_blunt_fringe", sh, fringe="straight", parting="none")
    add("shoulder_wavy_side_part", sh, parting="left", curl_radius_mm=6.0, curl_pitch_mm=60.0,
        volume_mm=9.0, clump_strength=0.3)
    add("shoulder_curly", sh, curl_radius_mm=9.0, curl_pitch_mm=26.0, curl_start_mm=20.0,
        volume_mm=14.0, clump_count=450, clump_strength=0.45, hem_y_mm=-190.0,
        gravity=0.9, lift_mm=8.0)
    add("shoulder_layered", sh, length_top_mm=-120.0, length_fringe_mm=-150.0,
        length_crown_mm=-60.0, hem_y_mm=-240.0, length_mm=330.0, volume_mm=10.0,
        parting="right", clump_strength=0.35)
    # --- long -------------------------------------------------------------------------------
    lg = StyleParams(length_mm=560.0, length_nape_mm=-20.0, hem_y_mm=-340.0, gravity=1.3,
                     stiffness_mm=35.0, volume_mm=7.0, hug=0.6, parting="centre",
                     clump_count=320, clump_strength=0.2)
    add("long_straight_centre", lg)
    add("long_straight_side_part", lg, parting="left", part_x_mm=36.0)
    add("long_layered", lg, length_top_mm=-220.0, length_fringe_mm=-260.0,
        length_crown_mm=-120.0, length_sides_mm=-80.0, hem_y_mm=None, hem_v_mm=0.0,
        volume_mm=10.0, clump_strength=0.35, parting="right")
    add("long_wavy_side_part", lg, parting="right", curl_radius_mm=7.0, curl_pitch_mm=70.0,
        volume_mm=10.0, clump_strength=0.35, curl_growth=0.8)
    add("long_wavy_centre", lg, curl_radius_mm=6.0, curl_pitch_mm=60.0, volume_mm=9.0,
        clump_strength=0.35)
    add("long_curly", lg, curl_radius_mm=9.0, curl_pitch_mm=28.0, curl_start_mm=30.0,
        volume_mm=16.0, clump_count=500, clump_strength=0.5, gravity=1.0, hem_y_mm=-300.0)
    add("long_coily", lg, length_mm=420.0, hem_y_mm=-230.0, curl_radius_mm=4.0,
        curl_pitch_mm=9.0, curl_start_mm=8.0, volume_mm=18.0, lift_mm=12.0, gravity=0.8,
        clump_count=700, clump_strength=0.4, parting="centre")
    add("ringlets", lg, length_mm=480.0, hem_y_mm=-260.0, curl_radius_mm=7.0,
        curl_pitch_mm=22.0, curl_start_mm=40.0, curl_growth=0.4, curl_phase_shared=1.0,
        clump_count=180, clump_strength=0.85, clump_ramp=0.3, volume_mm=10.0)
    add("long_blunt_fringe", lg, fringe="straight", parting="none")
    add("long_curtain_fringe", lg, fringe="curtain")
    add("long_side_swept_fringe", lg, parting="left", fringe="side_swept",
        fringe_side="right")
    add("long_slick_back", lg, parting="slick_back", hug=1.0, volume_mm=4.0, comb_mm=50.0)
    add("long_voluminous", lg, volume_mm=20.0, lift_mm=10.0, lift_top_mm=14.0, hug=0.2,
        curl_radius_mm=5.0, curl_pitch_mm=80.0, parting="left", clump_strength=0.3)
    add("long_sleek_flat", lg, volume_mm=2.0, hug=1.2, lift_mm=1.5, noise=0.1,
        clump_strength=0.1)
    add("mid_back_straight", lg, length_mm=680.0, hem_y_mm=-440.0)
    add("mid_back_wavy_side_part", lg, length_mm=680.0, hem_y_mm=-440.0, parting="left",
        curl_radius_mm=7.0, curl_pitch_mm=75.0, clump_strength=0.35, volume_mm=9.0)
    add("waist_straight", lg, length_mm=860.0, hem_y_mm=-560.0, hem_v_mm=20.0)
    add("waist_wavy", lg, length_mm=860.0, hem_y_mm=-560.0, curl_radius_mm=7.0,
        curl_pitch_mm=80.0, clump_strength=0.35, volume_mm=9.0)
    # --- gathers ----------------------------------------------------------------------------
    pony = StyleParams(length_mm=400.0, gravity=1.2, stiffness_mm=35.0, volume_mm=2.0,
                       hug=0.8, gather="ponytail_high", tail_length_mm=300.0,
                       clump_count=260, clump_strength=0.25)
    add("ponytail_high", pony)
    add("ponytail_high_curly", pony, curl_radius_mm=8.0, curl_pitch_mm=26.0, curl_start_mm=0.0,
        clump_count=400, clump_strength=0.5, tail_flare=2.0)
    add("ponytail_high_fringe", pony, fringe="straight", length_fringe_mm=0.0)
    add("ponytail_low", pony, gather="ponytail_low", tail_length_mm=260.0)
    add("ponytail_low_curtain_fringe", pony, gather="ponytail_low", fringe="curtain",
        tail_length_mm=260.0)
    add("ponytail_side", pony, gather="ponytail_side", tail_length_mm=260.0)
    add("pigtails", pony, gather="pigtails", tail_length_mm=230.0, tail_flare=0.8)
    add("pigtails_curly", pony, gather="pigtails", tail_length_mm=180.0, curl_radius_mm=6.0,
        curl_pitch_mm=20.0, clump_count=420, clump_strength=0.5, tail_flare=1.5)
    add("bun_top", pony, gather="bun_top", tail_length_mm=360.0, tie_offset_mm=14.0)
    add("bun_top_fringe", pony, gather="bun_top", tail_length_mm=360.0, tie_offset_mm=14.0,
        fringe="straight")
    add("bun_low", pony, gather="bun_low", tail_length_mm=330.0, tie_offset_mm=14.0)
    hu = replace(lg, gather="half_up", tail_length_mm=380.0, gather_split_y_mm=60.0)
    add("half_up", hu)
    add("half_up_wavy", hu, curl_radius_mm=6.0, curl_pitch_mm=60.0, clump_strength=0.35)
    return {s.name: replace(s, seed=i + 1) for i, s in enumerate(styles)}


CATALOGUE: dict[str, StyleParams] = _catalogue()
