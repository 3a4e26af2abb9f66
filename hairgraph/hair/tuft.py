"""A procedural tuft of curly strands on a sphere: demo and test data with known structure."""

from __future__ import annotations

import numpy as np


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
    """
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
