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
from hairgraph.hair.tuft import uv_sphere, wavy_hair

SIZE = 1024
STRANDS = 10_000
SAMPLES = 100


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
