"""A procedural tuft of curly strands on a sphere: demo and test data with known structure."""

from __future__ import annotations

import numpy as np

from hairgraph.limits import check_allocation

#: Peak working bytes per generated point of :func:`curly_tuft` and :func:`wavy_hair`
#: (measured with tracemalloc: about 205, rounded up).
TUFT_BYTES_PER_POINT = 224


def tuft_bytes(count: int, points: int) -> int:
    """Estimated peak bytes of generating ``count`` strands of ``points`` points."""
    return int(count) * int(points) * TUFT_BYTES_PER_POINT


def curly_tuft(count: int, points: int, length_mm: float, curl_radius_mm: float,
               seed: int = 0, sphere_radius_mm: float = 90.0) -> tuple[np.ndarray, np.ndarray]:
    """Strands rooted on the upper half of a sphere, falling outward and down, with curls.

    Parameters
    ----------
    count : number of strands S.
    points : vertices per strand n (spaced unevenly in arc length, root densest).
    length_mm : mean strand length (each strand varies by up to +-20 %).
    curl_radius_mm : helix radius of the curls (pitch 25 mm of centreline arc length).
    seed : random seed; equal seeds give equal strands.
    sphere_radius_mm : radius of the root sphere, centred at the origin.

    Returns
    -------
    points : (S, n, 3) float32, mm, y up.
    root_index : (S,) int32, 0..S-1.

    Raises :class:`~hairgraph.limits.MemoryBudgetError` before allocating if it cannot fit.
    """
    check_allocation(tuft_bytes(count, points), "generating curves",
                     detail=f"{count:,} strands × {points:,} points")
    rng = np.random.default_rng(seed)
    # Roots uniform on the cap y > 0.2 R (area-uniform: y uniform on a sphere).
    y = rng.uniform(0.2, 1.0, count)
    phi = rng.uniform(-np.pi, np.pi, count)
    r_xz = np.sqrt(1.0 - y * y)
    normal = np.stack([r_xz * np.sin(phi), y, r_xz * np.cos(phi)], axis=1)
    root = normal * sphere_radius_mm
    length = length_mm * rng.uniform(0.8, 1.2, count)
    s = np.linspace(0.0, 1.0, points) ** 1.5  # uneven spacing: Resample has work to do
    arc = s[None, :] * length[:, None]  # (S, n) arc length of each vertex
    # Centreline: leave along the normal, bend toward -y with arc length (gravity).
    down = np.array([0.0, -1.0, 0.0])
    bend = np.clip(arc / 60.0, 0.0, 1.0)[..., None]
    direction = (1.0 - bend) * normal[:, None, :] + bend * down
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    step = np.diff(arc, axis=1, prepend=0.0)[..., None]
    centre = root[:, None, :] + np.cumsum(direction * step, axis=1)
    # Curl: a helix around the centreline, in a frame (e1, e2) perpendicular to it.
    side = np.cross(direction, np.array([0.0, 0.0, 1.0]))
    side /= np.maximum(np.linalg.norm(side, axis=-1, keepdims=True), 1e-9)
    other = np.cross(direction, side)
    phase = rng.uniform(0.0, 2 * np.pi, count)[:, None]
    angle = 2 * np.pi * arc / 25.0 + phase
    grow = np.clip(arc / 20.0, 0.0, 1.0)  # curls start a little away from the root
    radius = curl_radius_mm * grow
    offset = radius[..., None] * (np.cos(angle)[..., None] * side + np.sin(angle)[..., None]
                                  * other)
    offset -= offset[:, :1]  # keep the root exactly on the sphere
    return (centre + offset).astype(np.float32), np.arange(count, dtype=np.int32)


def uv_sphere(radius=90.0, n_lat=24, n_lon=48, centre=(0.0, 0.0, 0.0)):
    """Closed UV-sphere mesh: (V, 3) mm vertices, (F, 3) faces wound counter-clockwise seen
    from outside (outward normals)."""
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
    verts = np.vstack([[0, 1, 0], ring, [0, -1, 0]]) * radius + np.asarray(centre)
    idx = 1 + np.arange(len(ring)).reshape(len(th), n_lon)
    nxt = np.roll(idx, -1, axis=1)
    faces = [np.stack([np.zeros(n_lon, int), nxt[0], idx[0]], 1)]
    a, b, c, d = idx[:-1], nxt[:-1], nxt[1:], idx[1:]
    faces += [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    faces += [np.stack([np.full(n_lon, len(verts) - 1), idx[-1], nxt[-1]], 1)]
    faces = np.vstack(faces)
    tri = verts[faces] - np.asarray(centre)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if np.mean(np.sum(normal * tri.mean(1), axis=1)) < 0:  # make the winding outward
        faces = faces[:, ::-1]
    return verts, np.ascontiguousarray(faces)


def wavy_hair(count, radius=90.0, samples=100, seed=0, wave=5.0, period=80.0):
    """Strands rooted on the upper sphere, combed back along great circles toward a point
    behind and below the head, then hanging straight down; strands from higher roots lie
    further out. The waves are a smooth function of position (neighbours wave together)."""
    check_allocation(tuft_bytes(count, samples), "generating wavy hair",
                     detail=f"{count:,} strands × {samples:,} points")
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
