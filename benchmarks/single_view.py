"""The demo's large-scale structure end to end: seconds per node, and how well the combined
hairstyle H_c covers the photo's hair before and after Cut.

Runs ``hairgraph run pipelines/demo.yaml`` (a cold cook unless the cache has it; ``--cache``
names a folder to keep between runs), then renders the Grow and Cut outputs through the demo
photo's camera with the same renderer that made the photo (head occlusion included) and
prints the silhouette IoU of each against the photo's exact hair mask (issue target: >= 0.80
after Cut).

    python benchmarks/single_view.py [--out DIR] [--cache DIR]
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


def silhouette_iou(out: Path, layer: str) -> tuple[float, int]:
    """IoU of ``layer``'s rendered hair mask with the demo photo's exact mask, and its area."""
    from hairgraph.artifacts.camera import ARTIFACT as CAMERA
    from hairgraph.database import Database
    from hairgraph.hair.render_photo import render_hair_photo
    from hairgraph.image_io import read_mask
    from hairgraph.usd_io import read_strands

    camera = CAMERA.read(out / "camera.camera.usda", [])
    truth = read_mask(out / "photo.mask.png")
    head = Database(out / "database.database").head_mesh()
    x, valid = read_strands(out / layer).to_fixed()
    mask = render_hair_photo(camera, x, valid, head["points"], head["faces"], seed=3).mask
    return float((mask & truth).sum() / (mask | truth).sum()), int(mask.sum())


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: a temp)")
    parser.add_argument("--cache", type=Path, default=None, help="cache folder")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="hairgraph-sv-"))
    cmd = [sys.executable, "-m", "hairgraph.cli", "run", "--progress", "none",
           str(REPO / "pipelines" / "demo.yaml"), "-o", str(out)]
    if args.cache:
        cmd += ["--cache", str(args.cache)]
    start = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - start
    report = json.loads((out / "cook.json").read_text())
    print(f"demo: {wall:.1f} s wall, {report['cooked']} cooked, {report['cached']} cached")
    for name, node in report["nodes"].items():
        print(f"  {name:10s} {node['status']:7s} {node['seconds']:8.2f} s "
              f"{node['peak_memory_mb']:8.0f} MB")
    for stage, layer in (("Grow", "grow.hair.usdc"), ("Cut", "cut.hair.usdc")):
        iou, area = silhouette_iou(out, layer)
        print(f"silhouette IoU after {stage}: {iou:.3f} ({area} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
