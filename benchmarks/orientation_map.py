"""Time the 2D orientation map (ALGORITHMS.md §6) on a 1024 x 1024 synthetic hair image.

Plain script: ``.venv/bin/python benchmarks/orientation_map.py``. Prints the wall time of
``orientation_map`` with its default parameters (target: <= 3 s on 2 cores), a breakdown of one
filter-bank pass, and the accuracy against the known flow field.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from hairgraph.hair.orientation2d import (
    _bank_pass,
    _SpectralBank,
    diffuse_low_confidence,
    filter_angles,
    gabor_kernel,
    orientation_map,
    sample_orientation,
)

SIZE = 1024


def flow(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Known smooth hair direction field, radians."""
    return np.pi / 2 + 0.7 * np.sin(2 * np.pi * u / SIZE * 3 + 0.3) + 0.5 * np.cos(
        2 * np.pi * v / SIZE * 2
    )


def synthetic_hair(n: int = 20000, steps: int = 80, seed: int = 0):
    """Anti-aliased curves that follow ``flow``, blurred (σ 0.7 px) with noise 0.02."""
    rng = np.random.default_rng(seed)
    pts = np.zeros((n, 2 * steps + 1, 2))
    pts[:, steps] = rng.random((n, 2)) * SIZE
    for sign, idx in ((1, range(steps, 2 * steps)), (-1, range(steps, 0, -1))):
        for i in idx:
            p = pts[:, i]
            t = flow(p[:, 0], p[:, 1])
            pts[:, i + sign] = p + sign * np.stack([np.cos(t), np.sin(t)], axis=-1)
    canvas = np.full((SIZE, SIZE), 40, np.uint8)
    levels = rng.integers(0, 16, n)
    for level in range(16):
        curves = [np.round(c * 16).astype(np.int32) for c in pts[levels == level]]
        cv2.polylines(canvas, curves, False, int(60 + 12 * level), 1, cv2.LINE_AA, 4)
    img = cv2.GaussianBlur(canvas.astype(np.float32) / 255, (0, 0), 0.7)
    img += rng.normal(0, 0.02, img.shape).astype(np.float32)
    v, u = np.mgrid[0:SIZE, 0:SIZE].astype(np.float64)
    return np.clip(img, 0, 1), np.mod(flow(u, v), np.pi)


def main() -> None:
    gray, truth = synthetic_hair()
    v, u = np.mgrid[0:SIZE, 0:SIZE]
    mask = (u - SIZE / 2) ** 2 + (v - SIZE / 2) ** 2 < (0.45 * SIZE) ** 2

    orientation_map(gray[:128, :128], mask[:128, :128])  # warm-up (FFT plans, imports)
    times, cpu = [], []
    for _ in range(5):
        t0, c0 = time.perf_counter(), time.process_time()
        om = orientation_map(gray, mask)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    print(f"orientation_map {SIZE}x{SIZE}, defaults (K=32, 3 passes, 20 diffusion iterations):")
    print(
        f"  wall time: best {min(times):.3f} s, median {np.median(times):.3f} s (5 runs);"
        f" CPU time (both cores) {np.median(cpu):.3f} s"
    )

    k = 32
    angles = filter_angles(k)
    bank = _SpectralBank(gray.shape, pad=8)
    t0 = time.perf_counter()
    specs = [bank.kernel_spectrum(gabor_kernel(a)) for a in angles]
    t_spec = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = _bank_pass(gray, bank, lambda i: specs[i], k, "positive")
    t_pass = time.perf_counter() - t0
    img_spec = bank.transform(gray)
    t0 = time.perf_counter()
    for i in range(k):
        bank.apply(img_spec, specs[i])
    t_ifft = time.perf_counter() - t0
    t0 = time.perf_counter()
    diffuse_low_confidence(res.filter_theta, np.clip(res.weight / res.weight.max(), 0, 1), mask)
    t_diff = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(k):
        cv2.filter2D(gray, cv2.CV_32F, gabor_kernel(angles[i]))
    t_f2d = time.perf_counter() - t0
    print(f"  one pass (spectra ready): {t_pass:.3f} s, of which {k} spectral products + irfft2:"
          f" {t_ifft:.3f} s")
    print(f"  {k} filter spectra (once per call): {t_spec:.3f} s; diffusion: {t_diff:.3f} s")
    print(f"  for comparison, {k} x cv2.filter2D 17x17: {t_f2d:.3f} s")

    err = np.abs(np.mod(om.theta - truth + np.pi / 2, np.pi) - np.pi / 2)
    conf = om.confidence[mask]
    above = conf > np.median(conf)
    print(
        f"  accuracy vs known flow: mean {np.degrees(err[mask].mean()):.2f} deg over the mask,"
        f" {np.degrees(err[mask][above].mean()):.2f} deg where confidence > median"
    )

    dmap = om.double_angle()
    pts = np.random.default_rng(1).random((1_000_000, 2)).astype(np.float32) * (SIZE - 1)
    t0 = time.perf_counter()
    sample_orientation(dmap, pts)
    print(f"  sample_orientation, 1M points: {1e3 * (time.perf_counter() - t0):.1f} ms")


if __name__ == "__main__":
    main()
