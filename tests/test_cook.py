"""Cooking: cache hits and misses, what re-cooks after a change, modes, the run folder."""

import json

import numpy as np
import pytest

from hairgraph.cook import Cooker
from hairgraph.errors import DataError
from hairgraph.graph import load_graph
from hairgraph.usd_io import read_strands

from helpers import CHAIN, fixture_registry, write


@pytest.fixture(scope="module")
def registry():
    return fixture_registry()


def cook(graph_path, registry, cache, out, overrides=None, mode="auto", target=None):
    graph = load_graph(graph_path, overrides=overrides, registry=registry)
    results = Cooker(graph, cache_dir=cache, mode=mode).run(out, target=target)
    return {r.node: r.status for r in results}


def test_second_run_cooks_nothing(tmp_path, registry):
    g = write(tmp_path / "g.yaml", CHAIN)
    cache, out = tmp_path / "cache", tmp_path / "out"
    assert cook(g, registry, cache, out) == dict(make="cooked", move="cooked", again="cooked")
    assert cook(g, registry, cache, out) == dict(make="cached", move="cached", again="cached")
    report = json.loads((out / "cook.json").read_text())
    assert report["cached"] == 3 and report["cooked"] == 0
    for node in ("make", "move", "again"):
        entry = report["nodes"][node]
        assert entry["status"] == "cached" and len(entry["key"]) == 64
        assert (out / entry["outputs"]["hair"]).is_file()
    hair = read_strands(out / "again.hair.usdc")
    assert hair.num_strands == 3
    assert np.allclose(hair.fixed_points()[:, 0, 1], 5.0)  # 0 + 2 + 3


def test_param_change_recooks_only_downstream(tmp_path, registry):
    g = write(tmp_path / "g.yaml", CHAIN)
    cache, out = tmp_path / "cache", tmp_path / "out"
    cook(g, registry, cache, out)
    g.write_text(CHAIN.replace("dy: 2.0", "dy: 4.0"))
    assert cook(g, registry, cache, out) == dict(make="cached", move="cooked", again="cooked")
    assert np.allclose(read_strands(out / "again.hair.usdc").fixed_points()[:, 0, 1], 7.0)
    # A graph parameter change reaches the nodes that use it.
    assert cook(g, registry, cache, out, overrides={"start": "1.5"}) == dict(
        make="cooked", move="cooked", again="cooked")
    # Going back to the first values finds everything cached.
    g.write_text(CHAIN)
    assert set(cook(g, registry, cache, out).values()) == {"cached"}


def test_extra_files_reach_the_run_folder(tmp_path, registry):
    g = write(tmp_path / "g.yaml", CHAIN)
    out = tmp_path / "out"
    cook(g, registry, tmp_path / "cache", out)
    assert (out / "move.note.txt").read_text() == "moved by 2.0\n"
    report = json.loads((out / "cook.json").read_text())
    assert report["nodes"]["move"]["extras"] == ["move.note.txt"]


def test_review_stage_has_a_variant_per_curve_node(tmp_path, registry):
    from pxr import Usd

    g = write(tmp_path / "g.yaml", CHAIN)
    out = tmp_path / "out"
    cook(g, registry, tmp_path / "cache", out)
    stage = Usd.Stage.Open(str(out / "hair.usda"))
    vset = stage.GetPrimAtPath("/Hair").GetVariantSets().GetVariantSet("stage")
    assert vset.GetVariantNames() == ["again", "make", "move"]
    assert vset.GetVariantSelection() == "again"


def test_target_node_cooks_only_what_it_needs(tmp_path, registry):
    g = write(tmp_path / "g.yaml", CHAIN)
    assert cook(g, registry, tmp_path / "c", tmp_path / "o", target="move") == dict(
        make="cooked", move="cooked")
    assert not (tmp_path / "o" / "again.hair.usdc").exists()


def test_cache_modes(tmp_path, registry):
    g = write(tmp_path / "g.yaml", CHAIN)
    cache, out = tmp_path / "cache", tmp_path / "out"
    assert set(cook(g, registry, cache, out, mode="off").values()) == {"cooked"}
    assert not cache.exists()  # off never touches the cache
    assert set(cook(g, registry, cache, out, mode="read").values()) == {"cooked"}
    assert not (cache / "entries").exists()  # read never writes
    assert set(cook(g, registry, cache, out, mode="auto").values()) == {"cooked"}
    assert set(cook(g, registry, cache, out, mode="read").values()) == {"cached"}
    assert set(cook(g, registry, cache, out, mode="write").values()) == {"cooked"}
    assert set(cook(g, registry, cache, out, mode="auto").values()) == {"cached"}
    assert (out / "again.hair.usdc").is_file()


def test_file_content_change_recooks(tmp_path, registry):
    text = write(tmp_path / "lines.txt", "a\nb\n")
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          lines: {type: CountLines, params: {path: lines.txt}}
    """)
    out = tmp_path / "out"
    assert cook(g, registry, tmp_path / "c", out) == {"lines": "cooked"}
    assert cook(g, registry, tmp_path / "c", out) == {"lines": "cached"}
    text.write_text("a\nb\nc\n")
    assert cook(g, registry, tmp_path / "c", out) == {"lines": "cooked"}
    assert json.loads((out / "lines.count.json").read_text())["value"] == 3


def test_node_failure_is_bad_input_naming_the_node(tmp_path, registry):
    write(tmp_path / "lines.txt", "bad\n")
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          lines: {type: CountLines, params: {path: lines.txt}}
    """)
    with pytest.raises(DataError) as info:
        cook(g, registry, tmp_path / "c", tmp_path / "o")
    assert info.value.node == "lines" and "the file says bad" in str(info.value)
    assert not list((tmp_path / "c" / "tmp").iterdir())  # the failed cook left nothing


OVERRIDE = """#usda 1.0
over "Hair"
{{
    over "Strands"
    {{
        point3f[] points = [{points}]
    }}
}}
"""


def test_override_layer_composes_and_recooks_downstream(tmp_path, registry):
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          make: {type: MakeStrands, params: {count: 1, points: 2}, override: fix.usda}
          move: {type: Offset, inputs: {hair: make}, params: {dy: 1.0}}
    """)
    fix = tmp_path / "fix.usda"
    fix.write_text(OVERRIDE.format(points="(0, 100, 0), (0, 110, 0)"))
    cache, out = tmp_path / "cache", tmp_path / "out"
    assert cook(g, registry, cache, out) == dict(make="cooked", move="cooked")
    moved = read_strands(out / "move.hair.usdc").points
    assert np.allclose(moved[:, 1], [101.0, 111.0])  # downstream read the override
    # The node's own layer is untouched; the override file is never written.
    assert np.allclose(read_strands(out / "make.hair.usdc").points[:, 1], [0.0, 10.0])
    before = fix.read_text()
    assert cook(g, registry, cache, out) == dict(make="cached", move="cached")
    assert fix.read_text() == before
    fix.write_text(OVERRIDE.format(points="(0, 200, 0), (0, 210, 0)"))
    assert cook(g, registry, cache, out) == dict(make="cached", move="cooked")
    assert np.allclose(read_strands(out / "move.hair.usdc").points[:, 1], [201.0, 211.0])


def test_memo_pieces_survive_a_failed_cook(tmp_path, registry, monkeypatch):
    counter = tmp_path / "built.txt"
    counter.write_text("")
    monkeypatch.setenv("HAIRGRAPH_TEST_COUNTER", str(counter))
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        params:
          fail: {type: int, default: 2}
        nodes:
          p: {type: Pieces, params: {count: 4, fail_at: "${fail}"}}
    """)
    with pytest.raises(DataError, match="piece 2 failed"):
        cook(g, registry, tmp_path / "c", tmp_path / "o")
    assert counter.read_text().split("\n")[:-1] == ["built 0", "built 1"]
    assert cook(g, registry, tmp_path / "c", tmp_path / "o", overrides={"fail": "-1"}) == {
        "p": "cooked"}
    # Pieces 0 and 1 were reused; only 2 and 3 were built by the second cook.
    assert counter.read_text().split("\n")[:-1] == ["built 0", "built 1", "built 2", "built 3"]
    assert json.loads((tmp_path / "o" / "p.count.json").read_text())["value"] == 0 + 1 + 4 + 9
