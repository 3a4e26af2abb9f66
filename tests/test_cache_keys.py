"""Cache-key properties: what changes a key and what must not."""

from hypothesis import given
from hypothesis import strategies as st

from hairgraph.cache import canonical_json, node_key
from hairgraph.cook import Cooker
from hairgraph.graph import load_graph

from helpers import CHAIN, fixture_registry, write

REGISTRY = fixture_registry()


def keys(path, overrides=None):
    graph = load_graph(path, overrides=overrides, registry=REGISTRY)
    cooker = Cooker(graph, cache_dir=path.parent / "cache")
    return {name: cooker.key(name) for name in graph.order}


def test_param_change_changes_node_and_downstream_keys(tmp_path):
    a = keys(write(tmp_path / "a.yaml", CHAIN))
    b = keys(write(tmp_path / "b.yaml", CHAIN.replace("dy: 2.0", "dy: 2.5")))
    assert a["make"] == b["make"]
    assert a["move"] != b["move"] and a["again"] != b["again"]


def test_graph_parameter_change_reaches_users(tmp_path):
    g = write(tmp_path / "g.yaml", CHAIN)
    assert keys(g)["make"] != keys(g, {"start": "2"})["make"]
    assert keys(g)["make"] == keys(g, {"start": "0.0"})["make"]  # same value, same key


def test_key_order_comments_and_style_do_not_matter(tmp_path):
    a = keys(write(tmp_path / "a.yaml", CHAIN))
    b = keys(write(tmp_path / "b.yaml", """
        # the same graph, written differently
        name: another name
        nodes:
          again:
            params: {dy: 3.0}   # last node first
            inputs: {hair: move.hair}
            type: Offset
          move:
            inputs:
              hair: make
            type: Offset
            params:
              dy: 2
          make:
            params: {value: "${start}", count: 3}
            type: MakeStrands
        params:
          start: {default: 0, type: float}
        hairgraph: 1
    """))
    assert a == b


def test_defaults_written_out_do_not_change_the_key(tmp_path):
    a = keys(write(tmp_path / "a.yaml", CHAIN))
    b = keys(write(tmp_path / "b.yaml", CHAIN.replace("count: 3,", "count: 3, points: 5,")))
    assert a == b


def test_file_content_not_path_enters_the_key(tmp_path):
    graph = """
        hairgraph: 1
        nodes:
          lines: {type: CountLines, params: {path: %s}}
    """
    write(tmp_path / "x.txt", "hello\n")
    write(tmp_path / "sub" / "y.txt", "hello\n")
    a = keys(write(tmp_path / "a.yaml", graph % "x.txt"))
    b = keys(write(tmp_path / "b.yaml", graph % "sub/y.txt"))
    assert a == b  # same content elsewhere: same key
    (tmp_path / "x.txt").write_text("hello!\n")
    c = keys(write(tmp_path / "c.yaml", graph % "x.txt"))
    assert c != a


def test_override_changes_downstream_keys_only(tmp_path):
    override = tmp_path / "fix.usda"
    override.write_text('#usda 1.0\nover "Hair" {\n}\n')
    text = CHAIN.replace("params: {dy: 2.0}}", "params: {dy: 2.0}, override: fix.usda}")
    g = write(tmp_path / "g.yaml", text)
    plain = keys(write(tmp_path / "plain.yaml", CHAIN))
    first = keys(g)
    assert first["make"] == plain["make"] and first["move"] == plain["move"]
    assert first["again"] != plain["again"]  # it reads move through the override
    override.write_text('#usda 1.0\nover "Hair" {\n  over "Strands" {\n  }\n}\n')
    second = keys(g)
    assert second["move"] == first["move"] and second["again"] != first["again"]


def test_cache_location_does_not_enter_the_key(tmp_path):
    g = write(tmp_path / "g.yaml", CHAIN)
    graph = load_graph(g, registry=REGISTRY)
    k1 = Cooker(graph, cache_dir=tmp_path / "one").key("again")
    k2 = Cooker(graph, cache_dir=tmp_path / "two").key("again")
    assert k1 == k2


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=5),
    lambda children: st.lists(children, max_size=3)
    | st.dictionaries(st.text(max_size=4), children, max_size=4),
    max_leaves=12,
)


@given(st.dictionaries(st.text(max_size=6), json_values, max_size=6))
def test_canonical_json_ignores_dict_order(params):
    shuffled = dict(reversed(list(params.items())))
    assert canonical_json(params) == canonical_json(shuffled)
    assert node_key("T", 1, params, {}) == node_key("T", 1, shuffled, {})


@given(st.integers(), st.integers())
def test_different_values_or_versions_give_different_keys(a, b):
    if a != b:
        assert node_key("T", 1, {"x": a}, {}) != node_key("T", 1, {"x": b}, {})
    assert node_key("T", 1, {"x": a}, {}) != node_key("T", 2, {"x": a}, {})
    assert node_key("T", 1, {"x": a}, {}) != node_key("U", 1, {"x": a}, {})
