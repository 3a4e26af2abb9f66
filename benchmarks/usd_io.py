"""Speed of the USD strand layer I/O at paper scale (10,000 strands x 100 samples).

Run: ``python benchmarks/usd_io.py``. Prints one line per benchmark.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from hairgraph.strands import Strands
from hairgraph.usd_io import read_strands, write_strands


def _synthetic_strands(strands: int, samples: int, seed: int = 0) -> Strands:
    rng = np.random.default_rng(seed)
    steps = rng.normal(scale=1.0, size=(strands, samples, 3)).astype(np.float32)
    points = np.cumsum(steps, axis=1)
    return Strands.from_fixed(
        points,
        primvars={
            "exampleId": rng.integers(0, 8, strands).astype(np.int32),
            "rootIndex": np.arange(strands, dtype=np.int32),
            "clusterId": rng.integers(0, 200, strands).astype(np.int32),
        },
        metadata={"benchmark": True},
    )


def bench_write_read(strands: int = 10000, samples: int = 100, repeats: int = 5) -> dict:
    """Best-of-``repeats`` seconds to write and to read back a ``.usdc`` strand layer.

    Returns a dict with ``write_s``, ``read_s``, ``total_s`` (best write + read of the same
    repeat), ``file_mb`` and the sizes.
    """
    hair = _synthetic_strands(strands, samples)
    best = (float("inf"), 0.0, 0.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.usdc"
        for _ in range(repeats):
            t0 = time.perf_counter()
            write_strands(hair, path, {"node": "bench"})
            t1 = time.perf_counter()
            back = read_strands(path)
            t2 = time.perf_counter()
            if t2 - t0 < best[0]:
                best = (t2 - t0, t1 - t0, t2 - t1)
        size = path.stat().st_size
    if not np.array_equal(back.points, hair.points):
        raise RuntimeError("round trip changed the points")
    return {
        "strands": strands,
        "samples": samples,
        "write_s": best[1],
        "read_s": best[2],
        "total_s": best[0],
        "file_mb": size / 1e6,
    }


CHAIN_GRAPH = """hairgraph: 1
name: bench_chain
nodes:
  n0: {type: GenerateCurves, params: {count: 10000, points: 100, seed: 1}}
%s
"""


def bench_cached_rerun(nodes: int = 10, repeats: int = 5) -> dict:
    """Overhead of a fully cached re-run of a ``nodes``-node graph (10k-strand layers).

    Times whole ``hairgraph run`` processes (what a user waits for): the first run cooks,
    the following runs find every node cached. Returns best and median seconds.
    """
    import subprocess
    import sys

    chain = "\n".join(f"  n{i}: {{type: Resample, inputs: {{hair: n{i - 1}}}, params: "
                       f"{{samples: {100 + i}}}}}" for i in range(1, nodes))
    with tempfile.TemporaryDirectory() as tmp:
        graph = Path(tmp) / "chain.yaml"
        graph.write_text(CHAIN_GRAPH % chain)
        cmd = [sys.executable, "-m", "hairgraph.cli", "run", str(graph), "-o",
               str(Path(tmp) / "out"), "--progress", "none"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        first = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = subprocess.run(cmd, check=True, capture_output=True, text=True)
            times.append(time.perf_counter() - t0)
            if f"{nodes} cached" not in out.stdout:
                raise RuntimeError(f"re-run was not fully cached: {out.stdout}")
    return {"nodes": nodes, "first_run_s": first, "cached_best_s": min(times),
            "cached_median_s": float(np.median(times)),
            "cached_fraction_of_first": float(np.median(times)) / first}


def _print(name: str, result: dict) -> None:
    print(name + ": " + ", ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}"
                                  for k, v in result.items()))


#: Benchmarks run by :func:`main`, as (name, zero-argument callable returning a dict).
BENCHMARKS = [("write_read_usdc", bench_write_read), ("cached_rerun", bench_cached_rerun)]


def main() -> None:
    for name, bench in BENCHMARKS:
        _print(name, bench())


if __name__ == "__main__":
    main()
