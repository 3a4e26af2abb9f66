"""Benchmark: example retrieval (ALGORITHMS §3.4) on a synthetic full-size database.

64 original styles + their 64 mirrors = 128 examples; each 10,000 strands x 100 samples on a
sphere head (generated deterministically on demand, as a database would read them), coarse
copy every 4th strand and sample plus the tip: 128 x 2,500 x 26. A posed pinhole camera,
6 strokes (noisy partial copies of projected strands). Prints the per-photo precomputation,
its reload from stored arrays (``ProjectedDatabase.to_arrays`` / ``from_arrays``, .npz and
memory-mapped .npy),
per-stroke times (coarse pass with the box bound alone, before, and the sample bound, after;
refinement of the best 4 examples, with the full-resolution
projections memoised and cold), peak RSS, and checks the results against brute force.

Plain script (no asserts), synthetic data only:

    .venv/bin/python benchmarks/retrieve.py [--profile]
"""

from __future__ import annotations

import cProfile
import pstats
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hairgraph.hair.camera import PinholeCamera, camera_rotation
from hairgraph.hair.retrieval import ProjectedDatabase, project_coarse, retrieve, stroke_distance

HEAD_R = 90.0  # mm
ORIGINALS, ROOTS, SAMPLES, STEP = 64, 10_000, 100, 4
STROKES, M = 6, 32


def roots_and_mirror(count: int) -> tuple[np.ndarray, np.ndarray]:
    """Mirror-symmetric scalp roots on the upper sphere (count, 3) mm and the mirror map."""
    rng = np.random.default_rng(1234)
    half = count // 2
    theta = np.arccos(rng.uniform(np.cos(np.radians(75)), 1.0, half))
    phi = rng.uniform(-np.pi / 2, np.pi / 2, half)
    r = HEAD_R * np.stack([np.sin(theta) * np.cos(phi), np.cos(theta),
                           np.sin(theta) * np.sin(phi)], axis=1)
    return np.concatenate([r, r * [-1, 1, 1]]), np.r_[np.arange(half, count), np.arange(half)]


ROOT_POS, MIRROR = roots_and_mirror(ROOTS)


def original(i: int) -> tuple[np.ndarray, np.ndarray]:
    """Original style ``i``: (R, n, 3) float32 mm and valid (R,), deterministic in ``i``."""
    rng = np.random.default_rng(10_000 + i)
    n = ROOT_POS / HEAD_R
    length = rng.uniform(100, 350)
    drift = np.r_[rng.uniform(-0.8, 0.8), -1.0, rng.uniform(-0.6, 0.3)]
    wave, freq, lift = rng.uniform(0, 15), rng.uniform(1, 4), rng.uniform(0.1, 0.6)
    t = np.linspace(0, 1, SAMPLES, dtype=np.float32)[None, :, None]
    x = ROOT_POS[:, None, :] + length * (lift * t * (1 - t) * 2 * n[:, None, :] + t ** 1.5 * drift)
    x[..., 0] += wave * np.sin(freq * 2 * np.pi * t[..., 0] + ROOT_POS[:, None, 2] / 30)
    return x.astype(np.float32), rng.random(ROOTS) >= 0.03


def example(e: int) -> tuple[np.ndarray, np.ndarray]:
    """Example ``e`` (mirrors are ORIGINALS + i): the full-resolution callback."""
    if e < ORIGINALS:
        return original(e)
    x, v = original(e - ORIGINALS)
    x = x[MIRROR] * np.float32([-1, 1, 1])
    return x, v[MIRROR]


def coarse_copy():
    root_index = np.arange(0, ROOTS, STEP)
    sample_index = np.unique(np.r_[np.arange(0, SAMPLES, STEP), SAMPLES - 1])
    points = np.empty((2 * ORIGINALS, root_index.size, sample_index.size, 3), np.float32)
    valid = np.empty(points.shape[:2], bool)
    for e in range(2 * ORIGINALS):
        x, v = example(e)
        points[e], valid[e] = x[root_index][:, sample_index], v[root_index]
    return points, valid, root_index, sample_index


def strokes(proj, count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(7)
    out = []
    for _ in range(count):
        e = rng.integers(proj.uv.shape[0])
        s = rng.choice(np.flatnonzero(proj.valid[e]))
        p = proj.uv[e, s].astype(np.float64)
        t = np.linspace(rng.integers(0, len(p) // 3), len(p) - 1, M)
        u = np.stack([np.interp(t, np.arange(len(p)), p[:, k]) for k in range(2)], axis=1)
        out.append((u + np.cumsum(rng.normal(0, 1.0, u.shape), axis=0)).astype(np.float32))
    return out


def brute(proj, camera, stroke, res) -> bool:
    """Coarse brute force over every strand, and full brute force over the refined examples."""
    e, s = proj.uv.shape[:2]
    d = stroke_distance(stroke, proj.uv.reshape(e * s, -1, 2), proj.valid.reshape(-1))
    d = d.reshape(e, s)
    order = np.lexsort((np.arange(e), d.min(axis=1)))[:4]
    full = []
    for k in order:
        x, v = example(int(k))
        dk = stroke_distance(stroke, camera.project(x)[0], v)
        full.append((float(dk.min()), int(k), int(dk.argmin())))
    dist, ex, strand = min(full)
    return (res.example, res.strand, res.distance) == (ex, strand, dist)


def reload_times(proj, camera, sk) -> None:
    """Store the projection (``to_arrays``) as .npz and as .npy files, time the reloads
    (``from_arrays``) and check that a reloaded projection retrieves the same."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        arrays = proj.to_arrays()
        np.savez(folder / "p.npz", **arrays)
        for k, v in arrays.items():
            np.save(folder / f"{k}.npy", v)
        t0 = time.perf_counter()
        with np.load(folder / "p.npz") as data:
            ProjectedDatabase.from_arrays(data, camera)
        t_npz = time.perf_counter() - t0
        t0 = time.perf_counter()
        mm = {k: np.load(folder / f"{k}.npy", mmap_mode="r").view(np.ndarray) for k in arrays}
        back = ProjectedDatabase.from_arrays(mm, camera, full_strands=example, full_cache=32)
        t_mmap = time.perf_counter() - t0
        same = all(retrieve(u, back) == retrieve(u, proj) for u in sk[:2])
    size = sum(a.nbytes for a in arrays.values()) / 2**20
    print(f"reload of the stored projection ({size:.0f} MiB, from_arrays): .npz "
          f"{1e3 * t_npz:.0f} ms, .npy memory-mapped {1e3 * t_mmap:.0f} ms; same results: {same}")


def ms(a) -> str:
    return f"median {1e3 * np.median(a):.1f} ms, max {1e3 * np.max(a):.1f} ms"


def main(profile: bool = False) -> None:
    t0 = time.perf_counter()
    points, valid, root_index, sample_index = coarse_copy()
    print(f"database: {points.shape[0]} examples x {points.shape[1]} coarse strands x "
          f"{points.shape[2]} samples ({points.nbytes / 2**20:.0f} MiB), full {ROOTS} x "
          f"{SAMPLES} on demand; built in {time.perf_counter() - t0:.1f} s (not counted)")
    camera = PinholeCamera([[2000.0, 0, 512], [0, 2000.0, 512], [0, 0, 1]],
                           camera_rotation(20, -8, 3), [0, 30, 800], 1024, 1024)
    t0 = time.perf_counter()
    proj = project_coarse(camera, points, valid, root_index=root_index,
                          sample_index=sample_index, full_strands=example, full_cache=32)
    print(f"per-photo precomputation (project_coarse): {time.perf_counter() - t0:.2f} s "
          "(target <= 5 s)")
    sk = strokes(proj, STROKES)
    reload_times(proj, camera, sk)
    cold, coarse, box, warm, warm_cpu, results = [], [], [], [], [], []
    for u in sk:
        t0 = time.perf_counter()
        results.append(retrieve(u, proj))
        cold.append(time.perf_counter() - t0)
    for u in sk:
        t0 = time.perf_counter()
        retrieve(u, proj, refine=0)
        coarse.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        retrieve(u, proj, refine=0, sample_bound=False)
        box.append(time.perf_counter() - t0)
        t0, c0 = time.perf_counter(), time.process_time()
        retrieve(u, proj)
        warm.append(time.perf_counter() - t0)
        warm_cpu.append(time.process_time() - c0)
    print(f"per stroke, coarse pass only (refine=0), before (box bound): {ms(box)}")
    print(f"per stroke, coarse pass only (refine=0), after (sample bound): {ms(coarse)}")
    print(f"per stroke, + refinement of 4 examples, projections memoised: {ms(warm)} "
          f"(target <= 50 ms; CPU time of both threads {ms(warm_cpu)})")
    print(f"per stroke, first time (full strands generated + projected): {ms(cold)}")
    print("evaluated strands per stroke:", [r.evaluated for r in results])
    for r in results:
        print(f"  -> example {r.example} strand {r.strand} D/m {r.mean_distance:.2f} px; next "
              + ", ".join(f"{c.example}:{c.distance / M:.1f}" for c in r.candidates[:3]))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS (before brute force): {peak:.0f} MiB")
    t0 = time.perf_counter()
    same = [brute(proj, camera, u, r) for u, r in zip(sk[:3], results[:3], strict=True)]
    print(f"equal to brute force on {len(same)} strokes: {all(same)} {same} "
          f"(brute force {(time.perf_counter() - t0) / len(same):.1f} s per stroke)")
    if profile:
        prof = cProfile.Profile()
        prof.enable()
        for u in sk:
            retrieve(u, proj)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main("--profile" in sys.argv)
