"""Every kind of graph error is a one-line DataError naming file, line, node and field."""

import pytest

from hairgraph.errors import DataError
from hairgraph.graph import load_graph

from helpers import CHAIN, fixture_registry, write

GOOD_NODE = "  make: {type: MakeStrands, params: {count: 3}}\n"


@pytest.fixture(scope="module")
def registry():
    return fixture_registry()


def error_of(tmp_path, text, registry, name="g.yaml", **kwargs) -> DataError:
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(DataError) as info:
        load_graph(path, registry=registry, **kwargs)
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    assert name in message  # names the file
    return info.value


def test_good_graph_loads(tmp_path, registry):
    g = load_graph(write(tmp_path / "g.yaml", CHAIN), registry=registry)
    assert g.order == ["make", "move", "again"]
    assert g.nodes["again"].inputs == {"hair": ("move", "hair")}
    assert g.outputs == {"hair": ("again", "hair")}


CASES = {
    "bad_yaml": ("hairgraph: 1\nnodes: {make: [unclosed\n", "sequence on line 2", 3, None, None),
    "unknown_version": ("hairgraph: 2\nnodes:\n" + GOOD_NODE, "unsupported graph format "
                        "version 2", 1, None, "hairgraph"),
    "no_version": ("nodes:\n" + GOOD_NODE, "missing 'hairgraph: 1'", 1, None, None),
    "unknown_type": ("hairgraph: 1\nnodes:\n  make: {type: NoSuchNode}\n",
                     "unknown node type 'NoSuchNode'", 3, "make", "type"),
    "unknown_param": ("hairgraph: 1\nnodes:\n  make:\n    type: MakeStrands\n"
                      "    params: {count: 3, colour: red}\n", "unknown param of MakeStrands",
                      5, "make", "params.colour"),
    "wrong_type": ("hairgraph: 1\nnodes:\n  make:\n    type: MakeStrands\n    params:\n"
                   "      count: many\n", "expected an integer", 6, "make", "params.count"),
    "out_of_range": ("hairgraph: 1\nnodes:\n  make:\n    type: MakeStrands\n    params:\n"
                     "      count: 0\n", "below the minimum 1", 6, "make", "params.count"),
    "missing_node": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "  move:\n    type: Offset\n"
                     "    inputs: {hair: nosuch.hair}\n", "names a node that does not exist",
                     6, "move", "inputs.hair"),
    "missing_output": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "  move:\n    type: Offset\n"
                       "    inputs: {hair: make.curves}\n", "has no output 'curves'", 6,
                       "move", "inputs.hair"),
    "unconnected_input": ("hairgraph: 1\nnodes:\n  move: {type: Offset}\n",
                          "input 'hair' (Strands) is not connected", 3, "move", "inputs.hair"),
    "unknown_input": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "  move:\n    type: Offset\n"
                      "    inputs: {hair: make, extra: make}\n", "has no input 'extra'", 6,
                      "move", "inputs.extra"),
    "type_mismatch": ("hairgraph: 1\nnodes:\n  lines: {type: CountLines, params: {path: g.yaml}}"
                      "\n  move: {type: Offset, inputs: {hair: lines}}\n",
                      "is Json but this input takes Strands", 4, "move", "inputs.hair"),
    "cycle": ("hairgraph: 1\nnodes:\n  a: {type: Offset, inputs: {hair: b}}\n"
              "  b: {type: Offset, inputs: {hair: a}}\n", "cycle: a -> b -> a", 3, "a", None),
    "duplicate_names": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + GOOD_NODE,
                        "duplicate key 'make' (first on line 3)", 4, None, None),
    "undefined_param": ("hairgraph: 1\nnodes:\n  make:\n    type: MakeStrands\n"
                        "    params: {value: '${height}'}\n", "undefined parameter ${height}",
                        5, "make", "params.value"),
    "undefined_env": ("hairgraph: 1\nnodes:\n  lines:\n    type: CountLines\n"
                      "    params: {path: '${env:HG_TEST_UNSET_VAR}'}\n",
                      "environment variable HG_TEST_UNSET_VAR is not set", 5, "lines",
                      "params.path"),
    "unsafe_tag": ("hairgraph: 1\nnodes:\n  make: !!python/object/apply:os.system ['true']\n",
                   "unsafe or unknown YAML tag", 3, None, None),
    "missing_file": ("hairgraph: 1\nnodes:\n  lines: {type: CountLines, params: {path: no.txt}}\n",
                     "file not found", 3, "lines", "params.path"),
    "missing_required": ("hairgraph: 1\nnodes:\n  lines: {type: CountLines}\n",
                         "this param is required", 3, "lines", "params.path"),
    "empty_file": ("", "graph file is empty", None, None, None),
    "not_a_mapping": ("- just\n- a list\n", "must be a mapping", None, None, None),
    "unknown_top_key": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "extras: 1\n",
                        "unknown key 'extras'", None, None, None),
    "no_nodes": ("hairgraph: 1\nnodes: {}\n", "needs at least one node", 2, None, "nodes"),
    "bad_node_name": ("hairgraph: 1\nnodes:\n  'my node': {type: MakeStrands}\n",
                      "not a valid name", None, None, None),
    "missing_override": ("hairgraph: 1\nnodes:\n  make: {type: MakeStrands, override: x.usda}\n",
                         "override layer not found", 3, "make", "override"),
    "override_on_json": ("hairgraph: 1\nnodes:\n  lines: {type: CountLines, params: "
                         "{path: g.yaml}, override: g.yaml}\n", "no curve output", 3, "lines",
                         "override"),
    "bad_output_ref": ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "outputs: {hair: nope.hair}\n",
                       "names a node that does not exist", 4, None, "outputs.hair"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_graph_error(tmp_path, registry, case):
    text, needle, line, node, field = CASES[case]
    err = error_of(tmp_path, text, registry)
    assert needle in str(err), str(err)
    if line is not None:
        assert err.line == line, str(err)
    assert err.node == node, str(err)
    if field is not None:
        assert err.field == field, str(err)


def test_unknown_cli_param(tmp_path, registry):
    err = error_of(tmp_path, CHAIN, registry, overrides={"stat": "1"})
    assert "unknown graph parameter" in str(err) and err.field == "-p stat"


def test_cli_param_wrong_type(tmp_path, registry):
    err = error_of(tmp_path, CHAIN, registry, overrides={"start": "high"})
    assert "expected a value of type float" in str(err)


def test_missing_graph_file(tmp_path, registry):
    with pytest.raises(DataError, match="graph file not found"):
        load_graph(tmp_path / "nope.yaml", registry=registry)


def test_two_outputs_need_a_name(tmp_path, registry):
    text = ("hairgraph: 1\nnodes:\n" + GOOD_NODE + "  pair: {type: Pair, inputs: {a: make}}\n"
            "  move: {type: Offset, inputs: {hair: pair}}\n")
    err = error_of(tmp_path, text, registry)
    assert "has outputs left, right" in str(err)
