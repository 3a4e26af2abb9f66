"""Full-size database build: every catalogue style x 2 (mirrors), 10,000 strands each.

Run: ``python benchmarks/database.py [--styles a,b,c] [--workers 2]``. Cooks
``pipelines/build_database.yaml`` in a fresh cache through the public CLI and prints the wall
time, the peak memory (main process plus workers, from cook.json), the size on disk and the
build's profile: seconds per node (GenerateExamples is the style growth), BuildDatabase's
phases (all examples in the workers, the coarse copy, the contact sheet; wall) and the
example stages summed over the examples (read, head interior, splat, fill, occupancy,
resample or regrowth, 8 mm preview, write; seconds in the workers, so with 2 workers about
twice the phase's wall time). Targets: <= 5 min (goal 3), <= 2 GB peak with 2 workers on a
2-core machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--styles", default="all")
    parser.add_argument("--workers", default="2")
    parser.add_argument("--keep", type=Path, default=None, help="build here and keep it")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        cmd = [sys.executable, "-m", "hairgraph.cli", "run",
               str(REPO / "pipelines" / "build_database.yaml"), "-o", str(root / "out"),
               "--cache", str(root / "cache"), "-p", f"styles={args.styles}",
               "-p", f"workers={args.workers}", "--progress", "none"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        wall = time.perf_counter() - t0
        report = json.loads((root / "out" / "cook.json").read_text())
        db = (root / "out" / "database.database").resolve()
        size = sum(f.stat().st_size for f in db.rglob("*") if f.is_file())
        manifest = json.loads((db / "database.json").read_text())
        n = len(manifest["examples"])
        print(f"database: {n} styles x {2 if manifest['build']['mirror'] else 1}, "
              f"{manifest['build']['root_count']} strands each")
        print(f"wall time: {wall:.1f} s ({wall / 60:.1f} min)")
        for name, node in report["nodes"].items():
            print(f"  {name}: {node['seconds']:.1f} s, peak {node['peak_memory_mb']:.0f} MB")
        print(f"on disk: {size / 1e9:.2f} GB")
        profile = manifest.get("profile", {})
        for phase, seconds in profile.get("wall_s", {}).items():
            print(f"  BuildDatabase {phase}: {seconds:.1f} s wall")
        stages = profile.get("example_stages_s", {})
        total = sum(stages.values()) or 1.0
        for stage, seconds in sorted(stages.items(), key=lambda kv: -kv[1]):
            share = 100 * seconds / total
            print(f"    {stage:10s} {seconds:7.1f} s in the workers ({share:4.1f} %)")
        per = sorted((e["seconds"], e["name"]) for e in manifest["examples"])
        print(f"per example field+strands: median {per[len(per) // 2][0]:.1f} s, "
              f"max {per[-1][0]:.1f} s ({per[-1][1]})")


if __name__ == "__main__":
    main()
