"""The editor's strokes with undo and redo: a list of immutable snapshots.

A stroke is its raw points as the page drew them, rounded to the 0.01 px the SVG keeps
(:func:`hairgraph.hair.strokes.strokes_to_svg` writes two decimals), so a stroke retrieved
in the editor and the same stroke read back from the saved SVG are the same numbers; and an
optional pin (an example name, Retrieve's ``pin``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

#: Undo steps kept.
MAX_UNDO = 200


@dataclass(frozen=True)
class Stroke:
    """Raw points ``(m, 2)`` float64 px (root first), read-only; ``pin`` an example or None."""

    points: np.ndarray
    pin: str | None = None


def svg_rounded(points) -> np.ndarray:
    """Points rounded as ``strokes_to_svg`` writes them (``%.2f``) and the SVG reader parses
    them back, consecutive repeats dropped as that reader drops them: (m', 2) float64,
    read-only."""
    p = np.array([[float(f"{u:.2f}"), float(f"{v:.2f}")]
                  for u, v in np.asarray(points, np.float64)], dtype=np.float64).reshape(-1, 2)
    if len(p) > 1:
        p = p[np.r_[True, np.any(p[1:] != p[:-1], axis=1)]]
    p.setflags(write=False)
    return p


class History:
    """Snapshots of the stroke list; every edit makes a new one and clears the redo list."""

    def __init__(self, strokes: list[Stroke] | None = None) -> None:
        self._undo: list[tuple[Stroke, ...]] = []
        self._redo: list[tuple[Stroke, ...]] = []
        self.current: tuple[Stroke, ...] = tuple(strokes or ())
        self.version = 0  # bumped on every change: the page matches previews to it

    def _push(self, strokes: tuple[Stroke, ...]) -> None:
        self._undo = (self._undo + [self.current])[-MAX_UNDO:]
        self._redo.clear()
        self.current = strokes
        self.version += 1

    def add(self, stroke: Stroke) -> None:
        self._push(self.current + (stroke,))

    def delete(self, index: int) -> None:
        self._push(self.current[:index] + self.current[index + 1:])

    def pin(self, index: int, example: str | None) -> None:
        strokes = list(self.current)
        strokes[index] = replace(strokes[index], pin=example)
        self._push(tuple(strokes))

    def checkpoint(self) -> tuple:
        """Everything :meth:`restore` needs to take back the edits made after this call."""
        return list(self._undo), list(self._redo), self.current, self.version

    def restore(self, checkpoint: tuple) -> None:
        undo, redo, self.current, self.version = checkpoint
        self._undo, self._redo = list(undo), list(redo)

    @property
    def can_undo(self) -> bool:
        return bool(self._undo)

    @property
    def can_redo(self) -> bool:
        return bool(self._redo)

    def undo(self) -> bool:
        if not self._undo:
            return False
        self._redo.append(self.current)
        self.current = self._undo.pop()
        self.version += 1
        return True

    def redo(self) -> bool:
        if not self._redo:
            return False
        self._undo.append(self.current)
        self.current = self._redo.pop()
        self.version += 1
        return True
