"""Farm tasks are idempotent: a ``hairgraph run`` task killed with SIGKILL part-way through a
cook and run again completes, and gives the same layers as a run that was never killed."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hairgraph.cli import main
from hairgraph.usd_io import read_strands

from farm_helpers import layers, seed_shared_pieces
from helpers import write

HAIRGRAPH = Path(sys.executable).with_name("hairgraph")

TOY = """
hairgraph: 1
name: kill_toy
nodes:
  styles:
    type: GenerateExamples
    params: {styles: "bob_chin,long_wavy_side_part", roots: 3000, samples: 20, workers: 1}
  database:
    type: BuildDatabase
    inputs: {examples: styles.examples}
    params: {roots: 3000, samples: 20, grid: 8.0, preview_factor: 2, mirror: false,
             contact_sheet: false, workers: 1}
"""


def style_pieces(cache: Path) -> int:
    """GenerateExamples pieces committed in ``cache``."""
    return sum(json.loads(e.read_text())["memo"].get("type") == "GenerateExamples"
               for e in (cache / "memo").glob("*/*/entry.json"))


def task(graph: Path, cache: Path) -> list[str]:
    """The database step's task, as the bundle runs it."""
    return [str(HAIRGRAPH), "run", str(graph), "--node", "database", "--cache", str(cache),
            "--cache-only", "--progress", "openjd"]


def test_a_task_killed_mid_cook_reruns_to_the_same_layers(tmp_path):
    graph = write(tmp_path / "toy.yaml", TOY)
    assert main(["run", str(graph), "-o", str(tmp_path / "ref"), "--cache",
                 str(tmp_path / "ref_cache"), "--progress", "none"]) == 0
    cache = tmp_path / "cache"
    seed_shared_pieces(tmp_path / "ref_cache", cache)

    proc = subprocess.Popen(task(graph, cache), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    # The second style's piece lands about 0.2 s after the first (3,000 roots; at 100 roots
    # it was 20 ms, under the poll's own period, and the kill sometimes came after both).
    deadline = time.monotonic() + 120
    while style_pieces(cache) == 0 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)  # one style stored, the other one growing
    output = proc.communicate()[0]
    assert proc.returncode == -signal.SIGKILL, output
    assert style_pieces(cache) == 1
    assert not list((cache / "entries").glob("*/*/entry.json"))  # no node committed

    rerun = subprocess.run(task(graph, cache), stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    assert rerun.returncode == 0, rerun.stdout
    assert "hairgraph: 2 nodes, 2 cooked, 0 cached" in rerun.stdout
    assert style_pieces(cache) == 2

    assert main(["run", str(graph), "-o", str(tmp_path / "out"), "--cache", str(cache),
                 "--progress", "none"]) == 0
    report = json.loads((tmp_path / "out" / "cook.json").read_text())
    assert report["cooked"] == 0  # the publish step only places what the tasks cooked
    ref, out = layers(tmp_path / "ref"), layers(tmp_path / "out")
    assert set(ref) == set(out) and len(ref) == 4
    for name, path in ref.items():
        a, b = read_strands(path), read_strands(out[name])
        assert np.array_equal(a.counts, b.counts) and np.array_equal(a.points, b.points)
