"""Benchmark: the Combine node on the demo's cooked inputs (its database and retrieval), seconds
per phase of the node (example fields, strands, head interior, the solver's stages, report,
slices, writing the two artifacts) and peak memory.

Plain script (no asserts). Needs a cooked demo (``hairgraph run pipelines/demo.yaml -o OUT
--cache CACHE``); reads ``OUT/database.database`` and ``OUT/retrieve.retrieval.json`` and the
cache's memo store (the standard head):

    .venv/bin/python benchmarks/combine_demo.py OUT CACHE [--profile N]

``--profile N`` prints the N most expensive functions of a cProfile run (cumulative time).
numba and the kernels are loaded first and timed apart (in a cook, earlier nodes load numba).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import resource
import sys
import tempfile
import time
from pathlib import Path


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(out: Path, cache: Path) -> dict:
    """Cook Combine's compute on the demo inputs phase by phase; seconds per phase."""
    import numpy as np

    from hairgraph.artifacts.field3d import ARTIFACT as FIELD3D
    from hairgraph.artifacts.labels import ARTIFACT as LABELS
    from hairgraph.artifacts.labels import Label, Labels
    from hairgraph.artifacts.retrieval import ARTIFACT as RETRIEVAL
    from hairgraph.cache import Cache
    from hairgraph.database import Database
    from hairgraph.hair.combine import combine_fields
    from hairgraph.hair.field import OrientationField
    from hairgraph.hair.mrf import Smoothness
    from hairgraph.node import Context
    from hairgraph_nodes import combine as node

    t: dict[str, tuple[float, float, float]] = {}
    clock = [time.perf_counter(), time.process_time()]

    def lap(name: str) -> None:
        now = [time.perf_counter(), time.process_time()]
        t[name] = (now[0] - clock[0], now[1] - clock[1], peak_rss_mb())
        clock[:] = now

    db = Database(out / "database.database")
    retrieval = RETRIEVAL.read(out / "retrieve.retrieval.json", [])
    work = Path(tempfile.mkdtemp(prefix="combine-demo-"))
    params = {p.name: p.default for p in node.Combine.params}
    ctx = Context(node="combine", inputs={"retrieval": retrieval, "database": db},
                  params=params, workdir=work, memo_store=Cache(cache).memo_store(),
                  memo_prefix={"type": "Combine", "version": node.Combine.version})
    lap("open inputs")
    build = db.manifest["build"]
    grid, directions, occupancies = node.common_fields(db, retrieval, False, "combine")
    lap("example fields (read + paste)")
    strands = node.label_strands(db, retrieval)
    lap("label strands")
    head_inside = node.head_interior(ctx, db, grid)
    lap("head interior")
    result = combine_fields(directions, occupancies, strands, grid, head_inside=head_inside,
                            smooth=Smoothness(), factor=int(build["coarse_factor"]),
                            band_coarse_vox=params["band"], reference_mm=float(build["grid_mm"]),
                            max_cycles=params["max_cycles"])
    lap("combine_fields")
    report = node.json_report(result.report, grid, params)
    node.write_slices(ctx, result.labels, result.occupancy)
    lap("report + slices")
    occ = result.occupancy
    field = OrientationField(grid, result.direction, occ, occ.copy(), occ.astype(np.float32))
    FIELD3D.write(field, work / "field.npz", {})
    lap("write field")
    table = [Label(m.example, m.example_index, m.strand, m.stroke) for m in retrieval.matches]
    LABELS.write(Labels(grid, result.labels, table, report), work / "labels.npz", {})
    lap("write labels")
    return {"phases": t, "report": result.report, "grid": grid, "labels": len(strands),
            "examples": len({m.example_index for m in retrieval.matches})}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="a cooked demo's output folder")
    parser.add_argument("cache", type=Path, help="its cache folder")
    parser.add_argument("--profile", type=int, default=0, help="print the top N functions")
    args = parser.parse_args()
    prof = cProfile.Profile() if args.profile else None
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from combine import warm_up  # benchmarks/combine.py

    print(f"loading the compiled kernels (in a cook earlier nodes load numba): {warm_up()}")
    start = time.perf_counter()
    if prof:
        prof.enable()
    res = run(args.out, args.cache)
    if prof:
        prof.disable()
    total = time.perf_counter() - start
    r = res["report"]
    print(f"demo Combine: {res['labels']} labels ({res['examples']} examples), grid "
          f"{tuple(int(d) for d in res['grid'].dims)}, sites {r['sites']:,}, band "
          f"{r['band_sites']:,}, coarse {r['coarse_sites']:,}")
    print(f"  {'phase':32s} {'wall':>7s} {'CPU':>7s} {'peak RSS so far':>16s}")
    for name, (sec, cpu, rss) in res["phases"].items():
        print(f"  {name:32s} {sec:6.2f}s {cpu:6.2f}s {rss:13.0f} MB")
    print("  solver stages: " + ", ".join(f"{k} {v:.2f}" for k, v in r["seconds"].items()))
    for level in ("coarse", "band"):  # (reports before the phase timers have no phases)
        rep = r[level]
        if rep is not None:
            print(f"  {level} solve {rep.seconds:.2f} s, {rep.cycles} cycles, "
                  f"{rep.moves_accepted}/{rep.moves_tried} moves, energy "
                  f"{rep.initial_energy:.6g} -> {rep.energy:.6g}; "
                  + ", ".join(f"{k} {v:.2f}" for k, v in getattr(rep, "phases", {}).items()))
    print(f"  fine energy {r['energy_upsampled']:.10g} -> {r['energy']:.10g}")
    print(f"total {total:.2f} s, peak RSS {peak_rss_mb():.0f} MB")
    if prof:
        pstats.Stats(prof).sort_stats("cumulative").print_stats(args.profile)


if __name__ == "__main__":
    main()
