"""The preview pictures of a session: the preview strands projected over the photo (a
transparent layer) and seen from the side and back, in label colours."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

_POOL = ThreadPoolExecutor(max_workers=3, thread_name_prefix="editor-render")


def strand_pictures(session, points: np.ndarray, valid: np.ndarray,
                    example: np.ndarray) -> dict:
    """PNG bytes ``front`` (RGBA, the photo's size), ``side`` and ``back`` (RGB) of strands
    (S, n, 3) mm with their examples (S,) (label colours)."""
    from hairgraph.palette import label_colors

    from .render import encode_png, srgb8, strands_layer

    colors = srgb8(label_colors(example))
    views = session.head_views
    jobs = {"front": lambda: strands_layer(session.camera, points, valid, colors),
            "side": lambda: views.render("side", points, valid, colors),
            "back": lambda: views.render("back", points, valid, colors)}
    # OpenCV drawing and PNG encoding release the GIL: the three pictures in parallel.
    done = {k: _POOL.submit(lambda job=job: encode_png(job())) for k, job in jobs.items()}
    return {k: f.result() for k, f in done.items()}


#: Points per strand sent to the page's 3D view.
POINTS_3D = 25


def strands_3d(points: np.ndarray, valid: np.ndarray, example: np.ndarray) -> dict:
    """The valid strands for the page's WebGL view: ``points`` (S', POINTS_3D, 3) float32 mm
    (evenly subsampled, tips kept) and ``colors`` (S', 3) uint8 sRGB, as raw bytes."""
    from hairgraph.palette import label_colors

    from .render import srgb8

    n = points.shape[1] if points.ndim == 3 else 0
    pick = np.unique(np.round(np.linspace(0, max(n - 1, 0), POINTS_3D)).astype(int))
    keep = points[valid][:, pick] if n else np.zeros((0, POINTS_3D, 3))
    return {"points": np.ascontiguousarray(keep, np.float32).tobytes(),
            "colors": srgb8(label_colors(example[valid])).tobytes(), "per_strand": len(pick)}


def render_preview(session, retrieval) -> tuple[dict, dict]:
    """The preview of ``retrieval`` (None: no strokes, just the head): pictures, the number
    of strands grown and the seconds per stage; and :func:`strands_3d` of the strands."""
    if retrieval is None:
        empty = np.zeros((0, 2, 3), np.float32)
        pictures = strand_pictures(session, empty, np.zeros(0, bool), np.zeros(0, np.int32))
        return {**pictures, "strands": 0, "stages": {}}, strands_3d(
            empty, np.zeros(0, bool), np.zeros(0, np.int32))
    fallback = getattr(session, "nearest", None) if session.parts.fallback else None
    strands = session.preview_builder.build(retrieval, fallback)
    start = time.perf_counter()
    pictures = strand_pictures(session, strands.points, strands.valid, strands.example)
    stages = {**strands.seconds, "render": time.perf_counter() - start}
    return ({**pictures, "strands": int(strands.valid.sum()),
             "stages": {k: round(v, 3) for k, v in stages.items()}},
            strands_3d(strands.points, strands.valid, strands.example))
