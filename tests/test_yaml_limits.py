"""YAML alias bombs are refused at load time, with the line of the offending alias: before
the graph is built (nothing walks the expanded tree) and with a small memory peak. (The wall
times: benchmarks/hostile_inputs.py.)"""

import subprocess
import sys
import tracemalloc

import pytest

from hairgraph import graph as graph_module
from hairgraph.cli import main
from hairgraph.yaml_lines import ALIAS_BUDGET, YamlError, load_yaml

from helpers import REPO, write


def sequence_bomb(levels: int = 9, width: int = 9, indent: str = "") -> list[str]:
    """``a0: &a0 [x, ...]``, ``a1: &a1 [*a0, ...]``, ... : width**levels values in a few lines."""
    lines = [f"{indent}a0: &a0 [" + ", ".join(["x"] * width) + "]"]
    for i in range(1, levels):
        lines.append(f"{indent}a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]")
    return lines


def mapping_bomb(levels: int = 9, width: int = 9, indent: str = "") -> list[str]:
    """The "billion laughs" shape with mappings: each level a mapping of width aliases."""
    lines = [f"{indent}l0: &l0 {{" + ", ".join(f"k{j}: lol" for j in range(width)) + "}"]
    for i in range(1, levels):
        lines.append(f"{indent}l{i}: &l{i} {{"
                     + ", ".join(f"k{j}: *l{i - 1}" for j in range(width)) + "}")
    return lines


def bomb_graph(tmp_path, lines: list[str], last: str):
    """A graph whose LoadExample ``rotate`` param is the bomb (anchors under a param key)."""
    text = "\n".join([
        "hairgraph: 1",
        "nodes:",
        "  ex:",
        "    type: LoadExample",
        "    params:",
        "      path: x.usda",
        "      rotate:",
        *lines,
        f"        value: *{last}",
    ]) + "\n"
    return write(tmp_path / "bomb.yaml", text)


def check_fails_fast(capsys, graph, line_hint: str):
    """`hairgraph check` refuses the bomb while loading the YAML: the graph is never built
    (its params never walked) and the traced memory peak stays small."""
    builds = []
    with pytest.MonkeyPatch.context() as mp:
        build = graph_module._build
        mp.setattr(graph_module, "_build", lambda *a, **k: builds.append(1) or build(*a, **k))
        tracemalloc.start()
        try:
            code = main(["check", str(graph)])
        finally:
            peak = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
    _, err = capsys.readouterr()
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("hairgraph: error:") and "bomb.yaml:" in err
    assert "nested aliases expand too far" in err and line_hint in err
    assert builds == [], "the graph was built from the bomb"
    assert peak < 16, f"{peak:.1f} MiB"  # 9**9 expanded values would be GBs


def test_sequence_bomb_refused_fast(tmp_path, capsys):
    graph = bomb_graph(tmp_path, sequence_bomb(indent="        "), "a8")
    # the alias that first crosses the budget: a4 (66,430 nodes) used inside a5, line 13
    check_fails_fast(capsys, graph, "bomb.yaml:13:")


def test_mapping_bomb_refused_fast(tmp_path, capsys):
    graph = bomb_graph(tmp_path, mapping_bomb(indent="        "), "l8")
    check_fails_fast(capsys, graph, "alias *l")


def test_bomb_as_subprocess_exits_2_quickly(tmp_path):
    graph = bomb_graph(tmp_path, sequence_bomb(indent="        "), "a8")
    # (timeout: only so that a regression fails instead of hanging the suite)
    result = subprocess.run([sys.executable, "-m", "hairgraph.cli", "check", str(graph)],
                            capture_output=True, text=True, cwd=REPO, timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert "bomb.yaml:13:" in result.stderr
    assert "nested aliases expand too far" in result.stderr  # the load-time refusal


@pytest.mark.parametrize("make", [sequence_bomb, mapping_bomb])
def test_load_yaml_names_the_alias_line(make):
    lines = make()
    with pytest.raises(YamlError) as info:
        load_yaml("\n".join(lines) + "\n")
    # width 9: level 4 stands for ~66k (sequences) / ~130k (mappings) nodes; it is the
    # level-5 or level-4 line that crosses the budget, never the definition of a0
    assert info.value.line in (5, 6)
    assert "*" in info.value.message


def test_a_bomb_that_is_never_used_is_still_refused():
    # the definitions alone describe the expansion: refused without a final use
    with pytest.raises(YamlError):
        load_yaml("\n".join(sequence_bomb()) + "\n")


def test_recursive_alias_refused():
    with pytest.raises(YamlError) as info:
        load_yaml("a: &x [1, *x]\n")
    assert info.value.line == 1 and "recursive" in info.value.message


def test_normal_aliases_and_merge_keys_still_work():
    doc = load_yaml(
        "base: &b {p: 1, q: [1, 2]}\n"
        "copy: *b\n"
        "merged: {<<: *b, r: 3}\n"
        "list: &l [1, 2, 3]\n"
        "again: [*l, *l]\n")
    assert doc["copy"] == {"p": 1, "q": [1, 2]}
    assert doc["merged"] == {"p": 1, "q": [1, 2], "r": 3}
    assert doc["again"] == [[1, 2, 3], [1, 2, 3]]


def test_aliases_up_to_the_budget_are_fine():
    # one anchor of ~1000 nodes used 99 times stays under the budget; 101 uses does not
    width = 999
    anchor = "a: &a [" + ", ".join(["1"] * width) + "]\n"
    assert 99 * (width + 1) <= ALIAS_BUDGET < 101 * (width + 1)
    doc = load_yaml(anchor + "b: [" + ", ".join(["*a"] * 99) + "]\n")
    assert len(doc["b"]) == 99
    with pytest.raises(YamlError) as info:
        load_yaml(anchor + "b:\n" + "".join("  - *a\n" for _ in range(101)))
    assert info.value.line == 2 + 101  # the 101st alias crosses the budget


def test_normal_alias_in_a_graph_checks_ok(tmp_path, capsys):
    graph = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: &tp {count: 10, points: 8}}
          other: {type: GenerateCurves, params: *tp}
          r: {type: Resample, inputs: {hair: tuft.hair}, params: {samples: 5}}
        """)
    code = main(["check", str(graph)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "ok" in out
