"""Benchmark: the whole single-view pipeline (pipelines/single_view.yaml, photo to final hair)
on its default portrait, cold and fully cached: seconds and peak memory per node, and totals.

"Cold" cooks every node of the graph into a fresh cache; the database is given as a built
folder (``--database``, e.g. the one ``pipelines/build_database.yaml`` made), and the
standard-geometry memo piece the database build leaves in its cache is copied in when
``--geometry-from CACHE`` names that cache (otherwise the cold run builds it, ~6 s). Then the
same run again, fully cached. Plain script, no asserts:

    python benchmarks/pipeline.py --database DB_FOLDER [--geometry-from CACHE]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def copy_geometry(source_cache: Path, cache: Path) -> bool:
    """Copy the standard-geometry memo piece(s) of ``source_cache`` into ``cache``."""
    found = False
    for entry in (source_cache / "memo").glob("*/*/entry.json"):
        if '"standard-geometry"' in entry.read_text():
            piece = entry.parent
            target = cache / "memo" / piece.parent.name / piece.name
            shutil.copytree(piece, target)
            found = True
    return found


def cook(database: Path, cache: Path, out: Path) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "hairgraph.cli", "run", "--progress", "none",
           str(REPO / "pipelines" / "single_view.yaml"), "-p", f"database={database}",
           "-o", str(out), "--cache", str(cache)]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start, json.loads((out / "cook.json").read_text())


def show(title: str, wall: float, report: dict) -> None:
    print(f"{title}: {wall:.2f} s wall, {report['cooked']} cooked, {report['cached']} cached, "
          f"peak {report.get('peak_memory_mb', 0):.0f} MB")
    for name, node in report["nodes"].items():
        print(f"  {name:10s} {node['status']:7s} {node['seconds']:7.2f} s "
              f"{node['peak_memory_mb']:7.0f} MB")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--database", type=Path, required=True, help="a built database folder")
    parser.add_argument("--geometry-from", type=Path, default=None,
                        help="a cache holding the standard-geometry memo piece")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="hairgraph-pipeline-") as tmp:
        cache, out = Path(tmp) / "cache", Path(tmp) / "out"
        if args.geometry_from and not copy_geometry(args.geometry_from, cache):
            print(f"no standard-geometry piece in {args.geometry_from}; the cold run builds it")
        show("cold", *cook(args.database, cache, out))
        show("fully cached", *cook(args.database, cache, out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
