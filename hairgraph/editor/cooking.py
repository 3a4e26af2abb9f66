"""Cook: the whole graph in a background thread with its progress, then the final strands'
pictures (the first curves output of the graph, over the photo and from the side and back)."""

from __future__ import annotations

import threading
import time
import traceback

from ..errors import DataError
from ..progress import Reporter


class _Progress(Reporter):
    """Keeps the latest fraction and status for the page to poll."""

    def __init__(self) -> None:
        self.fraction, self.text = 0.0, "starting"

    def status(self, text: str) -> None:
        self.text = text

    def progress(self, fraction: float, text: str = "") -> None:
        self.fraction = min(max(float(fraction), 0.0), 1.0)
        if text:
            self.text = text


class CookJob:
    """One cook of the session's graph (its saved strokes file), into the cache only."""

    def __init__(self, session) -> None:
        self.session = session
        self.progress = _Progress()
        self.state = "queued"  # queued, running, done, failed
        self.error: str | None = None
        self.pictures: dict[str, bytes] = {}
        self.seconds = 0.0
        self.final: str | None = None
        self._thread = threading.Thread(target=self._run, name="hairgraph-cook", daemon=True)

    @property
    def running(self) -> bool:
        return self.state in ("queued", "running")

    def start(self) -> None:
        self._thread.start()

    def join(self, timeout: float | None = None) -> None:
        self._thread.join(timeout)

    def status(self) -> dict:
        return {"state": self.state, "fraction": round(self.progress.fraction, 4),
                "text": self.progress.text, "error": self.error, "final": self.final,
                "seconds": round(self.seconds, 2), "pictures": list(self.pictures)}

    def _run(self) -> None:
        from hairgraph.cook import Cooker
        from hairgraph.graph import load_graph

        s = self.session
        start = time.perf_counter()
        self.state = "running"
        try:
            graph = load_graph(s.graph_path, s.params)  # fresh: the strokes file changed
            Cooker(graph, cache_dir=s.cache_dir, reporter=self.progress).run(None)
            self.pictures = self._final_pictures(graph)
            self.state = "done"
        except DataError as exc:
            self.error, self.state = str(exc), "failed"
        except Exception as exc:  # a bug: say so on the page, keep the server up
            traceback.print_exc()
            self.error, self.state = f"internal error: {type(exc).__name__}: {exc}", "failed"
        finally:
            self.seconds = time.perf_counter() - start

    def _final_pictures(self, graph) -> dict[str, bytes]:
        """Pictures of the graph's first Strands output (none when it has none)."""
        import numpy as np

        from hairgraph.cook import Cooker

        from .loader import read_output
        from .previewing import strand_pictures

        cooker = Cooker(graph, cache_dir=self.session.cache_dir)
        for ref in graph.outputs.values():
            if graph.nodes[ref[0]].type.output(ref[1]).type == "Strands":
                hair = read_output(cooker, ref)
                self.final = f"{ref[0]}.{ref[1]}"
                n = int(hair.counts.max()) if hair.num_strands else 2
                points, valid = _padded(hair, n)
                example = hair.primvars.get("exampleId", np.full(hair.num_strands, -1))
                return strand_pictures(self.session, points, valid, np.asarray(example))
        return {}


def _padded(hair, n: int):
    """Strands of any lengths as (S, n, 3) float32, each padded with its last point."""
    import numpy as np

    counts = np.asarray(hair.counts, np.int64)
    starts = np.cumsum(counts) - counts
    j = np.minimum(np.arange(n)[None, :], counts[:, None] - 1)
    points = np.asarray(hair.points, np.float32)[starts[:, None] + j]
    return points, counts >= 2
