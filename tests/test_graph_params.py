"""Graph parameters, substitution and path resolution."""

from pathlib import Path

import pytest

from hairgraph.errors import DataError
from hairgraph.graph import load_graph, substitute

from helpers import fixture_registry, write


@pytest.fixture(scope="module")
def registry():
    return fixture_registry()


def test_substitution_types_and_text():
    params = {"n": 3, "name": "bob"}
    assert substitute("${n}", params, {}, "f") == 3  # a whole ${} keeps the type
    assert substitute("x${n}-${name}", params, {}, "f") == "x3-bob"
    assert substitute("cost $$5 ${name}", params, {}, "f") == "cost $5 bob"
    assert substitute("${env:HOME_X}/a", params, {"HOME_X": "/h"}, "f") == "/h/a"
    assert substitute(["${n}", {"k": "${name}"}], params, {}, "f") == [3, {"k": "bob"}]
    with pytest.raises(DataError, match="undefined parameter"):
        substitute("${nope}", params, {}, "f")


def test_no_expression_is_evaluated():
    # Anything that is not a plain name is an unknown parameter, never evaluated.
    with pytest.raises(DataError, match="undefined parameter"):
        substitute("${__import__('os').getcwd()}", {}, {}, "f")


def test_params_override_and_relative_paths(tmp_path, registry, monkeypatch):
    data = write(tmp_path / "graphs" / "data" / "lines.txt", "a\nb\n")
    other = write(tmp_path / "elsewhere" / "other.txt", "x\n")
    g = write(tmp_path / "graphs" / "g.yaml", """
        hairgraph: 1
        params:
          text: {type: path, default: data/lines.txt}
          n: {type: int, default: 2}
        nodes:
          lines: {type: CountLines, params: {path: "${text}"}}
          make: {type: MakeStrands, params: {count: "${n}"}}
          lit: {type: CountLines, params: {path: data/lines.txt}}
    """)
    graph = load_graph(g, registry=registry)
    assert graph.nodes["lines"].params["path"] == str(data.resolve())  # graph-relative
    assert graph.nodes["lit"].params["path"] == str(data.resolve())
    assert graph.nodes["make"].params["count"] == 2
    monkeypatch.chdir(tmp_path / "elsewhere")
    graph = load_graph(g, overrides={"text": "other.txt", "n": "5"}, registry=registry)
    assert graph.nodes["lines"].params["path"] == str(other.resolve())  # cwd-relative
    assert graph.nodes["make"].params["count"] == 5


def test_env_substitution(tmp_path, registry):
    data = write(tmp_path / "d" / "l.txt", "a\n")
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          lines: {type: CountLines, params: {path: "${env:HG_DATA}/l.txt"}}
    """)
    graph = load_graph(g, registry=registry, env={"HG_DATA": str(tmp_path / "d")})
    assert Path(graph.nodes["lines"].params["path"]) == data.resolve()


def test_needed_for_and_downstream(tmp_path, registry):
    from helpers import CHAIN

    graph = load_graph(write(tmp_path / "g.yaml", CHAIN), registry=registry)
    assert graph.needed_for("move") == ["make", "move"]
    assert graph.downstream_of("make") == {"move", "again"}
