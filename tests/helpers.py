"""Helpers shared by the engine tests."""

import json
from pathlib import Path
from textwrap import dedent
from types import SimpleNamespace

from hairgraph.registry import build_registry

FIXTURE_NODES = Path(__file__).parent / "fixture_nodes"
REPO = Path(__file__).resolve().parents[1]


def fixture_registry():
    """The built-in nodes plus the test node types (no entry points: hermetic)."""
    return build_registry(extra_folders=[FIXTURE_NODES], entry_points=False)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(dedent(text).lstrip())
    return path


def cook_graph(folder: Path, graph_text: str, node_code: str | None = None) -> SimpleNamespace:
    """Write ``graph_text`` (and, as a module in ``folder/nodes``, test-only node types
    ``node_code``) into ``folder``, cook it into ``folder/out`` with the cache
    ``folder/cache``: graph, cooker, out, cache folder and ``files[node][port]`` paths."""
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph

    extra = []
    if node_code is not None:
        extra = [folder / "nodes"]
        write(extra[0] / f"{folder.name}_fixture_nodes.py", node_code)
    registry = build_registry(extra_folders=extra, entry_points=False)
    graph = load_graph(write(folder / "graph.yaml", graph_text), registry=registry)
    cooker = Cooker(graph, cache_dir=folder / "cache")
    out = folder / "out"
    cooker.run(out)
    results = json.loads((out / "cook.json").read_text())["nodes"]
    files = {name: {k: out / v for k, v in r["outputs"].items()} for name, r in results.items()}
    return SimpleNamespace(graph=graph, cooker=cooker, out=out, cache_dir=folder / "cache",
                           files=files, results=results)


def cook_more(folder: Path, graph_text: str, more_nodes: str, target: str, name: str) -> None:
    """Cook ``target`` of ``graph_text`` with the YAML node lines ``more_nodes`` appended (its
    ``nodes:`` block must come last), with the test node types and cache of a
    :func:`cook_graph` run in ``folder``; the graph goes to ``folder/<name>.yaml``, the run to
    ``folder/out_<name>``."""
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph

    extra = [folder / "nodes"] if (folder / "nodes").is_dir() else []
    registry = build_registry(extra_folders=extra, entry_points=False)
    graph_file = folder / f"{name}.yaml"
    graph_file.write_text(dedent(graph_text).lstrip() + more_nodes)
    graph = load_graph(graph_file, registry=registry)
    Cooker(graph, cache_dir=folder / "cache").run(folder / f"out_{name}", target=target)


CHAIN = """
hairgraph: 1
name: chain
params:
  start: {type: float, default: 0.0}
nodes:
  make: {type: MakeStrands, params: {count: 3, value: "${start}"}}
  move: {type: Offset, inputs: {hair: make.hair}, params: {dy: 2.0}}
  again: {type: Offset, inputs: {hair: move}, params: {dy: 3.0}}
outputs: {hair: again.hair}
"""


def square_piece(folder, value):
    """A memo_map worker for the tests: writes value**2 into the piece's folder."""
    import os

    (folder / "value.txt").write_text(str(value * value))
    (folder / "pid.txt").write_text(str(os.getpid()))


#: A valid two-curve layer as a studio tool writes it (defaultPrim C, mm, Y up, widths 1).
TWO_CURVES_USDA = """\
#usda 1.0
(
    defaultPrim = "C"
    metersPerUnit = 0.001
    upAxis = "Y"
)

def BasisCurves "C"
{
    uniform token type = "linear"
    int[] curveVertexCounts = [3, 3]
    point3f[] points = [(0, 0, 0), (0, 1, 0), (0, 2, 0), (1, 0, 0), (1, 1, 0), (1, 2, 0)]
    float[] widths = [1, 1, 1, 1, 1, 1] (interpolation = "vertex")
}
"""
