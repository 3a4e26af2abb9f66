"""Start-up of an editing session: load the graph, cook what the editor needs through the
cache, and build what stays in memory (projected database, example fields, head views)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DataError
from .graph_parts import EditorGraph, find_parts
from .history import Stroke, svg_rounded

#: Colour of the hair-mask outline (sRGB) and of the head-pose layer's alpha threshold.
MASK_RGB = (255, 40, 160)


@dataclass(eq=False)
class SessionInputs:
    """What :class:`~hairgraph.editor.session.EditSession` is built from."""

    parts: EditorGraph
    camera: object
    matcher: object
    preview: object
    photo: object
    head_views: object
    spacing: float
    initial: list[Stroke] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def load_session_inputs(graph_path: Path, params: dict, cache_dir: Path | None,
                        log) -> SessionInputs:
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph
    from hairgraph.progress import make_reporter

    from .loader import cook_upstream, node_context, read_output
    from .matcher import StrokeMatcher
    from .preview import PreviewBuilder
    from .render import HeadViews
    from .session import Photo

    graph = load_graph(graph_path, params)
    parts = find_parts(graph)
    cooker = Cooker(graph, cache_dir=cache_dir, reporter=make_reporter("auto"))
    log(f"hairgraph edit: cooking what the editor needs ({', '.join(parts.upstream())}; "
        "cached results are reused)")
    cook_upstream(parts, cooker)
    db, camera = read_output(cooker, parts.database), read_output(cooker, parts.camera)
    log("hairgraph edit: projecting the database through the photo's camera")
    ret = node_context(cooker, parts.retrieve, {"database": db, "camera": camera},
                       ("database", "camera"))
    matcher = StrokeMatcher(ret)
    matcher.start_warm_up(log)  # every example's full-resolution projection, in the background
    spec = graph.nodes
    combine = dict(spec[parts.combine].params) if parts.combine else {}
    grow = dict(spec[parts.grow].params) if parts.grow else {}
    from hairgraph_nodes.grow import PREVIEW_STRIDE

    preview = PreviewBuilder(ret, db, combine, grow, PREVIEW_STRIDE, strands=matcher.strands)
    head = preview.head
    notes = _notes(parts)
    photo = Photo(_photo_rgb(cooker, parts, camera), _mask_layer(cooker, parts, notes),
                  _pose_layer(camera, head))
    return SessionInputs(
        parts=parts, camera=camera, matcher=matcher, preview=preview, photo=photo,
        head_views=HeadViews(head.vertices, head.faces), spacing=float(
            spec[parts.strokes].params.get("spacing", 5.0)),
        initial=_initial_strokes(parts, cooker, camera, _pins(spec[parts.retrieve].params),
                                 notes),
        notes=notes)


def _notes(parts: EditorGraph) -> list[str]:
    notes = []
    if parts.strokes_method != "file":
        notes.append(f"the graph's Strokes node '{parts.strokes}' has method "
                     f"'{parts.strokes_method}': it proposes its own strokes and does not read "
                     "the ones drawn here (shown as a starting set). Save them to an .svg in "
                     "the graph's folder and point the node's path at it (method file).")
    if parts.combine is None or parts.grow is None:
        notes.append("the graph has no Combine -> Grow after Retrieve: the preview uses "
                     "their default params")
    return notes


def _photo_rgb(cooker, parts: EditorGraph, camera) -> np.ndarray:
    from hairgraph.image_io import to_display_rgb

    from .loader import read_output

    w, h = camera.image_size
    if parts.image is None:
        return np.full((h, w, 3), 235, np.uint8)
    return np.ascontiguousarray(to_display_rgb(read_output(cooker, parts.image)))


def _mask_layer(cooker, parts: EditorGraph, notes: list[str]) -> np.ndarray | None:
    """The hair mask's outline on a transparent (H, W, 4) uint8 layer (a light tint inside)."""
    import cv2

    from .loader import read_output

    if parts.mask is None:
        return None
    if parts.depends_on_strokes(parts.mask[0]):
        notes.append(f"the hair mask ('{parts.mask[0]}') is made from the strokes: its "
                     "outline shows after a Cook")
        return None
    mask = np.asarray(read_output(cooker, parts.mask), bool)
    out = np.zeros(mask.shape + (4,), np.uint8)
    out[mask] = MASK_RGB + (40,)
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST,
                                   cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(out, contours, -1, MASK_RGB + (255,), max(1, mask.shape[1] // 400),
                     cv2.LINE_AA)
    return out


def _pose_layer(camera, head) -> np.ndarray:
    """The posed head (silhouette and landmarks, as HeadPose draws them) on a transparent
    (H, W, 4) uint8 layer."""
    from hairgraph.hair.pose_overlay import pose_overlay

    w, h = camera.image_size
    drawn = pose_overlay(np.zeros((h, w, 3), np.uint8), camera, head.vertices, head.faces,
                         head.landmarks)
    alpha = drawn.max(axis=2)
    return np.dstack([drawn, np.where(alpha > 0, 255, 0).astype(np.uint8)])


def _pins(retrieve_params: dict) -> dict[int, str]:
    from hairgraph_nodes.retrieve import parse_pins

    return parse_pins(retrieve_params.get("pin") or [])


def _auto_strokes(parts: EditorGraph, cooker, notes: list[str]) -> list[Stroke]:
    """The strokes a Strokes node with method auto proposes (cooked through the cache)."""
    from .loader import read_output

    try:
        if not cooker.is_cached(parts.strokes):
            cooker.run(None, target=parts.strokes)
        proposed = read_output(cooker, (parts.strokes, "strokes")).strokes
    except DataError as exc:
        notes.append(f"the automatic strokes could not be made ({exc}): starting empty")
        return []
    return [Stroke(svg_rounded(p)) for p in proposed]


def _initial_strokes(parts: EditorGraph, cooker, camera, pins: dict[int, str],
                     notes: list[str]) -> list[Stroke]:
    """The strokes of the graph's strokes file as a starting set (none when it is missing
    or not an SVG; a method auto node's proposal), with the Retrieve node's pins."""
    from hairgraph.hair.strokes import parse_svg_strokes

    if parts.strokes_method == "auto":
        return _auto_strokes(parts, cooker, notes)
    path = parts.strokes_path
    if path is None or not path.is_file() or path.suffix.lower() != ".svg":
        if path is not None and path.suffix.lower() == ".json":
            notes.append(f"{path.name} is JSON: the editor starts empty and saves SVG")
        return []
    try:
        raw = parse_svg_strokes(path.read_text(encoding="utf-8"), source=path.name,
                                image_size=camera.image_size)
    except DataError as exc:
        notes.append(f"{exc}: starting with no strokes")
        return []
    return [Stroke(svg_rounded(p), pins.get(k)) for k, p in enumerate(raw)]
