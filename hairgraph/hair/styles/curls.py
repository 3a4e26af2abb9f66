"""Curls, coils and waves (a helix around the grown centreline), turned-under tips, clumps."""

from __future__ import annotations

import numpy as np
from scipy import sparse

from hairgraph.hair.frames import cross, tangents, transport_frames
from hairgraph.hair.helix import helix_offsets, helix_speed
from hairgraph.hair.kmeans import kmeans

from ._common import dot, normalise, smoothstep
from .params import StyleParams
from .scalp import Scalp

_CLUMP_REACH_MM = 25.0  # clumping fades for strands this far from their clump's mean

def clump_labels(sc: Scalp, comb: np.ndarray, valid: np.ndarray, count: int, rng) -> np.ndarray:
    """(R,) int clump label: k-means (4 Lloyd iterations) of the valid roots' positions (mm)
    and comb directions (x 25 mm, so a clump never straddles the part); every root gets the
    label of its nearest clump centre."""
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return np.zeros(len(valid), dtype=np.int64)
    count = int(min(max(count, 1), max(idx.size // 3, 1)))
    feat = np.hstack([sc.pos, 25.0 * comb])
    return kmeans(feat[idx], count, rng, iterations=4, assign=feat)[1]


def curl(p, x, length, comb, labels, start, rng) -> np.ndarray:
    """Add curl and a gentle seeded wobble to centrelines x (R, M, 3) float32.

    ``start`` (R,) mm: where each strand's curl begins (the tie of a gathered strand: the hair
    pulled over the scalp stays smooth).

    With a curl the vertices are first moved along the centreline so that the curled strand
    comes out evenly spaced in arc length (the helix speed is sqrt(1 + (2 pi r / pitch)^2)).
    Returns the curled strands (R, M, 3) float32.
    """
    wobble = 1.2 * p.noise
    # Only strands long enough to show a curl or a wobble are worth framing.
    sub = np.flatnonzero(length > (8.0 if p.curl_radius_mm > 0 else 40.0))
    if (p.curl_radius_mm <= 0 and wobble <= 0) or sub.size == 0:
        return x
    if sub.size < len(x):
        x[sub] = curl(p, x[sub], length[sub], comb[sub], labels[sub], start[sub], rng)
        return x
    r, m = x.shape[:2]
    s = (np.linspace(0.0, 1.0, m, dtype=np.float32)[None, :] * length[:, None]).astype(np.float32)
    nlab = int(labels.max()) + 1
    clump_phase = rng.random(nlab) * 2 * np.pi
    own = rng.random(r) * 2 * np.pi
    share = np.clip(p.curl_phase_shared, 0.0, 1.0)
    phase = (clump_phase[labels] + (1.0 - share) * (own - np.pi)).astype(np.float32)
    off = np.zeros((r, m, 2), dtype=np.float32)
    if p.curl_radius_mm > 0:
        rad0 = p.curl_radius_mm * np.exp(0.15 * rng.standard_normal(nlab))[labels]
        pitch = p.curl_pitch_mm * np.exp(0.08 * rng.standard_normal(nlab))[labels]
        rad0, pitch = rad0.astype(np.float32), pitch.astype(np.float32)

        begin = start.astype(np.float32)[:, None]

        def radius(sv):
            ramp = smoothstep(0.0, 1.0, (sv - begin) / max(p.curl_start_mm, 1e-3))
            grow = 1.0 + p.curl_growth * sv / np.maximum(length[:, None], 1e-9)
            return (rad0[:, None] * ramp * grow).astype(np.float32)

        speed = helix_speed(radius(s), pitch[:, None])
        s = even_arc(x, s, speed)
        x = along(x, s / np.maximum(length[:, None], 1e-9) * (m - 1))
        rad = radius(s)
        du, dv = helix_offsets(s, rad, pitch[:, None], phase[:, None])
        off[..., 0] += du
        off[..., 1] += dv
        u, v = transport_frames(x, comb)
    else:  # a wobble needs no twist-free frame: any smooth perpendicular pair will do
        t = tangents(x)
        u = cross(t, comb[:, None, :].astype(np.float32))
        u = normalise(u, fallback=np.array([1.0, 0.0, 0.0]))
        v = cross(t, u)
    if wobble > 0:
        wl = rng.uniform(60.0, 160.0, (r, 2)).astype(np.float32)
        ph = (rng.random((r, 2)) * 2 * np.pi).astype(np.float32)
        amp = (wobble * smoothstep(0.0, 40.0, s)).astype(np.float32)
        off[..., 0] += amp * np.sin(2 * np.pi * s / wl[:, :1] + ph[:, :1])
        off[..., 1] += amp * np.sin(2 * np.pi * s / wl[:, 1:] + ph[:, 1:])
    return (x + off[..., :1] * u + off[..., 1:] * v).astype(np.float32)


def even_arc(x: np.ndarray, s: np.ndarray, speed: np.ndarray) -> np.ndarray:
    """Centreline positions (R, M) at which a curve of the given speed (R, M) (arc length of
    the curled strand per mm of centreline) is evenly spaced in its own arc length."""
    r, m = s.shape
    ds = np.diff(s, axis=1)
    cum = np.zeros((r, m), dtype=np.float64)
    np.cumsum(0.5 * (speed[:, 1:] + speed[:, :-1]) * ds, axis=1, out=cum[:, 1:])
    total = cum[:, -1:]
    target = np.linspace(0.0, 1.0, m)[None, :] * total
    # One global search: offset each row so that all rows form one increasing sequence.
    big = float(total.max()) + 1.0
    rows = (np.arange(r) * big)[:, None]
    idx = np.searchsorted((cum + rows).ravel(), (target + rows).ravel(), side="right") - 1
    idx = np.clip(idx.reshape(r, m) - (np.arange(r) * m)[:, None], 0, m - 2)
    c0 = np.take_along_axis(cum, idx, 1)
    c1 = np.take_along_axis(cum, idx + 1, 1)
    w = np.clip((target - c0) / np.maximum(c1 - c0, 1e-12), 0.0, 1.0)
    s0 = np.take_along_axis(s, idx, 1)
    s1 = np.take_along_axis(s, idx + 1, 1)
    out = (s0 + w * (s1 - s0)).astype(np.float32)
    out[:, 0], out[:, -1] = s[:, 0], s[:, -1]
    return out


def along(x: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Points of polylines x (R, M, 3) at fractional vertex indices f (R, K)."""
    m = x.shape[1]
    i0 = np.clip(f.astype(np.int64), 0, m - 2)
    w = (f - i0).astype(np.float32)[..., None]
    a = np.take_along_axis(x, i0[..., None], 1)
    b = np.take_along_axis(x, i0[..., None] + 1, 1)
    return a + w * (b - a)


def tip_in(p: StyleParams, x: np.ndarray) -> None:
    """Turn the last third of each strand (R, M, 3) under, toward the neck axis, in place."""
    if p.tip_in_mm <= 0:
        return
    m = x.shape[1]
    w = p.tip_in_mm * smoothstep(0.65, 1.0, np.linspace(0.0, 1.0, m))
    rel = x[..., [0, 2]] - np.array([0.0, -10.0])
    rel /= np.maximum(np.sqrt((rel**2).sum(-1)), 1e-9)[..., None]
    x[..., 0] -= w * rel[..., 0]
    x[..., 2] -= w * rel[..., 1]


def clump(p, x, labels, valid) -> np.ndarray:
    """Pull strands toward their clump's mean strand, more toward the tips, in place."""
    if p.clump_count <= 0 or p.clump_strength <= 0:
        return x
    r, m = x.shape[:2]
    nlab = int(labels.max()) + 1
    w = valid.astype(np.float64)
    a = sparse.csr_matrix((w, (labels, np.arange(r))), shape=(nlab, r))
    tot = np.asarray(a.sum(axis=1)).ravel()
    mean = (a @ x.reshape(r, -1)) / np.maximum(tot, 1e-9)[:, None]
    mean = mean.reshape(nlab, m, 3)
    t = np.linspace(0.0, 1.0, m, dtype=np.float32)
    pull = p.clump_strength * smoothstep(0.0, max(p.clump_ramp, 1e-3), t) ** 0.8
    to = mean[labels].astype(np.float32) - x
    # Strands that parted ways (one in front of a shoulder, one behind) do not clump.
    apart = 1.0 / (1.0 + dot(to, to) * (1.0 / _CLUMP_REACH_MM**2))
    x += (pull[None, :] * apart)[..., None] * to
    return x


# ---------------------------------------------------------------------------------------------
# Public entry point.
# ---------------------------------------------------------------------------------------------
