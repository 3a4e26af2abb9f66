"""A throwaway package adds an artifact type and a node type through entry points, and a graph
cooks with them without touching the engine."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hairgraph.artifacts import ArtifactRegistry, ArtifactType
from hairgraph.errors import DataError

from helpers import REPO, write

ARTIFACT_MODULE = '''
from pathlib import Path

from hairgraph.artifacts import ArtifactType


def _write(value, path, provenance):
    Path(path).write_text(value)


def _read(path, overrides):
    return Path(path).read_text()


ARTIFACT = ArtifactType("Greeting", 1, ".txt", _write, _read, doc="a line of text")
'''

NODE_MODULE = '''
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


class Greet(Node):
    """Say hello to someone."""

    outputs = [Output("greeting", "Greeting", "the greeting")]
    params = [Param("who", "string", default="world", doc="whom to greet")]

    def compute(self, ctx: Context) -> dict:
        return {"greeting": f"hello {ctx.params['who']}"}


class Shout(Node):
    """Shout a greeting."""

    inputs = [Input("greeting", "Greeting", "what to shout")]
    outputs = [Output("report", "Json", "the shouted greeting")]

    def compute(self, ctx: Context) -> dict:
        return {"report": {"shout": ctx.inputs["greeting"].upper()}}
'''

ENTRY_POINTS = """
[hairgraph.artifacts]
greeting = hgplug.greeting

[hairgraph.nodes]
greet = hgplug.nodes
"""


def make_plugin(root: Path) -> Path:
    write(root / "hgplug" / "__init__.py", "")
    write(root / "hgplug" / "greeting.py", ARTIFACT_MODULE)
    write(root / "hgplug" / "nodes.py", NODE_MODULE)
    info = root / "hgplug-0.1.dist-info"
    write(info / "METADATA", "Metadata-Version: 2.1\nName: hgplug\nVersion: 0.1\n")
    write(info / "entry_points.txt", ENTRY_POINTS)
    return root


def test_a_plugin_package_adds_an_artifact_type_and_nodes(tmp_path):
    plugin = make_plugin(tmp_path / "site")
    graph = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          greet: {type: Greet, params: {who: farm}}
          shout: {type: Shout, inputs: {greeting: greet}}
    """)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugin), str(REPO)]))
    result = subprocess.run([sys.executable, "-m", "hairgraph.cli", "run", "--progress", "none",
                             str(graph), "-o", str(tmp_path / "out")],
                            capture_output=True, text=True, env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "out" / "greet.greeting.txt").read_text() == "hello farm"
    shout = json.loads((tmp_path / "out" / "shout.report.json").read_text())
    assert shout["value"] == {"shout": "HELLO FARM"}
    listing = subprocess.run([sys.executable, "-m", "hairgraph.cli", "nodes", "Greet"],
                             capture_output=True, text=True, env=env, cwd=tmp_path)
    assert "entry point greet" in listing.stdout or "hgplug" in listing.stdout


def test_an_artifact_name_registered_twice_is_an_error():
    reg = ArtifactRegistry()
    kind = ArtifactType("Thing", 1, ".txt", lambda v, p, q: None, lambda p, o: None)
    reg.add(kind, "first.py")
    reg.add(kind, "first.py")  # the same object again is harmless
    twin = ArtifactType("Thing", 2, ".txt", lambda v, p, q: None, lambda p, o: None)
    with pytest.raises(DataError, match="defined twice: in first.py and in second.py"):
        reg.add(twin, "second.py")


def test_builtin_types_have_versioned_labels():
    from hairgraph.artifacts import artifact_types

    labels = {kind.label for kind in artifact_types().values()}
    assert {"Strands.1", "Camera.2", "Strokes.1", "Image.1", "Mask.1", "OrientationMap.1",
            "Examples.1", "Database.1", "Json.1"} <= labels


def test_the_engine_names_no_artifact_type():
    names = ["Strands", "Camera", "Strokes", "Image", "Mask", "OrientationMap", "Examples",
             "Database", "Json"]
    for module in ("cook.py", "review.py", "cache.py", "graph.py", "memo.py", "node.py"):
        text = (REPO / "hairgraph" / module).read_text()
        for name in names:
            assert f'"{name}"' not in text, f"hairgraph/{module} names the type {name}"
