"""Benchmark: cluster centres (ALGORITHMS §9.1) and their piecewise-helix depth (§8, §9.2).

Catalogue hairstyles with waves and curls (``long_wavy_centre``, ``bob_curly``,
``shoulder_curly``, ``long_curly``) are grown from the standard roots; each is clustered
(timed at 10,000 strands x 100 samples into 300 clusters) and 75 centre strands of each make
the 300 strands to fit. They are seen by a weak-perspective camera at 2.5 px/mm (ALGORITHMS
§10.1) and by a pinhole (f = 1500 px at 600 mm). The depth prior is each strand's own depth
low-passed along the strand (its curls removed, as the combined database hairstyle gives a
plausible course but not the photo's curls); the 2D input is the strand's exact projection.

Prints the time (all, per strand), the 2D fit error and the reprojection error (px), pieces
per strand, prior-depth pieces, peak memory, and two depth errors against the true depth
(mm, RMS per strand, up to the global mirror): *course* -- relative to the root, where the
fit's error accumulates along the strand (the non-rigid ICP of §9.3 then bends S_f's course
onto S_c) -- and *curls* -- of the detail above an 8-sample low-pass, which the prior lacks
and the helices are there to supply.
Plain script (no asserts):

    .venv/bin/python benchmarks/helix_fit.py [--roots 10000] [--per-style 75]
"""

from __future__ import annotations

import argparse
import resource
import time
import tracemalloc

import numpy as np
from scipy.ndimage import gaussian_filter1d

from hairgraph.hair.camera import PinholeCamera, WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.clusters import cluster_strands
from hairgraph.hair.head import build_standard_head, head_sdf_grid
from hairgraph.hair.helix_fit import build_dictionary, fit_helices, reprojection_error
from hairgraph.hair.roots import scalp_roots
from hairgraph.hair.styles import CATALOGUE, generate_style

STYLES = ("long_wavy_centre", "bob_curly", "shoulder_curly", "long_curly")
LOW_PASS = 8.0  # samples: the prior's smoothing, and the course / curls split


def centre_strands(roots: int, per_style: int):
    """(S, 100, 3) mm centre strands of the curly catalogue styles, their style index, and
    the clustering time of the first style."""
    head = build_standard_head()
    sdf = head_sdf_grid(head, spacing_mm=2.0, pad_mm=40.0)
    rts = scalp_roots(head, count=roots, seed=0)
    out, style, cluster_s = [], [], None
    for i, name in enumerate(STYLES):
        res = generate_style(CATALOGUE[name], head, rts, sdf, samples=100)
        t0 = time.perf_counter()
        cl = cluster_strands(res.points, k=300, valid=res.valid, seed=0)
        if cluster_s is None:
            cluster_s = (time.perf_counter() - t0, int(res.valid.sum()), cl.count)
        pick = np.random.default_rng(i).choice(cl.centre, min(per_style, cl.count), replace=False)
        out.append(res.points[pick].astype(np.float64))
        style += [i] * len(pick)
    return np.concatenate(out), np.array(style), cluster_s


def cameras():
    rot = camera_rotation(20.0, 5.0, 0.0)
    weak = WeakPerspectiveCamera(rot, [0.0, 0.0, 600.0], 2.5, 512.0, 512.0, 1024, 1024)
    k = [[1500.0, 0.0, 512.0], [0.0, 1500.0, 512.0], [0.0, 0.0, 1.0]]
    pinhole = PinholeCamera(k, rot, [0.0, 0.0, 600.0], 1024, 1024)
    return {"weak perspective": weak, "pinhole": pinhole}


def depth_rms(depth, truth, detail=False):
    """(S,) RMS depth error relative to the root (or of the detail above the low-pass),
    up to the global mirror."""
    a, b = depth - depth[:, :1], truth - truth[:, :1]
    if detail:
        a, b = (z - gaussian_filter1d(z, LOW_PASS, axis=1, mode="nearest") for z in (a, b))
    return np.minimum(np.sqrt(np.mean((a - b) ** 2, axis=1)),
                      np.sqrt(np.mean((-a - b) ** 2, axis=1)))


def run(name, cam, strands, style) -> None:
    uv, z_true = cam.project(strands)
    z_prior = gaussian_filter1d(z_true, LOW_PASS, axis=1, mode="nearest")  # curls removed
    prior = cam.unproject(uv, z_prior)
    t0, c0 = time.perf_counter(), time.process_time()
    fit = fit_helices(prior, cam, uv=uv)
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    tracemalloc.start()
    fit_helices(prior, cam, uv=uv)  # again, traced (tracing slows it down)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    reproj = np.sqrt(np.mean(reprojection_error(fit.points, cam, uv) ** 2, axis=1))
    counts = np.diff(fit.pieces.offsets)
    print(f"{name}: {len(strands)} strands in {dt:.2f} s wall, {cpu:.2f} s CPU (both threads; "
          f"{1e3 * dt / len(strands):.1f} ms wall per strand), traced peak "
          f"{peak / 2**20:.0f} MiB; pieces per strand mean "
          f"{counts.mean():.1f} (max {counts.max()}), prior-depth pieces "
          f"{fit.pieces.fallback.mean():.0%}")
    print(f"  2D fit RMS px: median {np.median(fit.rms_px):.2f}, 90% "
          f"{np.percentile(fit.rms_px, 90):.2f}, max {fit.rms_px.max():.2f}; reprojection RMS px "
          f"median {np.median(reproj):.2f}, max {reproj.max():.2f}")
    for i, s in enumerate(STYLES):
        m = style == i
        line = f"  {s:17s} depth RMS mm, median / 90%:"
        for what, detail in (("course", False), ("curls", True)):
            ep, ef = (depth_rms(z[m], z_true[m], detail) for z in (z_prior, fit.depth))
            line += (f"  {what}: prior {np.median(ep):5.2f} / {np.percentile(ep, 90):5.2f}, "
                     f"fit {np.median(ef):5.2f} / {np.percentile(ef, 90):5.2f}")
        print(line)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--roots", type=int, default=10_000)
    ap.add_argument("--per-style", type=int, default=75)
    args = ap.parse_args()
    strands, style, (c_s, c_n, c_k) = centre_strands(args.roots, args.per_style)
    print(f"clusters: {c_n} strands x 100 samples into {c_k} in {c_s:.2f} s")
    t0 = time.perf_counter()
    build_dictionary()
    print(f"dictionary: {time.perf_counter() - t0:.2f} s (once per process)")
    for name, cam in cameras().items():
        run(name, cam, strands, style)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak RSS {rss:.0f} MiB")


if __name__ == "__main__":
    main()
