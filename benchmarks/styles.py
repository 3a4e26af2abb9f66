"""Benchmark: grow every catalogue hairstyle at paper scale (10,000 roots x 100 samples).

Prints the CPU and wall time per style, the time per stage of the growth (which parts of
``generate_style`` take the time, CPU seconds over all the styles run), the mean, max and
total over the catalogue, and the peak memory. The first style of a fresh checkout also pays
numba's one-time compile of the growth kernels (cached on disk afterwards): run twice.

    .venv/bin/python benchmarks/styles.py [--roots 10000] [--samples 100] [--styles a,b,...]
        [--standard FOLDER]  (a stored standard head/roots/SDF folder instead of building one)
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import resource
import time
import tracemalloc

import numpy as np

from hairgraph.hair.styles import CATALOGUE, SdfSampler, body_sampler, generate_style

#: Functions called by generate_style, reported as its stages (module, function).
STAGES = (
    ("scalp", "scalp_of"), ("cuts", "target_lengths"), ("comb", "comb_directions"),
    ("gathers", "gather_of"), ("march", "march"), ("resample", "resample_ragged"),
    ("curls", "clump_labels"), ("curls", "curl"), ("curls", "tip_in"), ("curls", "clump"),
    ("resample", "resample_fixed"), ("collide", "face_push"), ("collide", "push_out"),
)


def _setup(args):
    """(head, roots, sdf): built from scratch, or read from ``--standard``."""
    if args.standard:
        from hairgraph.standard import load_standard

        return load_standard(args.standard)
    from hairgraph.hair.head import build_standard_head, head_sdf_grid
    from hairgraph.hair.roots import scalp_roots

    head = build_standard_head()
    sdf = head_sdf_grid(head, spacing_mm=args.sdf_mm, pad_mm=40.0)
    return head, scalp_roots(head, count=args.roots, seed=0), sdf


def _stage_times(profile: cProfile.Profile) -> dict[str, float]:
    """CPU seconds of each of :data:`STAGES` when called from generate_style."""
    out = {}
    for (path, _, func), (*_, callers) in pstats.Stats(profile).stats.items():
        for module, name in STAGES:
            if func == name and path.endswith(f"{module}.py"):
                out[name] = out.get(name, 0.0) + sum(
                    c[3] for (cpath, _, cfunc), c in callers.items()
                    if cfunc == "generate_style" and cpath.endswith("generate.py"))
    return out


def _run(names, head, roots, sdf, samples):
    """Grow each style; returns (wall (n,), cpu (n,), stage CPU seconds summed)."""
    wall, cpu, stages = [], [], {}
    for name in names:
        profile = cProfile.Profile(time.process_time)
        c0, w0 = time.process_time(), time.perf_counter()
        profile.enable()
        res = generate_style(CATALOGUE[name], head, roots, sdf, samples=samples)
        profile.disable()
        wall.append(time.perf_counter() - w0)
        cpu.append(time.process_time() - c0)
        per = _stage_times(profile)
        for k, v in per.items():
            stages[k] = stages.get(k, 0.0) + v
        top = ", ".join(f"{k} {v:.2f}" for k, v in sorted(per.items(), key=lambda kv: -kv[1])[:3])
        print(f"{name:34s} {wall[-1]:6.2f} s wall {cpu[-1]:6.2f} s cpu  "
              f"valid {int(res.valid.sum()):5d}  median length "
              f"{float(np.median(res.length_mm[res.valid])):6.1f} mm  ({top})", flush=True)
    return np.array(wall), np.array(cpu), stages


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--roots", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=100)
    ap.add_argument("--sdf-mm", type=float, default=2.0, help="head SDF grid spacing (mm)")
    ap.add_argument("--styles", default="", help="comma-separated subset (default: all)")
    ap.add_argument("--standard", default="", help="stored standard folder (head, roots, SDF)")
    args = ap.parse_args()

    t0 = time.perf_counter()
    head, roots, sdf = _setup(args)
    t1 = time.perf_counter()
    SdfSampler(sdf)  # one-time per grid: gradient channels
    body_sampler()  # one-time per process: body SDF grid
    t2 = time.perf_counter()
    print(f"setup: head + SDF + {len(roots.positions)} roots {t1 - t0:.2f} s, "
          f"one-time samplers {t2 - t1:.2f} s")

    names = [n for n in args.styles.split(",") if n] or list(CATALOGUE)
    w, c, stages = _run(names, head, roots, sdf, args.samples)
    print(f"\nstages (cpu s over {len(names)} styles, {c.sum():.1f} s in all):")
    for k, v in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"  {k:16s} {v:7.2f} s  {100 * v / c.sum():5.1f} %")
    print(f"  {'other':16s} {c.sum() - sum(stages.values()):7.2f} s")
    heavy = names[int(w.argmax())]
    tracemalloc.start()
    generate_style(CATALOGUE[heavy], head, roots, sdf, samples=args.samples)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    print(f"\n{len(names)} styles at {len(roots.positions)} roots x {args.samples} samples")
    print(f"wall: mean {w.mean():.2f} s, median {np.median(w):.2f} s, max {w.max():.2f} s "
          f"({heavy}), total {w.sum():.1f} s")
    print(f"cpu:  mean {c.mean():.2f} s, max {c.max():.2f} s, total {c.sum():.1f} s")
    print(f"peak traced memory of one generation ({heavy}): {peak / 2**20:.0f} MiB; "
          f"process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")


if __name__ == "__main__":
    main()
