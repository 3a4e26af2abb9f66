"""Time the synthetic hair photo renderer (ALGORITHMS.md §10.1) at paper scale.

Plain script: ``.venv/bin/python benchmarks/render_photo.py [--png out.png]``. Renders 10,000
wavy strands x 100 samples over a UV-sphere head at 1024 x 1024 (target: <= ~3 s on 2 cores),
prints the wall time of ``render_hair_photo`` (best and median of a few runs), ``trace_strokes``
and, when ``hairgraph.hair.orientation2d`` is available, the Gabor orientation error of the
photo against its ground-truth map.
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from hairgraph.hair.camera import WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.render_photo import linear_to_display, render_hair_photo, trace_strokes

SIZE = 1024
STRANDS = 10_000
SAMPLES = 100


def uv_sphere(radius=90.0, n_lat=60, n_lon=120):
    """Closed UV-sphere head stand-in: (V, 3) mm vertices, (F, 3) faces."""
    th = np.linspace(0, np.pi, n_lat + 1)[1:-1]
    ph = np.linspace(0, 2 * np.pi, n_lon, endpoint=False)
    ring = np.stack(
        [
            np.outer(np.sin(th), np.cos(ph)),
            np.outer(np.cos(th), np.ones_like(ph)),
            np.outer(np.sin(th), np.sin(ph)),
        ],
        axis=-1,
    ).reshape(-1, 3)
    verts = np.vstack([[0, 1, 0], ring, [0, -1, 0]]) * radius
    idx = 1 + np.arange(len(ring)).reshape(len(th), n_lon)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.zeros(n_lon, int), nxt[0], idx[0]], 1)]
    a, b, c, d = idx[:-1], nxt[:-1], nxt[1:], idx[1:]
    faces += [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    faces += [np.stack([np.full(n_lon, len(verts) - 1), idx[-1], nxt[-1]], 1)]
    return verts, np.vstack(faces)


def wavy_hair(count, radius=90.0, samples=SAMPLES, seed=0, wave=5.0, period=80.0):
    """Strands combed back over the sphere along great circles, then hanging, with waves
    that are a smooth function of position (the generator of tests/test_render_photo.py)."""
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(count * 4, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    polar = np.degrees(np.arccos(d[:, 1]))
    keep = (polar < 80) & ~((d[:, 2] > 0.0) & (polar > 45 - 25 * d[:, 2]))
    dirs = d[keep][:count]
    polar = np.degrees(np.arccos(dirs[:, 1]))
    length = rng.uniform(200, 280, count)[:, None]
    layer = radius + 1.5 + (10 * (1 - polar / 80) + rng.uniform(0, 2, count))[:, None]
    t = np.linspace(0, 1, samples)[None] * length
    sink = np.array([0.0, -0.6, -0.8])
    axis = np.cross(dirs, sink)
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    perp = np.cross(axis, dirs)
    ang = np.minimum(t / layer, np.arccos(np.clip(dirs @ sink, -1, 1))[:, None])
    on_sphere = dirs[:, None] * np.cos(ang)[..., None] + perp[:, None] * np.sin(ang)[..., None]
    p = on_sphere * (radius + (layer - radius) * np.clip(t / 15.0, 0, 1))[..., None]
    below = on_sphere[..., 1] < -0.15
    first = np.where(below.any(1), below.argmax(1), samples - 1)
    rows = np.arange(count)
    stop = p[rows, first]
    hang = (t - t[rows, first][:, None])[..., None]
    out = stop / np.linalg.norm(stop, axis=1, keepdims=True)
    hanging = stop[:, None] + hang * (np.array([0.0, -1.0, 0.0]) + 0.15 * out[:, None])
    p = np.where((np.arange(samples)[None] >= first[:, None])[..., None], hanging, p)
    side = np.cross(np.gradient(p, axis=1), p)
    side /= np.linalg.norm(side, axis=-1, keepdims=True) + 1e-9
    az = np.arctan2(p[..., 2], p[..., 0])
    amp = wave * rng.uniform(0.7, 1.3, (count, 1)) * np.clip(t / 40, 0, 1)
    phase = rng.normal(0, 0.1, (count, 1))
    p = p + side * (amp * np.sin(2 * np.pi * p[..., 1] / period + 2 * az + phase))[..., None]
    return p.astype(np.float32)


def orientation_error(rendered) -> float | None:
    """Mean Gabor-vs-ground-truth angle (degrees) over mask pixels above median confidence."""
    try:
        from hairgraph.hair.orientation2d import orientation_map
    except ImportError:
        return None
    luma = linear_to_display(rendered.image).astype(np.float32) / 255.0
    luma = luma @ np.array([0.299, 0.587, 0.114], np.float32)
    om = orientation_map(luma, rendered.mask)
    m = rendered.mask & (om.confidence > np.median(om.confidence[rendered.mask]))
    d = np.abs(np.mod(om.theta[m] - rendered.theta[m], np.pi))
    return float(np.degrees(np.minimum(d, np.pi - d)).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--png", help="also write the photo (sRGB) to this PNG")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    verts, faces = uv_sphere()
    pts = wavy_hair(STRANDS)
    print(f"{STRANDS} strands x {SAMPLES} samples, {SIZE}x{SIZE} px, head {len(faces)} faces")
    for yaw in (160.0, 20.0):
        cam = WeakPerspectiveCamera(
            camera_rotation(yaw, -5, 0), [0, 0, 1000], SIZE / 420, SIZE / 2, 0.4 * SIZE, SIZE, SIZE
        )
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            rendered = render_hair_photo(cam, pts, None, verts, faces, seed=0)
            times.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        strokes = trace_strokes(rendered, cam, pts, None, count=5, seed=0)
        t_strokes = time.perf_counter() - t0
        print(
            f"yaw {yaw:5.0f}: render_hair_photo best {min(times):.2f} s, median "
            f"{np.median(times):.2f} s; hair covers {rendered.mask.mean():.0%} of the image; "
            f"trace_strokes {t_strokes:.2f} s ({len(strokes)} strokes)"
        )
        if args.png and yaw == 160.0:
            bgr = cv2.cvtColor(linear_to_display(rendered.image), cv2.COLOR_RGB2BGR)
            cv2.imwrite(args.png, bgr)

    small = WeakPerspectiveCamera(
        camera_rotation(180, -5, 0), [0, 0, 1000], 256 / 420, 128, 0.4 * 256, 256, 256
    )
    err = orientation_error(render_hair_photo(small, wavy_hair(2000), None, verts, faces))
    if err is None:
        print("orientation2d not importable: orientation accuracy not measured")
    else:
        print(f"Gabor orientation vs ground truth, 2,000 strands at 256^2: {err:.2f} deg")
    rendered = render_hair_photo(cam, pts, None, verts, faces, seed=0)
    err = orientation_error(rendered)
    if err is not None:
        print(f"Gabor orientation vs ground truth, full scale at 1024^2 (yaw 20): {err:.2f} deg")


if __name__ == "__main__":
    main()
