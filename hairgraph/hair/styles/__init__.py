"""Procedural hairstyles: a groomer's parameters grown into strands on the standard roots.

The database source that replaces the paper's 343 artist hairstyles (HAIRSTYLES.md). A style is
a :class:`StyleParams` of readable numbers (lengths per scalp region in mm, parting, flow, lift,
gravity, curl, clumping, gathers, fringe); :func:`generate_style` grows one strand per root.

Frame H, millimetres: +y up, +z out of the face, +x toward the subject's left, x = 0 the
symmetry plane. "left"/"right" always mean the subject's left (+x) / right (-x).

Growth (HAIRSTYLES.md "Growing a strand"; all strands march in step, in a compiled loop):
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

Modules, one job each: ``params`` (StyleParams, GeneratedStyle), ``scalp`` (roots, regions,
tie points), ``cuts`` (lengths, hard regions, hems), ``comb`` (parting, flow, whorl, lift),
``fringes``, ``gathers`` (ponytails, pigtails, buns, half-up), ``march`` (the growth core),
``curls`` (curls, coils, waves, tips, clumps), ``collide`` (head, body, face), ``catalogue``
and ``generate`` (the entry points).
"""


from .catalogue import CATALOGUE
from .collide import SdfSampler, body_sampler
from .generate import generate_style, style_names, tie_points
from .params import FLOWS, FRINGES, GATHERS, PARTINGS, REGIONS, GeneratedStyle, StyleParams
from .scalp import region_weights

__all__ = [
    "CATALOGUE",
    "FLOWS",
    "FRINGES",
    "GATHERS",
    "PARTINGS",
    "REGIONS",
    "GeneratedStyle",
    "SdfSampler",
    "StyleParams",
    "body_sampler",
    "generate_style",
    "region_weights",
    "style_names",
    "tie_points",
]
