"""Cook what the editor needs through the graph's cache and read it back as artifacts.

The values read are those a cook of the graph's own nodes would receive (the artifact as
written, overrides composed), so the editor's Retrieve sees the same database, camera and
photo as ``hairgraph run``.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from ..errors import DataError
from .graph_parts import EditorGraph, Ref


def cook_upstream(parts: EditorGraph, cooker) -> None:
    """Cook (or find cached) every node :meth:`EditorGraph.upstream` lists, into the cache."""
    for name in parts.upstream():
        if not cooker.is_cached(name):
            cooker.run(None, target=name)


def read_output(cooker, ref: Ref):
    """The cached value of ``ref`` = (node, output), its override layer composed."""
    from ..artifacts import artifact_type

    node, output = ref
    spec = cooker.graph.nodes[node]
    key = cooker.key(node)
    manifest = cooker.cache.lookup(key)
    if manifest is None:
        raise DataError("not cooked yet", node=node, field=f"outputs.{output}")
    kind = artifact_type(spec.type.output(output).type)
    path = cooker.cache.entry_dir(key) / manifest["outputs"][output]["file"]
    layer = spec.override_of(output)
    return kind.read(path, [layer] if layer and kind.composable else [])


def node_context(cooker, name: str, inputs: dict, ports: tuple[str, ...]):
    """A :class:`~hairgraph.node.Context` for running node ``name``'s helpers in process:
    its params, the cache's memo store (so memo pieces are shared with the graph's cooks),
    and the input keys of ``ports`` (not the strokes': they change with every edit)."""
    from ..cache import output_key
    from ..node import Context

    spec = cooker.graph.nodes[name]
    keys = {}
    for port in ports:
        up, out = spec.inputs[port]
        keys[port] = output_key(cooker.key(up), out, cooker.override_digest(up))
    return Context(node=name, inputs=inputs, params=dict(spec.params),
                   workdir=Path(tempfile.gettempdir()), input_keys=keys,
                   memo_store=cooker.cache.memo_store(),
                   memo_prefix={"type": spec.type.name, "version": spec.type.version})
