"""Benchmark: grow every catalogue hairstyle at paper scale (10,000 roots x 100 samples).

Prints the time per style (mean, max, total over the catalogue) and the peak memory.

    .venv/bin/python benchmarks/styles.py [--roots 10000] [--samples 100] [--styles a,b,...]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np

from hairgraph.hair.head import build_standard_head, head_sdf_grid
from hairgraph.hair.roots import scalp_roots
from hairgraph.hair.styles import CATALOGUE, SdfSampler, body_sampler, generate_style


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--sdf-mm", type=float, default=2.0, help="head SDF grid spacing (mm)")
    ap.add_argument("--styles", default="", help="comma-separated subset (default: all)")
    args = ap.parse_args()

    t0 = time.perf_counter()
    head = build_standard_head()
    sdf = head_sdf_grid(head, spacing_mm=args.sdf_mm, pad_mm=40.0)
    roots = scalp_roots(head, count=args.roots, seed=0)
    t1 = time.perf_counter()
    SdfSampler(sdf)  # one-time per grid: gradient channels
    body_sampler()  # one-time per process: body SDF grid
    t2 = time.perf_counter()
    print(f"setup: head + SDF + {len(roots.positions)} roots {t1 - t0:.2f} s, "
          f"one-time samplers {t2 - t1:.2f} s")

    names = [n for n in args.styles.split(",") if n] or list(CATALOGUE)
    wall, cpu = [], []
    for name in names:
        c0, w0 = time.process_time(), time.perf_counter()
        res = generate_style(CATALOGUE[name], head, roots, sdf, samples=args.samples)
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        print(f"{name:34s} {wall[-1]:6.2f} s wall {cpu[-1]:6.2f} s cpu  "
              f"valid {int(res.valid.sum()):5d}  median length "
              f"{float(np.median(res.length_mm[res.valid])):6.1f} mm", flush=True)
    w, c = np.array(wall), np.array(cpu)
    heavy = names[int(w.argmax())]
    tracemalloc.start()
    generate_style(CATALOGUE[heavy], head, roots, sdf, samples=args.samples)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"\n{len(names)} styles at {args.roots} roots x {args.samples} samples")
    print(f"wall: mean {w.mean():.2f} s, median {np.median(w):.2f} s, max {w.max():.2f} s "
          f"({names[int(w.argmax())]}), total {w.sum():.1f} s")
    print(f"cpu:  mean {c.mean():.2f} s, max {c.max():.2f} s, total {c.sum():.1f} s")
    print(f"peak traced memory of one generation ({heavy}): {peak / 2**20:.0f} MiB; "
          f"process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
