"""The nodes of a graph the stroke editor works with, found by type and by wiring.

The editor edits the SVG the graph's ``Strokes`` node reads, and runs that graph's
``Retrieve`` (and, for the preview, ``Combine`` and ``Grow``) in process with the same
params. Everything upstream of those (the photo, the camera, the database, the hair mask)
is cooked once, through the graph's cache, and read back as the artifacts a cook gives.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import GraphError

#: A Strokes ``path`` naming no file whose name is this word selects its method auto.
AUTO_WORD = "auto"
#: Port reference: (upstream node, output).
Ref = tuple[str, str]


class EditorGraphError(GraphError):
    """The graph lacks what the editor needs (one Strokes node reading a file, a Retrieve)."""


@dataclass
class EditorGraph:
    """Where the editor's inputs come from in one loaded graph.

    Attributes
    ----------
    graph : the loaded :class:`~hairgraph.graph.Graph`.
    strokes : name of the Strokes node whose file the editor writes.
    strokes_path : that file (absolute), from the node's resolved ``path`` param; None when
        it names none (method auto).
    strokes_method : "auto" when the Strokes node proposes its strokes itself (its
        ``method``, or a ``path`` that is the word auto), else its method ("file").
    retrieve, combine, grow : node names (combine and grow None when the graph has none).
    database, camera, image : references feeding Retrieve.
    mask : the hair mask feeding the first node that takes one, or None.
    prefer, fallback : whether Retrieve reads a ``prefer`` ranking and Combine a ``fallback``
        one (NearestExample's): the editor then applies the same near-tie preference and
        fallback label, from the same summed Eq. 2 over the current strokes.
    """

    graph: Any
    strokes: str
    strokes_path: Path | None
    strokes_method: str
    retrieve: str
    combine: str | None
    grow: str | None
    database: Ref
    camera: Ref
    image: Ref | None
    mask: Ref | None
    prefer: bool = False
    fallback: bool = False

    @property
    def folder(self) -> Path:
        """The graph file's folder: the only place the editor writes (besides the cache)."""
        return self.graph.path.parent

    def spec(self, name: str):
        return self.graph.nodes[name]

    def upstream(self) -> list[str]:
        """Nodes to cook before editing: what Retrieve needs except the strokes, plus the
        mask's node when it does not depend on the strokes (a grabcut mask does)."""
        needed = set()
        for ref in (self.database, self.camera, self.image, self.mask):
            if ref is not None and not self.depends_on_strokes(ref[0]):
                needed.update(self.graph.needed_for(ref[0]))
        return [n for n in self.graph.order if n in needed]

    def depends_on_strokes(self, name: str) -> bool:
        return name == self.strokes or self.strokes in self.graph.needed_for(name)


def find_parts(graph) -> EditorGraph:
    """The editor's view of ``graph``; :class:`EditorGraphError` naming the graph file when it
    has no single Strokes node feeding a Retrieve node."""
    by_type: dict[str, list[str]] = {}
    for name in graph.order:
        by_type.setdefault(graph.nodes[name].type.name, []).append(name)
    retrieves = by_type.get("Retrieve", [])
    if len(retrieves) != 1:
        raise EditorGraphError(f"the editor needs exactly one Retrieve node, the graph has "
                               f"{len(retrieves)}", file=str(graph.path))
    retrieve = graph.nodes[retrieves[0]]
    up, _ = retrieve.inputs.get("strokes", (None, None))
    if up is None or graph.nodes[up].type.name != "Strokes":
        raise EditorGraphError(f"node '{retrieve.name}' does not read its strokes from a "
                               "Strokes node: nothing for the editor to edit",
                               file=str(graph.path))
    strokes = graph.nodes[up]
    path = strokes.params.get("path")
    method = str(strokes.params.get("method") or "file")
    if path and Path(path).name == AUTO_WORD and not Path(path).exists():
        method, path = "auto", None  # Strokes' -p strokes=auto: no file named
    combine = _reader_of(graph, by_type.get("Combine", []), "retrieval", retrieve.name)
    grow = _reader_of(graph, by_type.get("Grow", []), "field", combine) if combine else None
    return EditorGraph(
        graph=graph, strokes=strokes.name, strokes_path=Path(path) if path else None,
        strokes_method=method, retrieve=retrieve.name,
        combine=combine, grow=grow, database=retrieve.inputs["database"],
        camera=retrieve.inputs["camera"], image=retrieve.inputs.get("image")
        or strokes.inputs.get("image"), mask=_first_mask(graph),
        prefer="prefer" in retrieve.inputs,
        fallback=bool(combine) and "fallback" in graph.nodes[combine].inputs)


def _reader_of(graph, names: list[str], port: str, upstream: str | None) -> str | None:
    """The first node of ``names`` whose input ``port`` comes from ``upstream``."""
    for name in names:
        if graph.nodes[name].inputs.get(port, (None,))[0] == upstream:
            return name
    return None


def _first_mask(graph) -> Ref | None:
    """The first Mask-typed input of any node (Cut's mask, OrientationMap's...)."""
    for name in graph.order:
        spec = graph.nodes[name]
        for port in spec.type.inputs:
            if port.type == "Mask" and port.name in spec.inputs:
                return spec.inputs[port.name]
    return None
