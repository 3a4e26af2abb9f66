"""Benchmark: 3D orientation field from 10,000 x 100 synthetic strands on a 2 mm grid,
harmonic diffusion, occupancy, growth of 10,000 strands, packed on-disk size.

Plain script (no asserts), synthetic data only:

    .venv/bin/python benchmarks/field_grow.py
"""

from __future__ import annotations

import io
import resource
import time

import numpy as np

from hairgraph.hair.field import (
    OrientationField,
    field_from_strands,
    harmonic_fill,
    normalize,
    occupancy_from_known,
    splat_strands,
)
from hairgraph.hair.grid import Grid
from hairgraph.hair.grow import grow_strands, mean_closest_point_distance

HEAD_R = 90.0  # mm, sphere "head" centred at the origin


def synthetic_hairstyle(n_strands: int = 10_000, samples: int = 100, seed: int = 0):
    """Long straight hair on a sphere head: each strand runs down its meridian at a
    layer-dependent height above the scalp, then falls vertically, with a slight sideways
    drift. Returns points (S, samples, 3) float32, roots (S, 3), normals (S, 3)."""
    rng = np.random.default_rng(seed)
    theta0 = np.arccos(rng.uniform(np.cos(np.radians(70)), 1.0, n_strands))  # from +y
    phi = rng.uniform(0, 2 * np.pi, n_strands)
    layer = rng.uniform(2.0, 45.0, n_strands)  # mm above the scalp once lifted (voluminous)
    total = rng.uniform(180.0, 320.0, n_strands)  # strand length, mm
    t = np.linspace(0.0, 1.0, 4 * samples)[None, :] * total[:, None]  # arc-length param
    # Meridian part: angle theta(s) with radius r(s) rising from the scalp to r_layer.
    r_layer = HEAD_R + layer
    arc = (np.pi / 2 - theta0) * r_layer  # length of the meridian part (approx.)
    on_arc = t < arc[:, None]
    theta = theta0[:, None] + np.minimum(t, arc[:, None]) / r_layer[:, None]
    lift = 1.0 - np.exp(-np.minimum(t, arc[:, None]) / 6.0)
    r = HEAD_R + layer[:, None] * lift
    drop = np.where(on_arc, 0.0, t - arc[:, None])
    sway = 0.08 * drop * np.sin(phi)[:, None]  # gentle sideways drift below the equator
    x = r * np.sin(theta) * np.cos(phi)[:, None] + sway * 0.3
    z = r * np.sin(theta) * np.sin(phi)[:, None]
    y = r * np.cos(theta) - drop
    pts = np.stack([x, y, z], axis=-1)
    from hairgraph.hair.resample import resample_fixed

    pts = resample_fixed(pts, samples)
    roots = pts[:, 0].copy()
    normals = normalize(roots.astype(np.float64)).astype(np.float32)
    return pts, roots, normals


def sphere_sdf(points: np.ndarray):
    r = np.linalg.norm(points, axis=1)
    grad = points / np.maximum(r, 1e-9)[:, None]
    return r - HEAD_R, grad


def timed(label, fn, *args, repeat=1, **kw):
    """Run ``fn`` ``repeat`` times; print the first (cold memory) and best later times."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        times.append(time.perf_counter() - t0)
    extra = f"   (first call {times[0]:.3f} s)" if repeat > 1 else ""
    best = min(times[1:]) if repeat > 1 else times[0]
    print(f"{label:<46s} {best:8.3f} s{extra}")
    return out, best


def uniform_case(n_roots: int, length: float):
    """Every strand alive for ``length`` 1 mm steps: straight up in a full hair volume."""
    grid = Grid(origin=[-160, -1.0, -160], spacing=2.0, dims=[160, int(length / 2) + 8, 160])
    direction = np.zeros(grid.shape + (3,), np.float32)
    direction[..., 1] = 1.0
    ones = np.ones(grid.shape, bool)
    field = OrientationField(grid, direction, ones, ones, np.ones(grid.shape, np.float32))
    rng = np.random.default_rng(1)
    roots = np.stack(
        [rng.uniform(-150, 150, n_roots), np.zeros(n_roots), rng.uniform(-150, 150, n_roots)],
        axis=1,
    )
    return field, roots, np.tile([0.0, 1.0, 0.0], (n_roots, 1))


def main() -> None:
    pts, roots, normals = synthetic_hairstyle()
    head_box = np.array([[-HEAD_R] * 3, [HEAD_R] * 3])
    grid = Grid.around(np.concatenate([pts.reshape(-1, 3), head_box]), 2.0)
    print(f"strands {pts.shape}, grid dims {grid.shape} ({grid.size / 1e6:.2f} M voxels)")
    head_inside = np.linalg.norm(grid.voxel_centres(), axis=-1) < HEAD_R

    (V, W), _ = timed("splat 10k x 100 (bincount)", splat_strands, pts, None, grid)
    coh = np.divide(np.linalg.norm(V, axis=-1), W, out=np.zeros_like(W), where=W > 0)
    known = (W > 0.05) & (coh > 0.3)
    unit = normalize(V)
    unit[~known] = 0
    print(f"  known voxels {known.sum()}")
    (filled, info), _ = timed(
        "harmonic fill, 30 mm band (CG f32, 3 comps)", harmonic_fill, unit, known, 15.0
    )
    print(f"  unknowns {info['unknowns']}, CG iterations {info['iterations']}")
    timed("occupancy (dilate/erode/fill/head)", occupancy_from_known, known,
          head_inside=head_inside)
    field, _ = timed(
        "field_from_strands total", field_from_strands, pts, None, grid, head_inside=head_inside
    )
    print(f"  occupancy voxels {field.occupancy.sum()}")

    src_len = np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum(1)
    grown, _ = timed(
        "grow 10k roots, sphere SDF, L_max 1.05x", grow_strands, field, roots, normals,
        max_length_mm=1.05 * float(src_len.max()), sdf=sphere_sdf, repeat=3,
    )
    v = grown.valid
    print(
        f"  valid {v.sum()}, mean length {grown.length_mm[v].mean():.1f} mm (source"
        f" {src_len.mean():.1f} mm), stop reasons {np.bincount(grown.stop_reason).tolist()}"
    )
    d_gs = mean_closest_point_distance(grown.points[v], pts)
    d_sg = mean_closest_point_distance(pts, grown.points[v])
    print(f"  mean closest-point distance grown->source {d_gs:.3f} mm, source->grown {d_sg:.3f}")
    capped, _ = timed(
        "grow 10k roots, per-root L_max = source length", grow_strands, field, roots, normals,
        max_length_mm=src_len, sdf=sphere_sdf,
    )
    same = np.linalg.norm(capped.points[v] - pts[v], axis=-1).mean(axis=1)
    # Strands rising to different layers cross near the scalp, where the field holds their
    # mean, so a regrown strand may follow a neighbour's path: only the set distance is tight.
    print(f"  same-index mean point distance: median {np.median(same):.3f} mm")

    for steps in (500, 1000):
        f_u, r_u, n_u = uniform_case(10_000, steps)
        timed(f"grow 10k roots x {steps} steps (all alive)", grow_strands, f_u, r_u, n_u,
              max_length_mm=float(steps), repeat=3)
        del f_u

    arrays = field.to_arrays()
    bio = io.BytesIO()
    np.savez_compressed(bio, **arrays)
    print(
        f"packed field: crop {tuple(int(c) for c in arrays['crop_shape'])}, savez_compressed"
        f" {bio.tell() / 1e6:.2f} MB (float32 direction + bool occupancy:"
        f" {grid.size * 13 / 1e6:.0f} MB)"
    )
    back = OrientationField.from_arrays(arrays)
    occ = field.occupancy
    dots = np.sum(back.direction[occ] * field.direction[occ], axis=-1)
    err = np.degrees(np.arccos(np.clip(dots.min(), -1, 1)))
    print(f"  round-trip max angle error {err:.3f} deg")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()
