"""Benchmark of the standard head: build, SDF grids and 10,000 scalp roots (plain script)."""

import time

import numpy as np

from hairgraph.hair.head import body_sdf, build_standard_head, head_sdf_grid
from hairgraph.hair.roots import scalp_roots


def _timed(label, fn, *args, **kwargs):
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    print(f"{label:<34s} {time.perf_counter() - t:7.2f} s")
    return out


def main() -> None:
    head = _timed("build_standard_head(2.0 mm)", build_standard_head, 2.0)
    v = head.vertices
    print(f"  {len(v)} vertices, {len(head.faces)} faces, {head.scalp_faces.sum()} scalp faces")
    print(f"  breadth above ears {2 * np.abs(v[v[:, 1] > 45, 0]).max():.1f} mm, "
          f"vertex-chin {head.top_y - head.chin_y:.1f} mm, face width {head.face_width_mm:.1f} mm")
    grids = {}
    for spacing in (2.0, 1.0):
        grids[spacing] = _timed(f"head_sdf_grid({spacing} mm)", head_sdf_grid, head, spacing)
        print(f"  grid {grids[spacing].values.shape}")
    grid = grids[2.0]
    rng = np.random.default_rng(0)
    pts = rng.uniform(grid.origin, grid.upper, size=(1_000_000, 3))
    _timed("SDFGrid.sample first call (table)", grid.sample, pts[:1])
    _timed("SDFGrid.sample(1M points, 2 mm)", grid.sample, pts)
    _timed("body_sdf(1M points)", body_sdf, pts)
    roots = _timed("scalp_roots(10,000)", scalp_roots, head, 10_000)
    print(f"  Poisson radius {roots.radius_mm:.3f} mm, "
          f"{int(np.sum(roots.mirror == np.arange(len(roots.mirror))))} midline roots")


if __name__ == "__main__":
    main()
