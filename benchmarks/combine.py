"""Benchmark: 6-label hairstyle combination (ALGORITHMS §4.5) on a 2 mm grid around the
standard head: the 8 mm α-expansion, the 2 mm band re-solve, energies, cycles, seconds per
stage (sites, coarse problem and solve, band selection, problem and solve, energy report,
outputs) and per move phase (move graphs, max-flow, accept test, energies), peak memory.

Plain script (no asserts), synthetic data only:

    .venv/bin/python benchmarks/combine.py [band_coarse_vox]   (default: combine_fields')

Labels: six hair shells over the standard head's implicit surface (thickness 20-45 mm, cut
at label-dependent heights, long at the back), each with a smooth directed field: downward
along the head with a label-dependent swirl about the vertical axis (labels 0-2 turn one way,
3-5 the other, so some label pairs are incompatible). Each label's "best strand" is 100
samples along a meridian at azimuth 60 k degrees.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np

from hairgraph.hair.combine import combine_fields
from hairgraph.hair.grid import Grid
from hairgraph.hair.head import head_implicit

K = 6


def scene():
    """Grid, head interior, K directions, K occupancies, K strands (setup, not timed)."""
    corners = np.array([[-130.0, -150.0, -140.0], [130.0, 150.0, 140.0]])
    grid = Grid.around(corners, 2.0, pad_mm=0.0)
    centres = grid.voxel_centres().reshape(-1, 3)
    sdf = head_implicit(centres).reshape(grid.shape).astype(np.float32)
    head_inside = sdf < 0
    x, y, z = (centres[:, a].reshape(grid.shape).astype(np.float32) for a in range(3))
    azim = np.arctan2(x, z)
    tangential = np.stack([np.cos(azim), np.zeros_like(azim), -np.sin(azim)], axis=-1)
    down = np.array([0.0, -1.0, 0.0], dtype=np.float32)
    r_h = np.sqrt(x * x + z * z) + 1e-6
    outward = np.stack([x / r_h, np.zeros_like(x), z / r_h], axis=-1)
    directions, occupancies, strands = [], [], []
    for k in range(K):
        swirl = (0.25 + 0.3 * (k % 3)) * (1.0 if k < 3 else -1.0)
        d = down + swirl * tangential + 0.3 * outward * (y[..., None] > 40)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        directions.append(d.astype(np.float32))
        thick = 20.0 + 5.0 * k
        cut = -20.0 - 60.0 * (0.5 + 0.5 * np.cos(azim)) - 10.0 * k  # longer at the back
        occupancies.append((sdf >= 0) & (sdf < thick) & (y > cut))
        phi = np.radians(60.0 * k)
        t = np.linspace(0.0, 1.0, 100)
        polar = 0.2 + 1.2 * t
        r = 100.0
        strands.append(
            np.stack(
                [
                    r * np.sin(polar) * np.sin(phi),
                    40 + r * np.cos(polar),
                    r * np.sin(polar) * np.cos(phi),
                ],
                axis=1,
            )
        )
    return grid, head_inside, directions, occupancies, strands


def warm_up() -> str:
    """Load (or, on a fresh checkout, compile) the MRF kernels on a tiny problem, so the
    timed run measures the solve, not numba's cache."""
    grid, _, directions, occupancies, strands = tiny_scene()
    start = time.perf_counter()
    combine_fields(directions, occupancies, strands, grid)
    return f"a 3-label 16^3 combination in {time.perf_counter() - start:.2f} s"


def tiny_scene():
    """A 16^3 voxel cut of :func:`scene`'s kind: three slabs along x (setup of warm_up)."""
    grid = Grid(origin=np.zeros(3), spacing=2.0, dims=np.array([16, 16, 16]))
    occ = np.zeros(grid.shape, dtype=bool)
    occ[2:14, 2:14, 2:14] = True
    d = np.zeros(grid.shape + (3,), dtype=np.float32)
    d[..., 1] = -1.0
    t = np.linspace(0.0, 1.0, 100)[:, None]
    strands = [np.hstack([4 + 8 * k + 0 * t, 20 * t, 16 + 0 * t]) for k in range(3)]
    return grid, None, [d, d, -d], [occ] * 3, strands


def main() -> None:
    t0 = time.perf_counter()
    grid, head_inside, directions, occupancies, strands = scene()
    setup = time.perf_counter() - t0
    print(f"setup: grid {grid.shape} ({grid.size / 1e6:.2f} M voxels), {setup:.1f} s")
    kw = {"band_coarse_vox": float(sys.argv[1])} if len(sys.argv) > 1 else {}
    t1, c1 = time.perf_counter(), time.process_time()
    compiled = warm_up()
    print(f"loading the compiled kernels: {time.perf_counter() - t1:.2f} s ({compiled})")
    t1, c1 = time.perf_counter(), time.process_time()
    res = combine_fields(directions, occupancies, strands, grid, head_inside=head_inside, **kw)
    total, cpu = time.perf_counter() - t1, time.process_time() - c1
    r = res.report
    sec = r["seconds"]
    print(f"fine sites {r['sites']:,}  edges {r['edges']:,}")
    print(f"coarse (8 mm) sites {r['coarse_sites']:,}  edges {r['coarse_edges']:,}")
    print(
        f"band (2 mm) sites {r['band_sites']:,} ({r['band_sites'] / r['sites']:.0%})"
        f"  edges {r['band_edges']:,}"
    )
    for name, rep in (("coarse", r["coarse"]), ("band", r["band"])):
        if rep is None:
            continue
        phases = getattr(rep, "phases", {})  # (absent before the phase timers)
        print(
            f"{name + ' solve:':13s} {rep.seconds:.2f} s, {rep.cycles} cycles, "
            f"{rep.moves_accepted}/{rep.moves_tried} moves, energy {rep.initial_energy:.0f} -> "
            f"{rep.energy:.0f}; " + ", ".join(f"{k} {v:.2f}" for k, v in phases.items())
        )
    print(f"fine Eq. 3 energy: upsampled {r['energy_upsampled']:.0f} -> final {r['energy']:.0f}")
    print("stage seconds: " + ", ".join(f"{k} {v:.2f}" for k, v in sec.items()))
    print(f"total {total:.2f} s wall, {cpu:.2f} s CPU (without the energy report "
          f"{total - sec['energy']:.2f} s)")
    counts = np.bincount(res.labels[res.labels >= 0], minlength=K)
    print(f"label counts {counts.tolist()}, occ_c voxels {int(res.occupancy.sum()):,}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {peak:.0f} MB")


if __name__ == "__main__":
    main()
