"""Time Deform2D (paper Eq. 6, ALGORITHMS §7) at the paper's size on synthetic data.

Plain script: ``.venv/bin/python benchmarks/deform2d.py [--strands 10000] [--samples 100]
[--iterations 100] [--size 1024] [--solvers cholesky ...]``. On a swirl map of ``size``² px
(confidence 1 inside a disc, 0 outside) it deforms ``strands`` wavy strands of ``samples``
samples, about 150 px long, that start along the flow at their root. It prints:

* the total wall time of :func:`deform_strands` (project, 100 iterations, lift) for each
  solver on the default threads (2) and for the default solver on 1 thread, the time per
  iteration, the CPU time of all threads and the load average (on a shared machine the wall
  time grows with the load; the CPU time much less); targets: ALGORITHMS §0.4 3–6 s in all,
  issue 9 <= 3 s;
* one iteration split into its parts (:class:`deform2d._Flow`'s two compiled passes per chunk
  of strands: the map lookup at the segment midpoints, ``sample_segment_directions``; then δ,
  the right-hand side and the banded solve), whole iterations on 1 and 2 threads, and for
  reference the old lookup's cv2.remap and ``sample_orientation`` (θ by arctan2); wall and
  CPU ms;
* the peak memory (tracemalloc: numpy and OpenCV arrays; and the process's max RSS);
* the mean orientation error (deg) before and after, on the swirl and on a constant map.
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from hairgraph.hair.camera import WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.deform2d import (
    _THREADS,
    SOLVERS,
    _Flow,
    _targets_and_solve,
    deform_projected,
    deform_strands,
    mean_orientation_error,
)
from hairgraph.hair.orientation2d import (
    double_angle,
    interpolate_double_angle,
    sample_orientation,
    sample_segment_directions,
)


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


def timed(fn, repeat: int = 1) -> tuple[float, float]:
    """Best wall time and best CPU time (all threads) of ``repeat`` calls, seconds."""
    wall = cpu = np.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall = min(wall, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return wall, cpu


def iteration_parts(uv: np.ndarray, dmap: np.ndarray,
                    repeat: int = 5) -> dict[str, tuple[float, float]]:
    """Wall and CPU time (ms, best of ``repeat``) of each part of one iteration on ``uv``.

    The parts run over all strands a chunk at a time, as :class:`_Flow` does, on one thread;
    then whole iterations on one thread and on the default threads. The old lookup (cv2.remap
    of the midpoints, then θ by arctan2) is timed for reference.
    """
    flow = _Flow(uv, dmap, 10.0, 10.0, "iteration", 75.0, "cholesky", _THREADS)
    p, n = flow.p, flow.p.shape[0]
    system = flow.system
    mid = (p[:-1] + 0.5 * (p[1:] - p[:-1])).astype(np.float32).reshape(-1, 2)
    rows = -(-mid.shape[0] // 32766)
    grid = np.full((rows * 32766, 2), -10.0, np.float32)
    grid[: mid.shape[0]] = mid
    gu = np.ascontiguousarray(grid[:, 0].reshape(rows, 32766))
    gv = np.ascontiguousarray(grid[:, 1].reshape(rows, 32766))
    share, chunks = flow.buffers[0], flow.chunks

    def lookup():
        for j0, k in chunks:
            m, conf = share.views(k, n)[:2]
            sample_segment_directions(flow.dmap, p, m, conf, j0)

    def targets_and_solve():
        for j0, k in chunks:
            m, conf, delta, rhs, targets = share.views(k, n)
            _targets_and_solve(p, p, m, conf, delta, 10.0, flow.cos2_max, system.coupling,
                               system._factor, system._inv_diag, rhs, targets, j0, True)

    lookup()
    with ThreadPoolExecutor(len(flow.buffers)) as pool:
        parts = {
            "map lookup (midpoints, gather, half angle)": lookup,
            "  of which the gather alone": lambda: interpolate_double_angle(flow.dmap, mid),
            "delta, right-hand side, solve": targets_and_solve,
            "one iteration, 1 thread": lambda: flow.step(None),
            f"one iteration, {len(flow.buffers)} threads": lambda: flow.step(pool),
            "reference: cv2.remap of the midpoints": lambda: cv2.remap(
                flow.dmap, gu, gv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                borderValue=0),
            "reference: theta by arctan2 (sample_orientation)":
                lambda: sample_orientation(flow.dmap, mid),
        }
        return {name: tuple(1e3 * t for t in timed(fn, repeat)) for name, fn in parts.items()}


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
    ap.add_argument("--solvers", nargs="+", choices=SOLVERS, default=list(SOLVERS))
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
    runs = [(solver, _THREADS) for solver in args.solvers]
    runs += [("cholesky", 1)] if "cholesky" in args.solvers and _THREADS > 1 else []
    for solver, threads in runs:
        wall, cpu = timed(lambda s=solver, t=threads: deform_strands(
            points, camera, dmap, movable, iterations=iters, solver=s, threads=t))
        print(f"  deform_strands, solver {solver:8s}, {threads} thread(s): {wall:6.2f} s total, "
              f"{1e3 * wall / iters:6.1f} ms per iteration (CPU {cpu:.2f} s; load now "
              f"{os.getloadavg()[0]:.1f})")
    print("  one iteration, by part (ms, best of 5; wall, CPU of all threads):")
    for name, (wall, cpu) in iteration_parts(uv, dmap).items():
        print(f"    {name:50s} {wall:7.1f} {cpu:7.1f}")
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
