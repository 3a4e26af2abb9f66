"""A killed cook never leaves a half-written entry; concurrent cooks on one cache agree."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hairgraph.cache import ENTRY_FILE, Cache
from hairgraph.cook import Cooker
from hairgraph.graph import load_graph
from hairgraph.usd_io import read_strands

from helpers import FIXTURE_NODES, fixture_registry, write

SLOW = """
hairgraph: 1
nodes:
  make: {type: MakeStrands, params: {count: 20000, points: 50, value: 1.0, sleep: %s}}
  move: {type: Offset, inputs: {hair: make}, params: {dy: 2.0}}
"""


def run_cli(args, env_extra=None, **kwargs):
    env = dict(os.environ, HAIRGRAPH_NODE_PATH=str(FIXTURE_NODES), **(env_extra or {}))
    return subprocess.Popen([sys.executable, "-m", "hairgraph.cli", *map(str, args)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs)


def entries_are_complete(cache_dir):
    root = cache_dir / "entries"
    if not root.exists():
        return True
    return all((e / ENTRY_FILE).is_file() for e in root.glob("*/*"))


def check_outputs(out):
    hair = read_strands(out / "move.hair.usdc")
    assert hair.num_strands == 20000
    assert np.allclose(hair.fixed_points()[:, 0, 1], 3.0)


def test_exception_mid_write_leaves_no_entry(tmp_path, monkeypatch):
    g = write(tmp_path / "g.yaml", SLOW % 0)
    graph = load_graph(g, registry=fixture_registry())
    import hairgraph.usd_io as usd_io

    real = usd_io.write_strands

    def half_then_die(strands, path, provenance=None):
        path.write_bytes(b"PXR-USDC half a file")
        raise MemoryError("simulated crash while writing")

    monkeypatch.setattr(usd_io, "write_strands", half_then_die)
    with pytest.raises(MemoryError):
        Cooker(graph, cache_dir=tmp_path / "cache").run(tmp_path / "out")
    cache = Cache(tmp_path / "cache")
    assert all(cache.lookup(Cooker(graph, cache_dir=tmp_path / "cache").key(n)) is None
               for n in graph.order)
    assert not list((tmp_path / "cache" / "tmp").iterdir())
    monkeypatch.setattr(usd_io, "write_strands", real)
    results = Cooker(graph, cache_dir=tmp_path / "cache").run(tmp_path / "out")
    assert [r.status for r in results] == ["cooked", "cooked"]
    check_outputs(tmp_path / "out")


@pytest.mark.parametrize("delay", [0.3, 0.9, 1.5, 2.1])
def test_sigkill_at_any_point_then_rerun(tmp_path, delay):
    g = write(tmp_path / "g.yaml", SLOW % 0.2)
    cache, out = tmp_path / "cache", tmp_path / "out"
    proc = run_cli(["run", g, "--cache", cache, "-o", out, "--progress", "none"])
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert entries_are_complete(cache)
    again = run_cli(["run", g, "--cache", cache, "-o", out, "--progress", "none"])
    stdout, stderr = again.communicate(timeout=120)
    assert again.returncode == 0, stderr.decode()
    assert entries_are_complete(cache)
    check_outputs(out)
    report = json.loads((out / "cook.json").read_text())
    assert set(report["nodes"]) == {"make", "move"}
    # Nothing but complete entries and no stale temporary folders of these keys remain.
    assert not [p for p in (cache / "tmp").iterdir()] if (cache / "tmp").exists() else True


def test_two_processes_share_one_cache(tmp_path):
    g = write(tmp_path / "g.yaml", SLOW % 1.0)
    cache = tmp_path / "cache"
    counter = tmp_path / "computed.txt"
    procs = [run_cli(["run", g, "--cache", cache, "-o", tmp_path / f"out{i}", "--progress",
                      "none"], env_extra={"HAIRGRAPH_TEST_COUNTER": str(counter)})
             for i in range(2)]
    for p in procs:
        _, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr.decode()
    # Each node was computed exactly once: the second process waited on the lock and reused it.
    assert sorted(counter.read_text().split()) == ["make", "move"]
    digests = [hashlib.sha256((tmp_path / f"out{i}" / "move.hair.usdc").read_bytes()).hexdigest()
               for i in range(2)]
    assert digests[0] == digests[1]
    check_outputs(tmp_path / "out0")
    assert entries_are_complete(cache)
