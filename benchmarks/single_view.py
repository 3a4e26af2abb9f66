"""The demo end to end: seconds per node, and how well each strand stage matches the photo.

Runs ``hairgraph run pipelines/demo.yaml`` (a cold cook unless the cache has it; ``--cache``
names a folder to keep between runs), then renders the held-out style (the ground truth) and
the Grow, Cut, Deform2D, Skin and final trim outputs through the demo photo's camera with the
same renderer that made the photo (head occlusion included) and prints for each stage the
silhouette IoU against the photo's exact hair mask (structure target: >= 0.80 after Cut; the
final hair no worse than Cut's) and the mean angle (degrees, undirected) between its rendered
strand orientations and the ground truth's, where both have hair (the fine stages should
lower it below Cut's).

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


def render(out: Path, layer: str):
    """``layer`` rendered through the demo photo's camera, with the demo database's head."""
    from hairgraph.artifacts.camera import ARTIFACT as CAMERA
    from hairgraph.database import Database
    from hairgraph.hair.render_photo import render_hair_photo
    from hairgraph.usd_io import read_strands

    camera = CAMERA.read(out / "camera.camera.usda", [])
    head = Database(out / "database.database").head_mesh()
    x, valid = read_strands(out / layer).to_fixed()
    return render_hair_photo(camera, x, valid, head["points"], head["faces"], seed=3)


def compare(out: Path, layer: str, truth) -> tuple[float, float]:
    """Silhouette IoU with the photo's exact mask, and the mean orientation error (deg)."""
    import numpy as np

    from hairgraph.image_io import read_mask

    shot = render(out, layer)
    mask = read_mask(out / "photo.mask.png")
    iou = float((shot.mask & mask).sum() / (shot.mask | mask).sum())
    both = shot.mask & truth.mask
    d = np.abs(shot.theta[both] - truth.theta[both]) % np.pi
    return iou, float(np.degrees(np.minimum(d, np.pi - d)).mean())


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
    truth = render(out, "hair.hair.usdc")
    for stage, layer in (("Grow", "grow.hair.usdc"), ("Cut", "cut.hair.usdc"),
                         ("Deform2D", "deform.hair.usdc"), ("Skin", "skin.hair.usdc"),
                         ("trim", "trim.hair.usdc")):
        iou, angle = compare(out, layer, truth)
        print(f"after {stage:8s}: silhouette IoU {iou:.3f}, orientation error {angle:.1f} deg")
    return 0


if __name__ == "__main__":
    sys.exit(main())
