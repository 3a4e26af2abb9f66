"""Time Deform2D (paper Eq. 6, ALGORITHMS §7) at the paper's size on synthetic data.

Plain script: ``.venv/bin/python benchmarks/deform2d.py [--strands 10000] [--samples 100]
[--iterations 100] [--size 1024]``. On a swirl map of ``size``² px (confidence 1 inside a
disc, 0 outside) it deforms ``strands`` wavy strands of ``samples`` samples, about 150 px
long, that start along the flow at their root. It prints:

* the total wall time of :func:`deform_strands` (project, 100 iterations, lift) for each
  solver, the time per iteration and the CPU time of all threads (OpenCV and BLAS use both
  cores; on a shared machine the wall time grows with the load); targets: ALGORITHMS §0.4
  3–6 s in all, issue 9 <= 3 s;
* one iteration split into its parts: the map lookup (``sample_orientation``: cv2.remap and
  the conversion of the double angle to θ), cos/sin, the right-hand side, the solve;
* the peak memory (tracemalloc: numpy and OpenCV arrays; and the process's max RSS);
* the mean orientation error (deg) before and after, on the swirl and on a constant map.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc

import cv2
import numpy as np

from hairgraph.hair.camera import WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.deform2d import (
    _BLOCK,
    SOLVERS,
    FixedRootSystem,
    _assemble_rhs,
    _segments,
    deform_projected,
    deform_strands,
    map_directions,
    mean_orientation_error,
)
from hairgraph.hair.orientation2d import double_angle, sample_orientation


def swirl_map(size: int) -> np.ndarray:
    """(size, size, 2) double-angle map of circles about the centre, conf 0 off a disc."""
    v, u = np.mgrid[0:size, 0:size].astype(np.float32)
    c = (size - 1) / 2.0
    theta = np.mod(np.arctan2(v - c, u - c) + np.pi / 2, np.pi)
    conf = ((u - c) ** 2 + (v - c) ** 2 < (0.48 * size) ** 2).astype(np.float32)
    return double_angle(theta, conf)


def wavy_strands(count: int, samples: int, size: int, seed: int = 0,
                 heading: float | None = None) -> np.ndarray:
    """(count, samples, 2) px: strands leaving their root along the swirl (or along the
    constant angle ``heading``, rad), with waves of ±25° and a length of about 0.15 × size."""
    rng = np.random.default_rng(seed)
    c = (size - 1) / 2.0
    r = rng.uniform(0.08, 0.4, count) * size
    phi = rng.uniform(0, 2 * np.pi, count)
    step = 0.15 * size / (samples - 1)
    i = np.arange(samples - 1)
    base = phi[:, None] + np.pi / 2 if heading is None else np.full((count, 1), heading)
    wave = base + np.radians(25) * np.sin(2 * np.pi * i / 30 + rng.uniform(0, 6, (count, 1)))
    seg = step * np.stack([np.cos(wave), np.sin(wave)], axis=-1)
    roots = c + np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)
    return np.concatenate([roots[:, None], roots[:, None] + np.cumsum(seg, axis=1)], axis=1)


def camera_for(size: int) -> WeakPerspectiveCamera:
    c = (size - 1) / 2.0
    return WeakPerspectiveCamera(camera_rotation(20.0, 0.0, 0.0), [0, 0, 1000.0], 4.0, c, c,
                                 size, size)


def timed(fn, repeat: int = 1) -> float:
    """Best wall time of ``repeat`` calls, seconds."""
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def iteration_parts(uv: np.ndarray, dmap: np.ndarray, repeat: int = 5) -> dict[str, float]:
    """Wall time (ms, best of ``repeat``) of each part of one iteration on strands ``uv``."""
    p = uv.transpose(1, 0, 2).copy()
    n, s = p.shape[:2]
    mid = (0.5 * (p[:-1] + p[1:])).astype(np.float32)
    query = mid.reshape(-1, 2)
    grid = np.full((-(-query.shape[0] // 32766) * 32766, 2), -10.0, np.float32)
    grid[: query.shape[0]] = query
    grid = grid.reshape(-1, 32766, 2)
    gu, gv = np.ascontiguousarray(grid[..., 0]), np.ascontiguousarray(grid[..., 1])
    theta, conf = sample_orientation(dmap, query)
    m, conf = map_directions(dmap, mid)
    delta, rhs = np.empty(s), np.empty((n - 1, s, 2))
    _segments(p, mid, delta, _BLOCK)
    system = FixedRootSystem(n, 10.0, 10.0, "cholesky")
    cos2 = float(np.cos(np.radians(75.0)) ** 2)
    parts = {
        "midpoints and delta": lambda: _segments(p, mid, delta, _BLOCK),
        "sample_orientation": lambda: sample_orientation(dmap, query),
        "  of which cv2.remap": lambda: cv2.remap(dmap, gu, gv, cv2.INTER_LINEAR,
                                                  borderMode=cv2.BORDER_CONSTANT,
                                                  borderValue=0),
        "cos, sin": lambda: (np.cos(theta), np.sin(theta)),
        "right-hand side": lambda: _assemble_rhs(p, p, m, conf, delta, 10.0, cos2, rhs, _BLOCK),
        "solve (cholesky)": lambda: system.solve(rhs.reshape(n - 1, 2 * s), out=rhs.reshape(
            n - 1, 2 * s)),
    }
    return {name: 1e3 * timed(fn, repeat) for name, fn in parts.items()}


def peak_memory(fn) -> float:
    """Peak traced allocation (MB) of ``fn()``."""
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strands", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--iterations", type=int, default=100)
    ap.add_argument("--size", type=int, default=1024)
    args = ap.parse_args()
    size, iters = args.size, args.iterations
    dmap = swirl_map(size)
    uv = wavy_strands(args.strands, args.samples, size)
    camera = camera_for(size)
    depth = 1000.0 + 30.0 * np.sin(np.arange(args.samples) / 9.0)
    points = camera.unproject(uv, np.broadcast_to(depth, uv.shape[:2])).astype(np.float32)
    movable = np.ones(len(points), bool)
    deform_projected(uv[:50], dmap, iterations=2)  # warm-up: load the compiled kernels
    print(f"Deform2D: {args.strands:,} strands x {args.samples} samples, {iters} iterations, "
          f"{size}x{size} map, alpha1 = alpha2 = 10 (load average {os.getloadavg()[0]:.1f})")
    for solver in SOLVERS:
        c0 = time.process_time()
        t = timed(lambda s=solver: deform_strands(points, camera, dmap, movable,
                                                  iterations=iters, solver=s))
        print(f"  deform_strands, solver {solver:8s}: {t:6.2f} s total, "
              f"{1e3 * t / iters:6.1f} ms per iteration (CPU {time.process_time() - c0:.2f} s)")
    print("  one iteration, by part (ms, best of 5):")
    for name, ms in iteration_parts(uv, dmap).items():
        print(f"    {name:26s} {ms:7.1f}")
    mb = peak_memory(lambda: deform_strands(points, camera, dmap, movable, iterations=3))
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  peak traced memory of deform_strands: {mb:.0f} MB (inputs excluded); "
          f"process max RSS {rss:.0f} MB")
    out = deform_projected(uv, dmap, iterations=iters)
    print(f"  swirl: mean orientation error {mean_orientation_error(uv, dmap):.2f} deg -> "
          f"{mean_orientation_error(out, dmap):.2f} deg")
    flat = double_angle(np.full((size, size), 0.5, np.float32), np.ones((size, size)))
    along = wavy_strands(args.strands, args.samples, size, seed=1, heading=0.5)
    out = deform_projected(along, flat, iterations=iters)
    print(f"  constant map, wavy strands along it: "
          f"{mean_orientation_error(along, flat):.2f} deg -> "
          f"{mean_orientation_error(out, flat):.2f} deg")


if __name__ == "__main__":
    main()
