"""A run's output folder and cache keys against hostile edits: stale sublayers (F3), a failing
re-run (F11), override layers inside the output folder (F13)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from helpers import REPO, TWO_CURVES_USDA, write

LAYER = TWO_CURVES_USDA.replace("(0, 2, 0), (1, 0, 0)", "(0, %s, 0), (1, 0, 0)")

GRAPH = """
    hairgraph: 1
    params:
      f: {type: path, default: g.usda}
      samples: {type: int, default: 10}
    nodes:
      read: {type: ReadStrands, params: {path: "${f}"}}
      resample: {type: Resample, inputs: {hair: read}, params: {samples: "${samples}"}}
"""


def run(graph: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hairgraph.cli", "run", "--progress", "none",
                           str(graph), "-o", str(out), *args],
                          capture_output=True, text=True, cwd=REPO)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def test_editing_a_sublayer_recooks(tmp_path):
    """F3: a layer that only sublayers another is keyed on what it composes."""
    write(tmp_path / "g.usda", LAYER % "2")
    write(tmp_path / "o.usda", '#usda 1.0\n(\n    subLayers = [@./g.usda@]\n)\n')
    graph = write(tmp_path / "rs.yaml", GRAPH)
    assert run(graph, tmp_path / "out", "-p", f"f={tmp_path / 'o.usda'}").returncode == 0
    write(tmp_path / "g.usda", LAYER % "7")
    result = run(graph, tmp_path / "out", "-p", f"f={tmp_path / 'o.usda'}")
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "out" / "cook.json").read_text())
    assert report["cached"] == 0 and report["cooked"] == 2


def test_a_failing_run_leaves_the_folder_as_it_was(tmp_path):
    """F11: a changed param and a NaN input: exit 2 and the folder is all old."""
    write(tmp_path / "g.usda", LAYER % "2")
    write(tmp_path / "nan.usda", LAYER % "nan")
    graph = write(tmp_path / "rs.yaml", GRAPH)
    out = tmp_path / "m"
    assert run(graph, out).returncode == 0
    before = snapshot(out)
    result = run(graph, out, "-p", "samples=12", "-p", f"f={tmp_path / 'nan.usda'}")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert snapshot(out) == before


def test_a_rerun_with_fewer_nodes_removes_what_it_no_longer_makes(tmp_path):
    write(tmp_path / "g.usda", LAYER % "2")
    graph = write(tmp_path / "rs.yaml", GRAPH)
    out = tmp_path / "out"
    assert run(graph, out).returncode == 0
    assert (out / "resample.hair.usdc").is_file()
    result = run(graph, out, "--node", "read")
    assert result.returncode == 0, result.stderr
    assert not (out / "resample.hair.usdc").exists() and (out / "read.hair.usdc").is_file()


def test_an_override_inside_the_output_folder_is_refused(tmp_path):
    """F13: hairgraph never writes an override layer, so it refuses the folder holding one."""
    write(tmp_path / "g.usda", LAYER % "2")
    override = write(tmp_path / "out" / "hair.usda",
                     '#usda 1.0\nover "Hair"\n{\n    over "Strands"\n    {\n    }\n}\n')
    text = override.read_bytes()
    graph = write(tmp_path / "rs.yaml", GRAPH.replace(
        '{samples: "${samples}"}}', '{samples: "${samples}"}, override: out/hair.usda}'))
    result = run(graph, tmp_path / "out")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "override" in lines[0] and "resample" in lines[0]
    assert override.read_bytes() == text and not (tmp_path / "out" / "cook.json").exists()


def test_an_output_folder_that_is_a_file_is_bad_input(tmp_path):
    write(tmp_path / "g.usda", LAYER % "2")
    graph = write(tmp_path / "rs.yaml", GRAPH)
    (tmp_path / "taken").write_text("a file")
    result = run(graph, tmp_path / "taken")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "taken" in result.stderr and len(result.stderr.strip().splitlines()) == 1
