"""Style parameters (:class:`StyleParams`), their allowed values and the grown result."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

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
