"""Node discovery: built-ins, HAIRGRAPH_NODE_PATH folders, entry points, duplicates."""

import sys
import textwrap

import pytest

from hairgraph.errors import DataError
from hairgraph.registry import Registry, build_registry, node_path_folders
from hairgraph.testing import check_node_type

from helpers import FIXTURE_NODES

PLUGIN = '''
from hairgraph.node import Context, Node, Output


class {name}(Node):
    """A studio node."""

    version = 1
    outputs = [Output("count", "Json", "a number")]

    def compute(self, ctx: Context) -> dict:
        return {{"count": 1}}
'''


def test_builtin_nodes_are_found_with_their_origin():
    reg = build_registry(entry_points=False)
    for name in ("ReadStrands", "Resample", "GenerateCurves"):
        assert name in reg
        assert reg.get(name).origin.endswith(".py")


@pytest.mark.parametrize("name", build_registry(entry_points=False).names())
def test_every_builtin_node_honours_the_contract(name):
    assert check_node_type(build_registry(entry_points=False).get(name)) == []


def test_node_path_folders_are_loaded(tmp_path, monkeypatch):
    (tmp_path / "studio_node.py").write_text(PLUGIN.format(name="StudioCount"))
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", f"{tmp_path}:{FIXTURE_NODES}")
    assert node_path_folders() == [tmp_path, FIXTURE_NODES]
    reg = build_registry(entry_points=False)
    assert reg.get("StudioCount").origin == str(tmp_path / "studio_node.py")
    assert "MakeStrands" in reg


def test_two_types_with_one_name_are_refused(tmp_path, monkeypatch):
    (tmp_path / "dup.py").write_text(PLUGIN.format(name="Resample"))
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", str(tmp_path))
    with pytest.raises(DataError, match="node type 'Resample' is defined twice: in .*resample.py "
                                       "and in .*dup.py"):
        build_registry(entry_points=False)


def test_broken_node_file_names_the_file(tmp_path, monkeypatch):
    (tmp_path / "broken.py").write_text("import no_such_module_anywhere\n")
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", str(tmp_path))
    with pytest.raises(DataError, match="broken.py: cannot load node file"):
        build_registry(entry_points=False)


def test_entry_point_plugins_are_loaded(tmp_path, monkeypatch):
    pkg = tmp_path / "studio_nodes_ep"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(PLUGIN.format(name="EntryPointCount"))
    dist = tmp_path / "studio_nodes_ep-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: studio-nodes-ep\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[hairgraph.nodes]\nstudio = studio_nodes_ep\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        reg = build_registry()
        assert reg.get("EntryPointCount").origin == "entry point studio = studio_nodes_ep"
    finally:
        sys.modules.pop("studio_nodes_ep", None)


def test_contract_checker_catches_mistakes():
    from hairgraph.node import Node, Output
    from hairgraph.params import Param

    class Sloppy(Node):
        version = 0
        outputs = [Output("x", "NoSuchType")]
        params = [Param("n", "int", default=-1, minimum=0)]

    problems = "\n".join(check_node_type(Sloppy))
    for needle in ("version must be an int >= 1", "needs a docstring", "does not implement",
                   "unknown artifact type", "has no doc", "default of 'n' is invalid"):
        assert needle in problems


def test_registry_add_is_idempotent_for_the_same_class():
    reg = Registry()
    from hairgraph_nodes.resample import Resample

    reg.add(Resample, "a")
    reg.add(Resample, "a")
    assert reg.names() == ["Resample"]
    assert textwrap.dedent("x") == "x"
