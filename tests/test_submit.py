"""``hairgraph submit``: the OpenJD job bundle, the fan-out pieces, host requirements,
``openjd check`` on the shipped graphs, and the engine's pieces mode."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import hairgraph.registry
from hairgraph.cli import main
from hairgraph.cook import Cooker
from hairgraph.errors import DataError
from hairgraph.farm.graph_refs import param_users
from hairgraph.farm.pieces import format_pieces, parse_pieces
from hairgraph.farm.steps import plan_steps
from hairgraph.graph import load_graph
from hairgraph.registry import build_registry

from helpers import REPO, write

OPENJD = Path(sys.executable).with_name("openjd")

#: A fan-out node for the engine tests: one memo_map piece per unit of ``count``; its
#: builds are logged to the file ``log`` names, so a test sees which pieces were built.
FAN_NODES = '''
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


def build_square(folder, i, log):
    with open(log, "a") as f:
        f.write(f"{i}\\n")
    (folder / "v.txt").write_text(str(i * i))


class Squares(Node):
    """Sum of i*i over `count` pieces, each piece one memo_map piece (test data)."""

    version = 1
    outputs = [Output("total", "Json", "the sum")]
    params = [Param("count", "int", default=5, minimum=1, doc="pieces"),
              Param("log", "path", path_kind="any", doc="build log", affects_result=False),
              Param("workers", "int", default=3, minimum=1, doc="processes",
                    affects_result=False)]

    @classmethod
    def fan_out(cls, params, inputs):
        return params["count"]

    def compute(self, ctx: Context) -> dict:
        pieces = [({"i": i}, (i, ctx.params["log"])) for i in range(ctx.params["count"])]
        folders = ctx.memo_map(pieces, build_square, workers=1)
        return {"total": sum(int((f / "v.txt").read_text()) for f in folders)}


class MakeField(Node):
    """A 2x2x2 field whose directions int8 cannot hold exactly (test data)."""

    version = 1
    outputs = [Output("field", "Field3D", "the field")]

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.hair.field import OrientationField
        from hairgraph.hair.grid import Grid

        d = np.zeros((2, 2, 2, 3), np.float32)
        d[..., 0], d[..., 1] = 0.6, 0.8
        full = np.ones((2, 2, 2), bool)
        return {"field": OrientationField(Grid(np.zeros(3), 2.0, (2, 2, 2)), d, full, full,
                                          np.ones((2, 2, 2), np.float32))}


class MakeImage(Node):
    """A half-format image whose float32 pixels half cannot hold exactly (a render's)."""

    version = 1
    outputs = [Output("image", "Image", "the image")]

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.image_io import Image

        pixels = np.full((2, 2, 3), 0.1, np.float32)
        return {"image": Image(pixels, ("R", "G", "B"), "linear", None, "MakeImage", 16,
                               "half")}


class SumField(Node):
    """The sum of a field's x directions (test data)."""

    version = 1
    inputs = [Input("field", "Field3D", "a field")]
    outputs = [Output("sum", "Json", "the sum")]

    def compute(self, ctx: Context) -> dict:
        return {"sum": float(ctx.inputs["field"].direction[..., 0].sum())}


class SumImage(Node):
    """The sum of an image's pixels (test data)."""

    version = 1
    inputs = [Input("image", "Image", "an image")]
    outputs = [Output("sum", "Json", "the sum")]

    def compute(self, ctx: Context) -> dict:
        return {"sum": float(ctx.inputs["image"].pixels.astype("float64").sum())}


class Plain(Node):
    """A node without pieces (test data)."""

    version = 1
    outputs = [Output("n", "Json", "a number")]

    def compute(self, ctx: Context) -> dict:
        return {"n": 1}
'''

FAN_GRAPH = """
hairgraph: 1
name: fan
params:
  log: {type: path, default: build.log}
nodes:
  squares: {type: Squares, params: {count: 5, log: "${log}"}}
  plain: {type: Plain}
"""


@pytest.fixture
def fan(tmp_path, monkeypatch):
    """A graph with the fan-out node type registered (in-process and for subprocesses)."""
    nodes = write(tmp_path / "nodes" / "fan_nodes.py", FAN_NODES).parent
    registry = build_registry(extra_folders=[nodes], entry_points=False)
    monkeypatch.setattr(hairgraph.registry, "_DEFAULT", registry)
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", str(nodes))
    graph_file = write(tmp_path / "fan.yaml", FAN_GRAPH)
    return tmp_path, graph_file, registry


def built(log: Path) -> list[int]:
    return sorted(int(x) for x in log.read_text().split()) if log.exists() else []


# Piece ranges --------------------------------------------------------------------------
def test_piece_ranges_known_answers():
    assert parse_pieces("0-4") == {0, 1, 2, 3, 4}
    assert parse_pieces("3") == {3}
    assert parse_pieces("0-4,7, 10-20:5") == {0, 1, 2, 3, 4, 7, 10, 15, 20}
    assert format_pieces([5, 0, 1, 2, 9, 10]) == "0-2,5,9-10"
    assert format_pieces(parse_pieces("2-6:2")) == "2,4,6"


@pytest.mark.parametrize("text", ["", "a", "4-2", "-1", "1-5:0", "0-99999999"])
def test_bad_piece_ranges_are_one_line_errors(text):
    with pytest.raises(DataError) as err:
        parse_pieces(text)
    assert err.value.field == "--pieces" and "\n" not in str(err.value)


# The engine's pieces mode --------------------------------------------------------------
def test_pieces_build_only_the_selection_then_the_merge_builds_the_rest(fan):
    folder, graph_file, registry = fan
    log = folder / "build.log"
    graph = load_graph(graph_file, registry=registry)
    cooker = Cooker(graph, cache_dir=folder / "cache", pieces=parse_pieces("1-2,9"))
    results = cooker.run(None, target="squares")
    assert [r.status for r in results] == ["pieces"]
    done = cooker.pieces_built
    assert (done.selected, done.built, done.stored, done.total, done.skipped) == \
        ([1, 2], 2, 0, 5, 1)
    assert built(log) == [1, 2]
    assert not Cooker(graph, cache_dir=folder / "cache").is_cached("squares")
    again = Cooker(graph, cache_dir=folder / "cache", pieces=parse_pieces("0-2"))
    again.run(None, target="squares")
    assert (again.pieces_built.built, again.pieces_built.stored) == (1, 2)
    merge = Cooker(graph, cache_dir=folder / "cache")
    merge.run(folder / "out", target="squares")
    assert built(log) == [0, 1, 2, 3, 4]  # every piece exactly once
    report = json.loads((folder / "out" / "cook.json").read_text())
    assert report["nodes"]["squares"]["status"] == "cooked"
    assert json.loads((folder / "out" / "squares.total.json").read_text())["value"] == 30


def test_pieces_of_a_cached_node_build_nothing(fan):
    folder, graph_file, registry = fan
    graph = load_graph(graph_file, registry=registry)
    Cooker(graph, cache_dir=folder / "cache").run(None, target="squares")
    (folder / "build.log").unlink()
    cooker = Cooker(graph, cache_dir=folder / "cache", pieces=parse_pieces("0-4"))
    assert [r.status for r in cooker.run(None, target="squares")] == ["cached"]
    assert cooker.pieces_built is None and built(folder / "build.log") == []


def test_pieces_errors(fan, capsys):
    folder, graph_file, registry = fan
    graph = load_graph(graph_file, registry=registry)
    with pytest.raises(DataError, match="give --node NAME"):
        Cooker(graph, cache_dir=folder / "c", pieces=frozenset({0})).run(None)
    with pytest.raises(DataError, match="cache mode auto or write"):
        Cooker(graph, cache_dir=folder / "c", mode="off",
               pieces=frozenset({0})).run(None, target="squares")
    with pytest.raises(DataError, match="builds no pieces") as err:
        Cooker(graph, cache_dir=folder / "c", pieces=frozenset({0})).run(None, target="plain")
    assert err.value.node == "plain" and err.value.field == "--pieces"
    code = main(["run", str(graph_file), "--node", "squares", "--pieces", "x", "--cache-only",
                 "--cache", str(folder / "c")])
    assert code == 2 and "--pieces: 'x' is not a piece index" in capsys.readouterr().err


def test_cache_only_writes_no_output_folder(fan, capsys):
    folder, graph_file, _ = fan
    code = main(["run", str(graph_file), "-o", str(folder / "out"), "--cache",
                 str(folder / "c"), "--cache-only"])
    assert code == 0 and not (folder / "out").exists()
    assert "2 nodes, 2 cooked, 0 cached" in capsys.readouterr().out
    code = main(["run", str(graph_file), "-o", str(folder / "out"), "--cache", str(folder / "c")])
    assert code == 0 and "2 nodes, 0 cooked, 2 cached" in capsys.readouterr().out


def test_a_failing_task_prints_openjd_fail(fan, capsys):
    folder, graph_file, _ = fan
    code = main(["run", str(graph_file), "--node", "nope", "--progress", "openjd"])
    out = capsys.readouterr().out
    assert code == 2
    assert out.strip().splitlines()[-1].startswith("openjd_fail: error: ")
    assert "no node named 'nope'" in out


@pytest.mark.parametrize("make, total, exact", [
    ("MakeField", "SumField", 4.8), ("MakeImage", "SumImage", 1.2)])
def test_a_result_is_the_same_whether_its_input_was_just_cooked_or_cached(
        fan, make, total, exact):
    """A lossy artifact (Field3D's int8 directions, a render's pixels written as half)
    reaches the next node as written, so a farm task reading it from the cache gets what a
    single local run got."""
    folder, _, registry = fan
    graph = load_graph(write(folder / "lossy.yaml", f"""
        hairgraph: 1
        nodes:
          make: {{type: {make}}}
          total: {{type: {total}, inputs: {{{make[4:].lower()}: make}}}}
        """), registry=registry)
    Cooker(graph, cache_dir=folder / "one").run(folder / "one_run")
    Cooker(graph, cache_dir=folder / "two").run(None, target="make")  # a farm task
    Cooker(graph, cache_dir=folder / "two").run(folder / "two_runs")
    one, two = (json.loads((folder / f / "total.sum.json").read_text())["value"]
                for f in ("one_run", "two_runs"))
    assert one == two and one != pytest.approx(exact, abs=1e-7)  # as written, both times
    assert one == pytest.approx(exact, abs=0.05)


# Steps ---------------------------------------------------------------------------------
def _steps(graph_file: Path, chain_cheap=False, params=None):
    graph = load_graph(graph_file, params or {})
    return {s.name: s for s in plan_steps(graph, param_users(graph_file),
                                          chain_cheap=chain_cheap)}


def test_demo_steps_follow_the_edges_with_fan_out_and_merge_steps():
    steps = _steps(REPO / "pipelines" / "demo.yaml")
    graph = load_graph(REPO / "pipelines" / "demo.yaml")
    assert len(steps) == len(graph.nodes) + 2 + 1  # two fan-out nodes, one publish step
    assert steps["styles_pieces"].pieces == 6 and steps["database_pieces"].pieces == 6
    assert steps["styles"].depends == ["styles_pieces"]
    assert steps["database_pieces"].depends == ["styles"]
    assert steps["retrieve"].depends == ["database", "nearest", "photo", "pose", "strokes"]
    assert steps["trim"].depends == ["database", "photo", "pose", "skin"]
    assert steps["publish"].depends == ["inspect", "trim"]  # the sinks
    for name, spec in graph.nodes.items():  # every edge is a dependency of the node's
        first = steps.get(f"{name}_pieces", steps[name])  # first step
        assert set(first.depends) == {u for u, _ in spec.inputs.values()}


def test_chains_of_cheap_nodes_share_a_step():
    steps = _steps(REPO / "pipelines" / "demo.yaml", chain_cheap=True)
    assert steps["camera+photo"].nodes == ["camera", "photo"]
    assert steps["cut+deform"].nodes == ["cut", "deform"]
    assert steps["skin+trim"].nodes == ["skin", "trim"]
    assert steps["fit"].depends == ["cut+deform", "pose"]
    assert "photo" not in steps and "styles_pieces" in steps  # fan-out nodes never chain


def test_host_requirements_from_the_declarations():
    steps = _steps(REPO / "pipelines" / "build_database.yaml", params={"workers": "3"})
    assert steps["database_pieces"].cores == 3 and steps["database"].cores == 3
    assert steps["database"].memory_mb == 3072 and steps["styles"].memory_mb == 2048
    assert steps["database_pieces"].pieces == 82 == steps["styles_pieces"].pieces


# Bundles -------------------------------------------------------------------------------
def submit(graph_file, bundle, *extra) -> tuple[int, dict]:
    code = main(["submit", str(graph_file), "--bundle", str(bundle), *map(str, extra)])
    template = yaml.safe_load((bundle / "template.yaml").read_text()) if code == 0 else {}
    return code, template


def openjd_check(bundle: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(OPENJD), "check", str(bundle / "template.yaml")],
                          capture_output=True, text=True)


@pytest.mark.parametrize("graph, extra", [
    ("demo.yaml", []), ("demo.yaml", ["--chain-cheap"]), ("build_database.yaml", []),
    ("single_view.yaml", ["--wedge", "yaw=0,15,30"]),
], ids=["demo", "demo-chained", "build_database", "single_view-wedged"])
def test_openjd_check_passes_on_every_generated_template(tmp_path, graph, extra, capsys):
    graph_file = REPO / "pipelines" / graph
    code, template = submit(graph_file, tmp_path / "b", *extra)
    assert code == 0, capsys.readouterr().err
    checked = openjd_check(tmp_path / "b")
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "passes validation checks" in checked.stdout
    assert template["specificationVersion"] == "jobtemplate-2023-09"
    if extra[:1] == ["--wedge"]:  # each reached step has one task per yaw
        spaces = [s.get("parameterSpace", {}) for s in template["steps"]]
        yaws = [d for sp in spaces for d in sp.get("taskParameterDefinitions", [])
                if d["name"] == "yaw"]
        assert yaws and all(d["range"] == ["0", "15", "30"] for d in yaws)


def test_demo_bundle_contents(tmp_path, capsys):
    code, template = submit(REPO / "pipelines" / "demo.yaml", tmp_path / "b", "--chunk", "4",
                            "-p", "yaw=10", "--cache", tmp_path / "cache", "-o", tmp_path / "o")
    assert code == 0
    printed = capsys.readouterr().out
    assert "styles_pieces" in printed and "2 task(s)" in printed
    assert f"-p file://{tmp_path / 'b' / 'job_params.yaml'} --step publish" in printed
    params = {p["name"]: p for p in template["parameterDefinitions"]}
    assert params["CacheDir"]["type"] == params["OutDir"]["type"] == "PATH"
    assert params["Graph"]["type"] == "PATH" and "default" not in params["Graph"]
    assert params["yaw"] == {"name": "yaw", "type": "FLOAT", "default": 10.0,
                             "description": "graph parameter yaw (float)"}
    steps = {s["name"]: s for s in template["steps"]}
    pieces = steps["database_pieces"]
    assert template["extensions"] == ["TASK_CHUNKING"]
    chunk = pieces["parameterSpace"]["taskParameterDefinitions"][0]
    assert chunk["type"] == "CHUNK[INT]" and chunk["range"] == "0-5"
    assert chunk["chunks"]["defaultTaskCount"] == 4
    args = pieces["script"]["actions"]["onRun"]["args"]
    assert args[:6] == ["run", "{{Param.Graph}}", "--cache", "{{Param.CacheDir}}",
                        "--progress", "openjd"]
    assert args[6:11] == ["--node", "database", "--cache-only", "--pieces",
                          "{{Task.Param.Piece}}"]
    assert "yaw={{Param.yaw}}" in args
    assert steps["retrieve"]["dependencies"] == [{"dependsOn": d} for d in
                                                  ["database", "nearest", "photo", "pose",
                                                   "strokes"]]
    amounts = {a["name"]: a["min"] for a in pieces["hostRequirements"]["amounts"]}
    assert amounts == {"amount.worker.vcpu": 2, "amount.worker.memory": 3072}
    publish = steps["publish"]["script"]["actions"]["onRun"]["args"]
    assert "-o" in publish and "--node" not in publish
    values = yaml.safe_load((tmp_path / "b" / "parameter_values.yaml").read_text())
    as_dict = {v["name"]: v["value"] for v in values["parameterValues"]}
    assert as_dict["CacheDir"] == str(tmp_path / "cache") and as_dict["yaw"] == 10.0
    assert as_dict == yaml.safe_load((tmp_path / "b" / "job_params.yaml").read_text())


def test_submit_of_a_graph_that_does_not_check_is_one_line(tmp_path, capsys):
    bad = write(tmp_path / "bad.yaml", "hairgraph: 1\nnodes:\n  a: {type: Nope}\n")
    code, _ = submit(bad, tmp_path / "b")
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "unknown node type 'Nope'" in err
    assert not (tmp_path / "b").exists()


def test_submit_errors(tmp_path, capsys):
    demo = REPO / "pipelines" / "demo.yaml"
    code, _ = submit(demo, tmp_path / "b", "--chunk", "0")
    assert code == 2 and "--chunk must be at least 1" in capsys.readouterr().err
    code, _ = submit(demo, tmp_path / "b", "--wedge", f"style={tmp_path}/none/*.png")
    assert code == 2 and "matches no file" in capsys.readouterr().err
    clash = write(tmp_path / "clash.yaml", """
        hairgraph: 1
        params:
          OutDir: {type: string, default: x}
        nodes:
          hair: {type: GenerateStyle, params: {style: bob_chin, roots: 100}}
        """)
    code, _ = submit(clash, tmp_path / "b")
    err = capsys.readouterr().err
    assert code == 2 and "clash.yaml: params.OutDir: graph parameter 'OutDir'" in err


def test_tasks_run_this_hairgraph_when_hairgraph_is_not_on_path(tmp_path, capsys,
                                                                monkeypatch):
    """A venv that is not activated: `openjd run` on this machine must still find the
    command, so the template names the running one's script; on PATH it stays `hairgraph`."""
    import sys

    demo = REPO / "pipelines" / "demo.yaml"
    script = Path(sys.executable).parent / "hairgraph"
    monkeypatch.setenv("PATH", str(tmp_path))  # no hairgraph here
    code, template = submit(demo, tmp_path / "b")
    hairgraph = next(p for p in template["parameterDefinitions"] if p["name"] == "Hairgraph")
    assert code == 0 and hairgraph["default"] == str(script)
    assert "not on PATH" in capsys.readouterr().out
    monkeypatch.setenv("PATH", str(script.parent))
    code, template = submit(demo, tmp_path / "b2")
    hairgraph = next(p for p in template["parameterDefinitions"] if p["name"] == "Hairgraph")
    assert code == 0 and hairgraph["default"] == "hairgraph"
