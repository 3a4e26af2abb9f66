"""The fidelity benchmark's cases: held-out style x view x stroke count (ALGORITHMS §10.1).

Every held-out style (:mod:`hairgraph.fidelity.split`) is seen at yaw 0°, 30° and 60° and in
one pitched view, with 3, 6 and 12 strokes traced from its own visible strands (the first
3 and 6 of the 12, see ChooseStrokes), and once with automatic strokes; its hair
colour and light come from a fixed list cycled over the styles, so the photos vary but a
case is the same every run. A case is cooked by ``pipelines/fidelity.yaml`` with the
:meth:`Case.params` as ``-p`` values.
"""

from __future__ import annotations

from dataclasses import dataclass

from hairgraph.fidelity.split import held_out_names

#: (yaw, pitch) degrees of every style's views.
VIEWS = ((0.0, 0.0), (30.0, 0.0), (60.0, 0.0), (20.0, -15.0))
STROKE_COUNTS = (3, 6, 12)
#: Linear RGB hair albedos: medium brown, near black, dark blonde, auburn.
HAIR_COLORS = ((0.23, 0.14, 0.08), (0.05, 0.04, 0.035), (0.45, 0.33, 0.18),
               (0.33, 0.10, 0.05))
#: Light directions (camera frame x right, y down; z = -0.76, toward the camera): upper
#: left, upper right, above, left.
LIGHTS = ((-0.35, -0.55), (0.45, -0.5), (0.0, -0.7), (-0.65, -0.1))


@dataclass(frozen=True)
class Case:
    """One benchmark case."""

    style: str
    yaw: float
    pitch: float
    strokes: int
    color: tuple[float, float, float]
    light: tuple[float, float]
    auto: bool = False

    @property
    def id(self) -> str:
        """A folder-safe name, e.g. ``quiff_y30_p0_s6`` (``..._sauto``: automatic strokes)."""
        return f"{self.style}_y{self.yaw:g}_p{self.pitch:g}_s{self.stroke_label}"

    @property
    def stroke_label(self) -> str:
        """The stroke count, or ``auto``."""
        return "auto" if self.auto else str(self.strokes)

    def params(self, database: str) -> dict[str, str]:
        """The ``-p`` values of ``pipelines/fidelity.yaml``."""
        r, g, b = self.color
        x, y = self.light
        return {"database": database, "style": self.style, "yaw": f"{self.yaw:g}",
                "pitch": f"{self.pitch:g}", "strokes": str(self.strokes), "seed": "0",
                "hair_r": f"{r:g}", "hair_g": f"{g:g}", "hair_b": f"{b:g}",
                "light_x": f"{x:g}", "light_y": f"{y:g}", "auto": str(self.auto).lower()}


def all_cases() -> list[Case]:
    """The whole matrix: every held-out style x :data:`VIEWS` x :data:`STROKE_COUNTS`."""
    out = []
    for k, style in enumerate(held_out_names()):
        color, light = HAIR_COLORS[k % len(HAIR_COLORS)], LIGHTS[k % len(LIGHTS)]
        for yaw, pitch in VIEWS:
            out += [Case(style, yaw, pitch, n, color, light) for n in STROKE_COUNTS]
    return out


def auto_cases() -> list[Case]:
    """Every view of :func:`all_cases` once more with automatic strokes (Strokes method auto
    on the photo alone; issue "editor and automatic strokes")."""
    from dataclasses import replace

    top = max(STROKE_COUNTS)
    return [replace(c, auto=True) for c in all_cases() if c.strokes == top]


def quick_cases() -> list[Case]:
    """Three cases for ``--quick``: a short, a medium and a long style, 12 strokes each, at
    yaw 0°, 30° and 60°."""
    picks = (("quiff", 0.0), ("bob_chin_fringe", 30.0), ("long_wavy_centre", 60.0))
    by = {(c.style, c.yaw, c.pitch, c.strokes): c for c in all_cases()}
    return [by[(style, yaw, 0.0, 12)] for style, yaw in picks]
