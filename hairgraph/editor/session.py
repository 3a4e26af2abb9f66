"""One editing session on one graph: the loaded inputs, the strokes, their retrieval, the
preview, Save and Cook. The web layer (:mod:`hairgraph.editor.app`) only validates requests
and calls this.

Thread safety: edits and retrieval run under one lock (they are short); the preview under
another, on a snapshot of the strokes, so a slow preview never blocks drawing.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import DataError
from .history import History, Stroke, svg_rounded
from .matcher import Match

#: Points sent per matched strand for the page to draw.
STRAND_POINTS_SHOWN = 64


@dataclass(frozen=True)
class Photo:
    """What the page draws under the strokes: (H, W, 3) uint8 photo, (H, W, 4) uint8 mask
    outline and head-pose layers (None when the graph has none)."""

    rgb: np.ndarray
    mask: np.ndarray | None
    pose: np.ndarray | None


class EditSession:
    """Strokes drawn over one graph's photo, retrieved and previewed as the graph would.

    Parameters
    ----------
    graph_path : the graph file.   params : its ``-p`` values.   cache_dir : None = default.
    log : ``log(text)`` for start-up messages.
    """

    def __init__(self, graph_path: Path, params: dict[str, str] | None = None,
                 cache_dir: Path | None = None, log=print) -> None:
        from .startup import load_session_inputs

        self.graph_path, self.params, self.cache_dir = Path(graph_path), params or {}, cache_dir
        self.log = log
        inputs = load_session_inputs(self.graph_path, self.params, cache_dir, log)
        self.parts, self.matcher, self.preview_builder = (inputs.parts, inputs.matcher,
                                                          inputs.preview)
        self.photo, self.head_views, self.spacing = inputs.photo, inputs.head_views, inputs.spacing
        self.notes: list[str] = inputs.notes
        self.image_size = tuple(inputs.camera.image_size)
        self.camera = inputs.camera
        self._lock, self._preview_lock = threading.RLock(), threading.Lock()
        self._preview: tuple[int, dict] | None = None
        self.preview_3d: dict = {}  # the last preview's strands for the WebGL view
        self.cook = None
        #: Seconds the last edit's retrieval took: the new stroke's ranking, NearestExample's
        #: distances and the near-tie preference of every stroke (memoised parts are free).
        self.retrieval_seconds = 0.0
        self.history, self._matches = self._start_with(inputs.initial)
        from_file = bool(inputs.initial) and self.parts.strokes_method == "file"
        self.saved_version: int | None = self.history.version if from_file else None

    def _start_with(self, strokes: list[Stroke]) -> tuple[History, list[Match]]:
        """The strokes file's strokes as the first state (not undoable), or none when
        retrieval refuses one of them (said in the notes)."""
        try:
            return History(strokes), self._match_all(strokes)
        except DataError as exc:
            self.notes.append(f"{self.parts.strokes_path}: {exc}; starting with no strokes")
            return History(), []

    # -- strokes ---------------------------------------------------------------------------
    def _prepared(self, strokes) -> list[np.ndarray]:
        """Every stroke as the Strokes node prepares it (all at once, as it does)."""
        from hairgraph.hair.strokes import prepare_strokes

        if not strokes:
            return []
        return prepare_strokes([s.points for s in strokes], spacing_px=self.spacing,
                               source="editor")

    def _match_all(self, strokes) -> list[Match]:
        """Every stroke ranked as the graph's Retrieve ranks it; with its ``prefer`` input
        the near-ties then go to NearestExample's choice over all the strokes (which is also
        the preview's fallback label, kept in ``self.nearest``)."""
        names = self.matcher.names
        out, prepared = [], self._prepared(strokes)
        for k, (s, p) in enumerate(zip(strokes, prepared, strict=True)):
            pin = names.index(s.pin) if s.pin is not None else None
            out.append(self.matcher.match(p, pin, k + 1))
        # After the rankings, not beside them: a new stroke's bounds then start from its
        # ranking's coarse pass, and the ranking has both cores (measured in the session: a
        # 131-point stroke ranked in 51-63 ms beside the choice, 32 ms alone).
        uses = self.parts.prefer or self.parts.fallback
        self.nearest = self.matcher.nearest(prepared) if uses and prepared else None
        if self.parts.prefer and self.nearest is not None:
            out = [m if s.pin is not None else self.matcher.prefer(m, p, self.nearest)
                   for s, m, p in zip(strokes, out, prepared, strict=True)]
        return out

    def _apply(self, edit) -> None:
        """Run ``edit`` on the history, then retrieve; undone when retrieval refuses."""
        with self._lock:
            before = self.history.checkpoint()
            edit()
            start = time.perf_counter()
            try:
                self._matches = self._match_all(self.history.current)
            except DataError:
                self.history.restore(before)
                raise
            self.retrieval_seconds = time.perf_counter() - start
            ranked = [m.seconds for m in self._matches if m.seconds > 0]
            self.log(f"hairgraph edit: {len(self._matches)} strokes retrieved in "
                     f"{1000 * self.retrieval_seconds:.0f} ms"
                     + (f" (ranking the new stroke {1000 * ranked[-1]:.0f} ms)" if ranked
                        else ""))

    def add_stroke(self, points) -> dict:
        """Add a stroke (raw (m, 2) px, root first, already validated by the web layer)."""
        self._apply(lambda: self.history.add(Stroke(svg_rounded(points))))
        return self.state()

    def delete_stroke(self, index: int) -> dict:
        self._check_index(index)
        self._apply(lambda: self.history.delete(index))
        return self.state()

    def pin_stroke(self, index: int, example: str | None) -> dict:
        self._check_index(index)
        if example is not None and example not in self.matcher.names:
            raise DataError(f"no example named {example!r} in the database", field="example")
        self._apply(lambda: self.history.pin(index, example))
        return self.state()

    def undo(self) -> dict:
        self._apply(self.history.undo)
        return self.state()

    def redo(self) -> dict:
        self._apply(self.history.redo)
        return self.state()

    def _check_index(self, index: int) -> None:
        if not 0 <= index < len(self.history.current):
            raise DataError(f"no stroke {index + 1} (there are {len(self.history.current)})",
                            field="index")

    # -- state -----------------------------------------------------------------------------
    def state(self) -> dict:
        """JSON for the page: strokes with their matches, what can be undone, notes."""
        from hairgraph.palette import label_colors

        from .render import srgb8

        with self._lock:
            strokes, matches = self.history.current, list(self._matches)
            names = self.matcher.names
            items = []
            for k, (s, m) in enumerate(zip(strokes, matches, strict=True)):
                best = m.ranked[0]
                options = m.ranked if s.pin is None else self._unpinned(k, strokes)
                uv = self.matcher.strand_uv(best.example, best.strand)
                step = max(1, len(uv) // STRAND_POINTS_SHOWN)
                items.append({
                    "points": s.points.tolist(), "pin": s.pin,
                    "example": names[best.example], "example_index": int(best.example),
                    "strand": int(best.strand), "distance_px": round(best.distance, 4),
                    "retrieve_ms": round(1000 * m.seconds, 2),
                    "color": "#" + bytes(srgb8(label_colors(
                        np.array([best.example])))[0].tolist()).hex(),
                    "strand_uv": np.round(uv[::step], 2).tolist(),
                    "candidates": [{"example": names[c.example], "distance_px":
                                    round(c.distance, 4)} for c in options]})
            return {"version": self.history.version, "strokes": items,
                    "can_undo": self.history.can_undo, "can_redo": self.history.can_redo,
                    "saved": self.saved_version == self.history.version,
                    "retrieval_ms": round(1000 * self.retrieval_seconds, 1),
                    "save_path": self._save_default(), "image_size": list(self.image_size),
                    "notes": self.notes, "examples": names}

    def _unpinned(self, k: int, strokes) -> tuple:
        """Stroke ``k``'s ranking without its pin (the examples it may be pinned to)."""
        prepared = self._prepared(strokes)[k]
        try:
            return self.matcher.match(prepared, None, k + 1).ranked
        except DataError:
            return ()

    def _save_default(self) -> str | None:
        path = self.parts.strokes_path
        folder = self.parts.folder.resolve()
        if path is None or not path.resolve().is_relative_to(folder):
            return None
        return str(path.resolve().relative_to(folder))

    def retrieval(self, strokes=None, matches=None):
        """The :class:`~hairgraph.artifacts.retrieval.Retrieval` of the current strokes, as
        Retrieve writes it (its own :func:`~hairgraph_nodes.retrieve.retrieval_of`)."""
        from hairgraph_nodes.retrieve import retrieval_of

        with self._lock:
            strokes = self.history.current if strokes is None else strokes
            matches = self._matches if matches is None else matches
            prepared = self._prepared(strokes)
        pins = {k for k, s in enumerate(strokes) if s.pin is not None}
        return retrieval_of({k: m.ranked for k, m in enumerate(matches)}, prepared,
                            self.matcher.db, pins)

    # -- preview, save, cook ---------------------------------------------------------------
    def preview(self) -> dict:
        """The preview of the current strokes: ``{"version", "front", "side", "back" (PNG
        bytes), "seconds"}``; computed once per version."""
        from .previewing import render_preview

        with self._preview_lock:
            with self._lock:
                version, strokes = self.history.version, self.history.current
                matches = list(self._matches)
            if self._preview is not None and self._preview[0] == version:
                return self._preview[1]
            start = time.perf_counter()
            result, self.preview_3d = render_preview(
                self, self.retrieval(strokes, matches) if strokes else None)
            result.update(version=version, seconds=round(time.perf_counter() - start, 3))
            self.preview_3d["version"] = version
            self._preview = (version, result)
            return result

    def save(self, relative: str | None) -> Path:
        """Write the strokes as SVG at ``relative`` (inside the graph's folder; default the
        Strokes node's file), atomically. :class:`~hairgraph.errors.DataError` for a path
        outside the folder or no strokes."""
        from hairgraph.atomic import atomic_write_text
        from hairgraph.hair.strokes import strokes_to_svg

        from .paths import confined_path

        target = relative if relative is not None else self._save_default()
        if target is None and self.parts.strokes_path is None:
            raise DataError("the graph's Strokes node names no file (method auto): name an "
                            ".svg file inside the graph's folder to save to", field="path")
        if target is None:
            raise DataError(f"the graph's strokes file {self.parts.strokes_path} is not inside "
                            f"the graph's folder {self.parts.folder}: name a file inside it",
                            field="path")
        path = confined_path(self.parts.folder, target)
        with self._lock:
            strokes, version = self.history.current, self.history.version
            if not strokes:
                raise DataError("there are no strokes to save", field="strokes")
            atomic_write_text(path, strokes_to_svg([s.points for s in strokes],
                                                   self.image_size))
            if path.resolve() == (self.parts.strokes_path or Path()).resolve():
                self.saved_version = version
        return path

    def start_cook(self) -> dict:
        """Save to the Strokes node's file, then cook the whole graph in the background."""
        from .cooking import CookJob

        if self.cook is not None and self.cook.running:
            raise DataError("a cook is already running", field="cook")
        self.save(None)
        self.cook = CookJob(self)
        self.cook.start()
        return self.cook.status()
