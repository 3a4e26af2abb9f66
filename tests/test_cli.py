"""The command line: exit codes, one-line errors, progress protocols, documentation."""

import json
import os
import subprocess
import sys

import pytest

import hairgraph.registry
from hairgraph.cli import main

from helpers import CHAIN, FIXTURE_NODES, fixture_registry, write


@pytest.fixture(autouse=True)
def with_test_nodes(monkeypatch):
    monkeypatch.setattr(hairgraph.registry, "_DEFAULT", fixture_registry())


def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_ok_and_bad(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, out, _ = run(["check", g], capsys)
    assert code == 0 and "ok (3 nodes: make -> move -> again)" in out
    bad = write(tmp_path / "bad.yaml", CHAIN.replace("Offset", "Ofset", 1))
    code, out, err = run(["check", bad], capsys)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "bad.yaml:7: node 'move': type: unknown node type 'Ofset'" in err


def test_run_writes_results_and_report(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    out_dir = tmp_path / "res"
    code, out, _ = run(["run", g, "-o", out_dir, "--cache", tmp_path / "c", "--progress",
                        "none"], capsys)
    assert code == 0 and "3 cooked, 0 cached" in out
    report = json.loads((out_dir / "cook.json").read_text())
    assert [n["status"] for n in report["nodes"].values()] == ["cooked"] * 3
    assert all(n["peak_memory_mb"] > 0 for n in report["nodes"].values())
    code, out, _ = run(["run", g, "-o", out_dir, "--cache", tmp_path / "c"], capsys)
    assert "0 cooked, 3 cached" in out


def test_run_single_node_and_unknown_node(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, out, _ = run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c",
                        "--node", "move"], capsys)
    assert code == 0 and "2 nodes" in out
    code, _, err = run(["run", g, "--node", "nope", "--cache", tmp_path / "c"], capsys)
    assert code == 2 and "--node: no node named 'nope'" in err


def test_openjd_progress_lines(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, out, _ = run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c",
                        "--progress", "openjd"], capsys)
    assert code == 0
    lines = out.splitlines()
    progress = [float(x.split(": ")[1]) for x in lines if x.startswith("openjd_progress: ")]
    status = [x for x in lines if x.startswith("openjd_status: ")]
    assert progress == sorted(progress) and progress[-1] == 100.0 and len(progress) >= 3
    assert any("make (MakeStrands) [1/3]" in s for s in status)
    assert all(x.startswith(("openjd_progress: ", "openjd_status: ")) for x in lines)


def test_summary_shows_cache_state(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, out, _ = run(["summary", g, "--cache", tmp_path / "c"], capsys)
    assert code == 0 and out.count("to cook") == 3
    run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c", "--node", "make"], capsys)
    code, out, _ = run(["summary", g, "--cache", tmp_path / "c"], capsys)
    assert out.count("to cook") == 2 and out.count("cached") == 1


def test_nodes_documents_ports_and_params(capsys):
    code, out, _ = run(["nodes"], capsys)
    assert code == 0
    assert "Resample (version 2)" in out and "ReadStrands (version 1)" in out
    assert "param  samples: int, range [2, 10000], unit points, default 100" in out
    code, out, _ = run(["nodes", "Resample", "--schema"], capsys)
    schema = json.loads(out)
    assert schema["properties"]["samples"]["minimum"] == 2
    code, _, err = run(["nodes", "Nope"], capsys)
    assert code == 2 and "unknown node type 'Nope'" in err


def test_graph_formats(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, out, _ = run(["graph", g, "--format", "dot"], capsys)
    assert code == 0 and out.startswith('digraph "chain"') and '"make" -> "move"' in out
    code, out, _ = run(["graph", g, "--format", "mermaid"], capsys)
    assert out.startswith("flowchart LR") and "move -->|hair → hair| again" in out


def test_bad_param_syntax_and_value(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, _, err = run(["check", g, "-p", "start"], capsys)
    assert code == 2 and "expected NAME=VALUE" in err
    code, _, err = run(["check", g, "-p", "start=tall"], capsys)
    assert code == 2 and "-p start: expected a value of type float" in err


def test_internal_error_exit_1(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", "hairgraph: 1\nnodes:\n  x: {type: Explode}\n")
    code, _, err = run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c"], capsys)
    assert code == 1 and "internal error: ZeroDivisionError: boom" in err
    assert "Traceback" not in err and "--debug" in err
    code, _, err = run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c",
                        "--debug"], capsys)
    assert code == 1 and "Traceback" in err


def test_validate_and_view_commands(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c"], capsys)
    code, out, _ = run(["validate", *sorted((tmp_path / "o").glob("*.usd*"))], capsys)
    assert code == 0 and out.count(": ok") == 4  # three curve layers and the review stage
    broken = tmp_path / "broken.usda"
    broken.write_text('#usda 1.0\ndef BasisCurves "C" {\n int[] curveVertexCounts = [3]\n'
                      ' point3f[] points = [(0,0,0)]\n}\n')
    code, out, err = run(["validate", broken], capsys)
    assert code == 2 and "broken.usda" in out
    code, out, _ = run(["view", tmp_path / "o" / "again.hair.usdc", "-o", tmp_path / "v.png",
                        "--size", "200", "150"], capsys)
    assert code == 0 and (tmp_path / "v.png").stat().st_size > 0
    code, out, _ = run(["view", tmp_path / "o" / "again.hair.usdc", "-o", tmp_path / "v2.png",
                        "--size", "120", "100", "--views", "front,side"], capsys)
    from PIL import Image

    assert code == 0 and Image.open(tmp_path / "v2.png").size == (240, 100)
    code, _, err = run(["view", tmp_path / "missing.usdc"], capsys)
    assert code == 2 and "missing.usdc: file not found" in err


def test_subprocess_exit_codes(tmp_path):
    env = dict(os.environ, HAIRGRAPH_NODE_PATH=str(FIXTURE_NODES))
    good = write(tmp_path / "g.yaml", CHAIN)
    bad = write(tmp_path / "bad.yaml", "hairgraph: 1\nnodes:\n  a: {type: Nope}\n")

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "hairgraph.cli", *map(str, args)],
                              env=env, capture_output=True, text=True)

    assert cli("check", good).returncode == 0
    result = cli("check", bad)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().count("\n") == 0
    assert cli("--help").returncode == 0 and "exit codes" in cli("--help").stdout


def test_progress_bar_on_request(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", CHAIN)
    code, _, err = run(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c",
                        "--progress", "bar"], capsys)
    assert code == 0
    frames = err.split("\r")
    assert any("100.0%" in f for f in frames) and any("[" in f and "#" in f for f in frames)
    assert err.endswith("\n")


def test_demo_graph_checks_and_documents(capsys):
    from helpers import REPO

    graphs = sorted(p.name for p in (REPO / "pipelines").glob("*.yaml"))
    assert {"demo.yaml", "build_database.yaml", "single_view.yaml"} <= set(graphs)
    for graph in graphs:
        code, out, _ = run(["check", REPO / "pipelines" / graph], capsys)
        assert code == 0 and ": ok (" in out
    # the toy graph `hairgraph warmup` cooks at install (it covers the demo's node types)
    code, out, _ = run(["check", REPO / "hairgraph" / "data" / "warmup.yaml"], capsys)
    assert code == 0 and ": ok (13 nodes" in out


def test_convert_real_files(tmp_path, capsys, shared_data):
    from hairgraph.usd_io import read_strands

    dest = tmp_path / "bangs.usdc"
    code, out, _ = run(["convert", shared_data / "formats" / "Bangs_100.data", dest], capsys)
    assert code == 0 and "100 strands, 1165 points" in out
    hair = read_strands(dest)
    assert hair.num_strands == 100 and hair.num_points == 1165
    code, _, err = run(["convert", shared_data / "formats" / "Bangs_100.abc", tmp_path / "x.usdc"],
                       capsys)
    assert code == 2 and "Bangs_100.abc" in err and ".abc" in err and "Traceback" not in err
    code, _, err = run(["convert", tmp_path / "nope.hair", tmp_path / "x.usdc"], capsys)
    assert code == 2 and "nope.hair" in err


def test_formats_lists_every_reader(capsys):
    code, out, _ = run(["formats"], capsys)
    for ext in (".data", ".hair", ".tfx", ".ply", ".obj", ".usd", ".usdc"):
        assert ext in out
