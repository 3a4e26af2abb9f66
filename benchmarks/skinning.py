"""Benchmark: §9.3 non-rigid ICP of 300 centre strands (40 iterations) and §9.4-9.5 frames,
bone transforms, skinning weights and linear blend skinning of 10,000 members x 100 samples.

Plain script (no asserts), synthetic data only:

    .venv/bin/python benchmarks/skinning.py [--clusters 300] [--members 10000] [--samples 100]

Synthetic clusters: centre strands S_c fall from roots on a 90 mm sphere with a gentle sway;
S_f is S_c with helical curls of a random radius and period (about a third of the clusters
straight), as a helix fit would give; members are S_c with a smooth offset growing from the
root (clumping) and a little noise. The first run compiles the numba kernels (cached on disk
afterwards): "warm-up" is timed separately. Each stage is timed once untraced (wall and
CPU seconds: the CPU time is the steadier number on a shared machine) and run again under
tracemalloc for its peak of numpy allocations; the process's max RSS is printed last.
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

from hairgraph.hair.curve_kernels import nearest_segments
from hairgraph.hair.icp import curl_stiffness, nonrigid_icp
from hairgraph.hair.resample import arc_lengths, resample_fixed
from hairgraph.hair.skinning import (
    blend,
    bone_transforms,
    offset_transfer,
    pin_roots,
    skinning_weights,
)

HEAD_R = 90.0  # mm


def synthetic_clusters(clusters: int, members: int, samples: int, seed: int = 0):
    """(rest (C, n, 3), helix_fit (C, n, 3), lambda_end (C,), members (N, n, 3),
    labels (N,)) float64 mm."""
    rng = np.random.default_rng(seed)
    theta = np.arccos(rng.uniform(np.cos(np.radians(75)), 1.0, clusters))
    phi = rng.uniform(0, 2 * np.pi, clusters)
    root = HEAD_R * np.stack([np.sin(theta) * np.cos(phi), np.cos(theta),
                              np.sin(theta) * np.sin(phi)], axis=1)
    length = rng.uniform(120.0, 300.0, clusters)
    s = np.linspace(0.0, 1.0, 4 * samples)[None, :]
    out = root / HEAD_R
    down = np.array([0.0, -1.0, 0.0])
    # Leave along the normal, bend down over the first 60 mm, sway sideways.
    blend_w = np.clip(s * length[:, None] / 60.0, 0.0, 1.0)[..., None]
    direction = (1 - blend_w) * out[:, None] + blend_w * down
    direction += 0.15 * np.sin(3 * s * np.pi + phi[:, None])[..., None] * np.array([1, 0, 0])
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    step = length[:, None, None] / (4 * samples - 1)
    rest = root[:, None] + np.concatenate(
        [np.zeros((clusters, 1, 3)), np.cumsum(direction[:, :-1] * step, axis=1)], axis=1)
    rest = resample_fixed(rest, samples).astype(np.float64)
    # Helix curls about the course (a fitted S_f): radius 3-8 mm, 15-40 mm of axis per turn.
    curly = rng.random(clusters) > 0.35
    radius = np.where(curly, rng.uniform(3.0, 8.0, clusters), 0.0)
    pitch = rng.uniform(15.0, 40.0, clusters)
    t = np.linspace(0.0, 1.0, samples)[None, :]
    ang = 2 * np.pi * t * length[:, None] / pitch[:, None]
    tan = np.gradient(rest, axis=1)
    tan /= np.linalg.norm(tan, axis=-1, keepdims=True)
    e1 = np.cross(tan, np.array([0.0, 0.0, 1.0]))
    e1 /= np.maximum(np.linalg.norm(e1, axis=-1, keepdims=True), 1e-9)
    e2 = np.cross(tan, e1)
    curl = radius[:, None, None] * (np.cos(ang)[..., None] * e1 + np.sin(ang)[..., None] * e2)
    helix_fit = rest + curl - curl[:, :1]
    period = np.where(curly, np.hypot(pitch, 2 * np.pi * radius), np.inf)
    spacing = length / (samples - 1)
    labels = rng.integers(0, clusters, members)
    grow = np.linspace(0.0, 1.0, samples)[None, :, None] ** 0.5
    offset = rng.normal(0.0, 4.0, (members, 1, 3)) * grow
    noise = np.cumsum(rng.normal(0.0, 0.08, (members, samples, 3)), axis=1)
    strands = rest[labels] + offset + noise - noise[:, :1]
    return rest, helix_fit, curl_stiffness(period, spacing), strands, labels


def distance_to_centre(x, labels, centre):
    """(N, m) distance of each sample to its cluster's centre polyline (windowed, §9.5)."""
    c = np.ascontiguousarray(centre, dtype=np.float64)
    arc = arc_lengths(c)
    x = np.ascontiguousarray(x, dtype=np.float64)
    tx = arc_lengths(x) / arc[labels, -1:]
    idx = np.empty(x.shape[:2] + (1,), np.int32)
    dist = np.empty(x.shape[:2] + (1,))
    nearest_segments(x, tx, labels.astype(np.int64), c, arc / arc[:, -1:], 0.2, 1, idx, dist)
    return dist[..., 0]


def timed(label: str, fn, *args, **kwargs):
    t0, c0 = time.perf_counter(), time.process_time()
    fn(*args, **kwargs)  # untraced: tracemalloc slows numpy's allocations down
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    tracemalloc.start()
    out = fn(*args, **kwargs)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"{label:<36s} {dt:7.3f} s wall {cpu:7.3f} s cpu   peak {peak / 2**20:7.1f} MiB")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clusters", type=int, default=300)
    ap.add_argument("--members", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=100)
    a = ap.parse_args()
    rest, helix_fit, lam, members, labels = synthetic_clusters(a.clusters, a.members, a.samples)
    print(f"{a.clusters} clusters, {a.members:,} members x {a.samples} samples, "
          f"{int((lam > 1).sum())} curly clusters (lambda_end {lam[lam > 1].min():.1f} .. "
          f"{lam.max():.1f})")
    small = slice(0, 4)  # compile (or load) the numba kernels
    t0 = time.perf_counter()
    b = bone_transforms(rest[small], helix_fit[small])
    skinning_weights(members[:2], labels[:2] % 4, b)
    nonrigid_icp(helix_fit[small], rest[small], iterations=2)
    print(f"{'warm-up (numba compile or load)':<36s} {time.perf_counter() - t0:7.3f} s wall")

    icp = timed("ICP, 40 iterations", nonrigid_icp, helix_fit, rest, 40, lam)
    md = icp.mean_distance
    print(f"  mean distance to S_c: {md[:, 0].mean():.2f} mm -> {md[:, -1].mean():.2f} mm "
          f"(curly {md[lam > 1, -1].mean():.2f}, straight {md[lam <= 1, -1].mean():.3f})")
    deformed = icp.points
    bones = timed("Bishop frames + bone transforms", bone_transforms, rest, deformed)
    idx, w = timed("skinning weights (4 nearest bones)", skinning_weights, members, labels, bones)
    x = timed("linear blend skinning", blend, members, labels, idx, w, bones)
    final = timed("root pinning", pin_roots, members, x)
    moved = np.linalg.norm(final - members, axis=-1)
    print(f"members moved {moved.mean():.2f} mm on average (max {moved.max():.1f}); "
          f"roots moved {moved[:, 0].max():.2e} mm")
    # Cluster coherence: how much each sample's distance to its centre strand changes.
    before = distance_to_centre(members, labels, rest)
    for name, x in (("LBS", final), ("offset transfer", offset_transfer(members, labels, rest,
                                                                          deformed))):
        change = np.abs(distance_to_centre(x, labels, deformed) - before)
        print(f"  {name:<16s} |change of distance to the centre strand|: mean "
              f"{change.mean():.2f} mm, 95th percentile {np.percentile(change, 95):.2f} mm")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS {rss:.0f} MiB")


if __name__ == "__main__":
    main()
