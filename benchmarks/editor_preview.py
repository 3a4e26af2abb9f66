"""Benchmark: stroke -> preview in the stroke editor, at full scale, without a browser.

Opens an :class:`hairgraph.editor.session.EditSession` on pipelines/single_view.yaml (the
built-in procedural database, 164 examples of 10,000 strands x 100 samples, and the 768 px
portrait) exactly as ``hairgraph edit`` does (through the graph's cache), starting from the
pipeline's strokes SVG, then adds ``--strokes`` strokes traced along projected strands of
random examples (:func:`editor_retrieve.traced_strokes`) one by one. Each is what the page
does when a stroke is released: ``add_stroke`` (the new stroke's ranking, NearestExample's
distances, the near-tie preference of every stroke) and then ``preview`` (the 8 mm
combination, about 2,000 strands grown, the pictures from the photo's camera, the side and
the back). Prints per stroke, in milliseconds, the new stroke's own ranking (Retrieve for
it), the edit's whole retrieval (with NearestExample's choice and the preference), the
preview, and retrieval plus preview (what a person waits for, less the page's own drawing),
then the median and max of each (with how many pass the issue's 50 ms for a ranking and 1.5 s
from stroke to preview) and the session's start-up time. The browser test measures
the same path on a small database.

Plain script (no asserts):

    .venv/bin/python benchmarks/editor_preview.py [--strokes 8] [--seed 1]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from editor_retrieve import PREVIEW_MS, RETRIEVE_MS, summary, traced_strokes  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--graph", type=Path, default=ROOT / "pipelines" / "single_view.yaml")
    parser.add_argument("--strokes", type=int, default=8, help="strokes added (default 8)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the traced strokes")
    parser.add_argument("--verbose", action="store_true",
                        help="print the session's log (each edit's ranking and retrieval)")
    parser.add_argument("--after-warm-up", action="store_true",
                        help="wait for the background warm-up (every example's projection "
                             "stored) before drawing; default: draw at once, as a person "
                             "does, with the warm-up running beside")
    args = parser.parse_args(argv)
    from hairgraph.editor.matcher import StrokeRejected
    from hairgraph.editor.session import EditSession

    def log(text: str) -> None:
        if args.verbose:
            print(f"  {text}", flush=True)

    start = time.perf_counter()
    session = EditSession(args.graph, log=log)
    session.preview()  # the page asks for the first preview when it opens
    print(f"start-up and first preview: {time.perf_counter() - start:.1f} s "
          f"({len(session.history.current)} strokes from the SVG)")
    thread = session.matcher.warm_up_thread
    if args.after_warm_up and thread is not None:
        thread.join()
        print(f"warm-up done: {time.perf_counter() - start:.1f} s after start", flush=True)
    rank, retrieval, preview, total = [], [], [], []
    for k, points in enumerate(traced_strokes(session.matcher, args.strokes, args.seed)):
        t0 = time.perf_counter()
        try:
            state = session.add_stroke(points.tolist())
        except StrokeRejected as exc:  # traced along a strand the camera cannot see
            print(f"stroke {k + 1} ({len(points)} points): rejected ({exc})", flush=True)
            continue
        t1 = time.perf_counter()
        stages = session.preview()["stages"]
        t2 = time.perf_counter()
        rank.append(state["strokes"][-1]["retrieve_ms"])
        retrieval.append(1000 * (t1 - t0))
        preview.append(1000 * (t2 - t1))
        total.append(1000 * (t2 - t0))
        print(f"stroke {k + 1} ({len(points)} points): its ranking {rank[-1]:.0f} ms, "
              f"retrieval {retrieval[-1]:.0f} ms, preview {preview[-1]:.0f} ms, stroke -> "
              f"preview {total[-1]:.0f} ms ("
              + ", ".join(f"{k} {1000 * v:.0f}" for k, v in stages.items()) + ")", flush=True)
    for name, ms in (("rank", rank), ("retrieve", retrieval), ("preview", preview),
                     ("total", total)):
        print(summary(name, ms, {"rank": RETRIEVE_MS, "total": PREVIEW_MS}.get(name)))
    print(f"strokes at the end: {len(session.history.current)}; "
          f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())}")


if __name__ == "__main__":
    main()
