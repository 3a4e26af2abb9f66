"""The standard head of hairgraph: mesh, scalp region, landmarks, signed distance fields.

Frame H, millimetres: +y up, +z out of the face, +x toward the subject's left, origin at the
midpoint between the ear canals, sagittal symmetry plane x = 0 (the mesh is exactly
symmetric). The head is an implicit function (smooth unions of ellipsoids, capsules and bumps)
whose zero set is extracted by marching cubes on one half (x >= 0), decimated, mirrored onto the
other half across a shared seam, relaxed and projected back onto the zero set.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial.transform import Rotation

from hairgraph.hair.grid import Grid, trilinear_index

__all__ = [
    "LANDMARK_MIRROR",
    "LANDMARK_NAMES",
    "SCALP_CENTER",
    "SDFGrid",
    "StandardHead",
    "body_sdf",
    "build_standard_head",
    "head_implicit",
    "head_sdf_grid",
    "ray_hits",
    "scalp_coordinates",
    "scalp_field",
]

# ---------------------------------------------------------------------------------------------
# Implicit primitives. Points are (N, 3) float arrays in mm; every primitive returns an
# approximate signed distance (N,), negative inside.
# ---------------------------------------------------------------------------------------------


def _ellipsoid(p: np.ndarray, c, r) -> np.ndarray:
    """Approximate SDF of an axis-aligned ellipsoid with centre ``c`` and semi-axes ``r``."""
    r = np.asarray(r, dtype=np.float64)
    q = (p - np.asarray(c, dtype=np.float64)) / r
    k0 = np.sqrt(np.einsum("ij,ij->i", q, q))
    qr = q / r
    k1 = np.sqrt(np.einsum("ij,ij->i", qr, qr))
    return np.where(k1 > 1e-12, k0 * (k0 - 1.0) / np.maximum(k1, 1e-12), -r.min())


def _ellipse(u: np.ndarray, w: np.ndarray, ru, rw) -> np.ndarray:
    """Approximate SDF of the ellipse (u/ru)^2 + (w/rw)^2 = 1 (an elliptic cylinder in 3D)."""
    qu, qw = u / ru, w / rw
    k0 = np.sqrt(qu**2 + qw**2)
    k1 = np.sqrt((qu / ru) ** 2 + (qw / rw) ** 2)
    return np.where(k1 > 1e-12, k0 * (k0 - 1.0) / np.maximum(k1, 1e-12), -np.minimum(ru, rw))


def _capsule(p: np.ndarray, a, b, ra: float, rb: float | None = None) -> np.ndarray:
    """SDF of a segment a-b swept by a sphere whose radius goes linearly from ra to rb."""
    a = np.asarray(a, dtype=np.float64)
    ba = np.asarray(b, dtype=np.float64) - a
    pa = p - a
    h = np.clip(pa @ ba / (ba @ ba), 0.0, 1.0)
    rad = ra if rb is None else ra + (rb - ra) * h
    return np.linalg.norm(pa - h[:, None] * ba, axis=1) - rad


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (union) with blend width ``k`` mm."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b + (a - b) * h - k * h * (1.0 - h)


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth maximum (intersection / subtraction) with blend width ``k`` mm."""
    return -_smin(-a, -b, k)


def _rotated_frame(p: np.ndarray, c, axis: str, deg: float) -> np.ndarray:
    """Points ``p (N, 3)`` expressed in a frame rotated by ``deg`` about +``axis`` through ``c``
    (the inverse rotation applied to ``p - c``)."""
    q = p - np.asarray(c, dtype=np.float64)
    return Rotation.from_euler(axis, deg, degrees=True).apply(q, inverse=True)


def _rot_x(p: np.ndarray, c, deg: float) -> np.ndarray:
    """Points ``p`` expressed in a frame rotated by ``deg`` about +x through ``c``."""
    return _rotated_frame(p, c, "x", deg)


def _rot_y(p: np.ndarray, c, deg: float) -> np.ndarray:
    """Points ``p`` expressed in a frame rotated by ``deg`` about +y through ``c``."""
    return _rotated_frame(p, c, "y", deg)


# ---------------------------------------------------------------------------------------------
# The head as an implicit function (all features on x >= 0, evaluated at |x|).
# ---------------------------------------------------------------------------------------------

NECK_CENTER_Z = -14.0  # at y = -60; the neck leans back going down
NECK_LEAN = 0.08  # mm of backward shift per mm of descent below y = -60
NECK_RADII = (54.0, 57.0)  # x, z semi-axes, mm
NECK_BOTTOM_Y = -205.0
EAR_CENTER = (74.0, 4.0, -4.0)


def _superquadric(p: np.ndarray, c, r, m: float, n: float, b_low: float | None = None):
    """First-order SDF of (|x/a|^m + |z/c|^m)^(n/m) + |y/b|^n = 1, with r = (a, b, c).

    ``b_low`` (optional) is the vertical semi-axis below the centre (C1 at the equator).
    """
    r = np.asarray(r, dtype=np.float64)
    rel = p - np.asarray(c, dtype=np.float64)
    ry = np.full(len(p), r[1]) if b_low is None else np.where(rel[:, 1] > 0, r[1], b_low)
    q = np.abs(rel / np.stack([np.full(len(p), r[0]), ry, np.full(len(p), r[2])], 1)) + 1e-12
    h = (q[:, 0] ** m + q[:, 2] ** m) ** (1.0 / m)
    s = (h**n + q[:, 1] ** n) ** (1.0 / n)
    ds_dh = (h / s) ** (n - 1.0)
    grad = np.stack(
        [
            ds_dh * (q[:, 0] / h) ** (m - 1.0) / r[0],
            (q[:, 1] / s) ** (n - 1.0) / ry,
            ds_dh * (q[:, 2] / h) ** (m - 1.0) / r[2],
        ],
        1,
    )
    return (s - 1.0) / np.maximum(np.linalg.norm(grad, axis=1), 1e-9)


def _cranium(p: np.ndarray) -> np.ndarray:
    # Braincase: boxy-round superquadric, narrower toward the forehead, rounder underneath.
    z = p[:, 2]
    taper = 1.0 - 0.17 * np.clip((z + 10.0) / 100.0, 0.0, 1.0) ** 2
    q = p.copy()
    q[:, 0] = q[:, 0] / taper
    return _superquadric(q, (0.0, 38.0, -2.0), (75.0, 90.0, 97.0), 2.2, 2.35, b_low=80.0)


def _jaw(p: np.ndarray) -> np.ndarray:
    # Lower face: a vertical elliptic cylinder cut by the sloping lower border of the mandible.
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    rx = 53.0 + 0.12 * (y + 60.0)
    rz = 70.0
    tube = _ellipse(x, z - 20.0, rx, rz)
    zf = np.maximum(z - 78.0, 0.0)
    border = (-100.0 + 0.45 * (78.0 - z) + 0.5 * zf + 0.05 * zf**2 - y) / np.sqrt(1.0 + 0.45**2)
    jaw = _smax(tube, border, 14.0)
    return _smax(jaw, y + 10.0, 20.0)


def _face(p: np.ndarray) -> np.ndarray:
    midface = _ellipsoid(p, (0.0, -25.0, 45.0), (50.0, 42.0, 52.0))
    cheek = _ellipsoid(p, (40.0, -2.0, 58.0), (26.0, 24.0, 26.0))
    zyg = _capsule(p, (50.0, 6.0, 62.0), (64.0, 4.0, 14.0), 9.0)
    chin = _ellipsoid(p, (0.0, -85.0, 80.0), (19.0, 14.0, 13.0))
    masseter = _ellipsoid(p, (47.0, -30.0, 28.0), (14.0, 32.0, 28.0))
    d = _smin(midface, cheek, 16.0)
    d = _smin(d, masseter, 14.0)
    d = _smin(d, zyg, 10.0)
    d = _smin(d, _jaw(p), 14.0)
    d = _smin(d, chin, 8.0)
    return d


def _brow(p: np.ndarray) -> np.ndarray:
    return _capsule(p, (0.0, 36.0, 89.0), (45.0, 32.5, 79.0), 9.0, 6.0)


def _eyes(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    socket = _ellipsoid(p, (31.0, 16.0, 94.0), (19.0, 13.0, 15.0))
    d = _smax(d, -socket, 6.0)
    eye = _ellipsoid(p, (31.0, 15.0, 71.5), (12.5, 12.5, 12.5))
    lid = _smax(_ellipsoid(p, (31.0, 15.5, 71.5), (13.7, 13.7, 13.7)), 19.0 - p[:, 1], 1.5)
    low = _smax(_ellipsoid(p, (31.0, 15.0, 71.5), (13.3, 13.3, 13.3)), p[:, 1] - 11.0, 1.5)
    d = _smin(d, eye, 3.0)
    d = _smin(d, low, 1.5)
    return _smin(d, lid, 1.5)


def _nose(p: np.ndarray) -> np.ndarray:
    bridge = _capsule(p, (0.0, 24.0, 92.0), (0.0, -14.0, 112.0), 5.5, 8.5)
    tip = _ellipsoid(p, (0.0, -16.0, 111.0), (10.0, 9.0, 9.0))
    ala = _ellipsoid(p, (11.5, -21.0, 100.0), (7.0, 6.5, 8.0))
    body = _capsule(p, (0.0, 22.0, 85.0), (0.0, -20.0, 96.0), 7.0, 12.0)
    nose = _smin(bridge, tip, 6.0)
    nose = _smin(nose, body, 4.0)
    nose = _smin(nose, ala, 5.0)
    # flatten the underside of the nose
    return _smax(nose, -(p[:, 1] + 29.0 - 0.25 * (p[:, 2] - 100.0)), 3.0)


def _slit(p: np.ndarray) -> np.ndarray:
    # The mouth line: a thin slab bounded by an ellipse in the x-z plane.
    ell = _ellipse(p[:, 0], p[:, 2] - 102.0, 23.0, 10.0)
    return np.maximum(ell, np.abs(p[:, 1] + 50.5) - 1.0)


def _mouth(d: np.ndarray, p: np.ndarray) -> np.ndarray:
    upper = _ellipsoid(p, (0.0, -44.5, 91.0), (21.0, 5.5, 8.0))
    lower = _ellipsoid(p, (0.0, -56.5, 89.0), (18.0, 6.0, 8.0))
    d = _smin(d, upper, 9.0)
    d = _smin(d, lower, 9.0)
    return _smax(d, -_slit(p), 1.5)


def _ear(p: np.ndarray) -> np.ndarray:
    # An ear is a thick tilted shell with a bowl (concha) on the outside and a lobe.
    q = _rot_y(p, EAR_CENTER, -22.0)  # back edge sticks out
    q = _rot_x(q, (0.0, 0.0, 0.0), -14.0)  # top tilts back
    shell = _ellipsoid(q, (0.0, 0.0, 0.0), (7.0, 31.0, 18.0))
    bowl = _ellipsoid(q, (7.5, 1.0, 0.5), (4.5, 23.0, 12.5))
    shell = _smax(shell, -bowl, 2.0)
    lobe = _ellipsoid(q, (-1.0, -24.0, 2.0), (5.0, 9.0, 9.0))
    shell = _smin(shell, lobe, 4.0)
    base = _ellipsoid(p, (64.0, 2.0, -2.0), (8.0, 24.0, 14.0))
    return _smin(shell, base, 5.0)


def _neck(p: np.ndarray) -> np.ndarray:
    y = p[:, 1]
    zc = NECK_CENTER_Z + NECK_LEAN * np.minimum(y + 60.0, 0.0)
    tube = _ellipse(p[:, 0], p[:, 2] - zc, *NECK_RADII)
    tube = _smax(tube, y + 30.0, 20.0)
    return _smax(tube, NECK_BOTTOM_Y - y, 8.0)


# Boxes (lo, hi) on (|x|, y, z), mm, outside which a feature cannot change the field near
# the surface (its support, inflated by its blend width and ~12 mm). Evaluating each feature
# only inside its box makes the implicit ~3x faster; tests check that inflating the boxes by
# _GROW mm leaves the field unchanged within 3 mm of the surface.
_GROW = 0.0
_BOX_FACE = ((0.0, -140.0, -80.0), (105.0, 70.0, 130.0))
_BOX_BROW = ((0.0, -2.0, 40.0), (80.0, 72.0, 125.0))
_BOX_EYES = ((0.0, -18.0, 39.0), (70.0, 50.0, 130.0))
_BOX_NOSE = ((0.0, -54.0, 55.0), (40.0, 48.0, 140.0))
_BOX_MOUTH = ((0.0, -85.0, 65.0), (45.0, -20.0, 130.0))
_BOX_EAR = ((45.0, -52.0, -45.0), (105.0, 55.0, 40.0))
_BOX_NECK = ((0.0, -240.0, -115.0), (95.0, 20.0, 85.0))


def _local(d: np.ndarray, p: np.ndarray, box, op) -> np.ndarray:
    """Apply ``op(d_sub, p_sub) -> d_sub`` only to the points inside ``box``."""
    lo, hi = np.asarray(box[0]) - _GROW, np.asarray(box[1]) + _GROW
    idx = np.flatnonzero(np.all((p >= lo) & (p <= hi), axis=1))
    if idx.size:
        d[idx] = op(d[idx], p[idx])
    return d


def head_implicit(points: np.ndarray) -> np.ndarray:
    """Implicit function of the standard head (the surface that is meshed).

    Parameters
    ----------
    points : (N, 3) float, mm, frame H.

    Returns
    -------
    (N,) float64, mm: an approximate signed distance (negative inside), exact as a field
    within about 12 mm of the surface; farther away only its sign is meaningful. Exactly
    symmetric: f(x, y, z) == f(-x, y, z).
    """
    p = np.array(points, dtype=np.float64, copy=True).reshape(-1, 3)
    p[:, 0] = np.abs(p[:, 0])
    d = _cranium(p)
    d = _local(d, p, _BOX_FACE, lambda d, q: _smin(d, _face(q), 16.0))
    d = _local(d, p, _BOX_BROW, lambda d, q: _smin(d, _brow(q), 14.0))
    d = _local(d, p, _BOX_EYES, _eyes)
    d = _local(d, p, _BOX_NOSE, lambda d, q: _smin(d, _nose(q), 6.0))
    d = _local(d, p, _BOX_MOUTH, _mouth)
    d = _local(d, p, _BOX_EAR, lambda d, q: _smin(d, _ear(q), 4.0))
    d = _local(d, p, _BOX_NECK, lambda d, q: _smin(d, _neck(q), 24.0))
    return d


def _implicit_gradient(points: np.ndarray, eps: float = 0.05) -> np.ndarray:
    """Central-difference gradient of :func:`head_implicit`, (N, 3) float64."""
    n = len(points)
    offsets = np.repeat(np.eye(3) * eps, 2, axis=0) * np.array([1.0, -1.0] * 3)[:, None]
    probe = (points[None, :, :] + offsets[:, None, :]).reshape(-1, 3)
    f = head_implicit(probe).reshape(6, n)
    return np.stack([f[0] - f[1], f[2] - f[3], f[4] - f[5]], axis=1) / (2.0 * eps)


# ---------------------------------------------------------------------------------------------
# Meshing: half grid -> marching cubes -> decimation -> mirror across the seam -> relax.
# ---------------------------------------------------------------------------------------------

_GRID_LO = np.array([0.0, -214.0, -110.0])  # half-grid box (x >= 0), mm
_GRID_HI = np.array([98.0, 136.0, 134.0])
_TARGET_FACES = 24_000  # whole-head face budget after decimation


def _half_grid(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample the implicit on nodes x = i h (i >= 0, so x = 0 is a node plane), coarse-to-fine.

    Returns (values (nx, ny, nz) float32, origin (3,) float64).
    """
    n = np.ceil((_GRID_HI - _GRID_LO) / h).astype(int) + 1
    origin = _GRID_LO.copy()
    step = 4  # a coarse pass on every 4th node finds where the surface can be
    nc = (n - 1) // step + 2
    axes_c = [origin[i] + np.arange(nc[i]) * h * step for i in range(3)]
    pc = np.stack(np.meshgrid(*axes_c, indexing="ij"), axis=-1).reshape(-1, 3)
    coarse = head_implicit(pc).reshape(tuple(nc))
    fine_idx = [np.arange(n[i]) / step for i in range(3)]
    gi = np.meshgrid(*fine_idx, indexing="ij")
    approx = ndimage.map_coordinates(coarse, gi, order=1, mode="nearest")
    values = np.where(approx > 0, 1e3, -1e3).astype(np.float64)
    near = np.abs(approx) < 3.0 * step * h  # the sign elsewhere is the coarse one
    idx = np.stack(np.nonzero(near), axis=1)
    values[near] = head_implicit(origin + idx * h)
    values[np.abs(values) < 1e-7] = 1e-7  # keep iso-vertices off the grid nodes
    return values.astype(np.float32), origin


def _marching_cubes(values: np.ndarray, origin: np.ndarray, h: float):
    """Zero iso-surface of a node grid, (V, 3) float64 and (F, 3) int64 triangles."""
    import pyvista as pv

    img = pv.ImageData(dimensions=values.shape, spacing=(h, h, h), origin=tuple(origin))
    img.point_data["f"] = values.ravel(order="F")
    surf = img.contour([0.0], scalars="f", method="flying_edges")
    surf = surf.triangulate()
    faces = surf.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
    return np.asarray(surf.points, dtype=np.float64), faces


def _largest_component(verts: np.ndarray, faces: np.ndarray):
    """Keep the largest face-connected component and drop unused vertices."""
    nv = len(verts)
    rows = np.repeat(np.arange(len(faces)), 3)
    inc = sparse.csr_matrix((np.ones(rows.size), (rows, faces.ravel())), shape=(len(faces), nv))
    adj = inc.T @ inc
    ncomp, label = connected_components(adj, directed=False)
    if ncomp > 1:
        face_label = label[faces[:, 0]]
        keep = np.bincount(face_label, minlength=ncomp).argmax()
        faces = faces[face_label == keep]
    return _compact(verts, faces)


def _compact(verts: np.ndarray, faces: np.ndarray):
    used = np.unique(faces)
    remap = np.full(len(verts), -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return verts[used], remap[faces]


def _decimate(verts: np.ndarray, faces: np.ndarray, target: int):
    """Topology-preserving decimation that keeps every boundary (seam) vertex in place."""
    if len(faces) <= target:
        return verts, faces
    import pyvista as pv

    mesh = pv.PolyData(verts, np.hstack([np.full((len(faces), 1), 3), faces]).ravel())
    out = mesh.decimate_pro(
        1.0 - target / len(faces),
        feature_angle=30.0,
        splitting=False,
        preserve_topology=True,
        boundary_vertex_deletion=False,
    )
    f = out.faces.reshape(-1, 4)[:, 1:].astype(np.int64)
    return _compact(np.asarray(out.points, dtype=np.float64), f)


def _drop_seam_flaps(verts: np.ndarray, faces: np.ndarray, seam: np.ndarray):
    """Remove triangles lying in the symmetry plane (all three vertices on the seam).

    Mirroring such a triangle would give its own reverse, so the merged mesh would not be a
    manifold. They are flat flaps of zero volume and are simply removed (repeatedly).
    """
    for _ in range(10):
        flat = seam[faces].all(axis=1)
        if not flat.any():
            break
        faces = faces[~flat]
    return faces


def _mirror_merge(verts: np.ndarray, faces: np.ndarray, seam: np.ndarray):
    """Glue a half mesh (x >= 0, open along seam vertices at x = 0) to its mirror image.

    Returns (verts (V, 3), faces (F, 3), mirror_vertex (V,), mirror_face (F,)); the faces of
    the mirror half are faces[n_half:] with reversed winding.
    """
    n = len(verts)
    off = np.flatnonzero(~seam)
    m_of = np.arange(n)
    m_of[off] = n + np.arange(off.size)
    mv = verts[off] * np.array([-1.0, 1.0, 1.0])
    all_v = np.vstack([verts, mv])
    mfaces = m_of[faces][:, ::-1]
    all_f = np.vstack([faces, mfaces])
    mirror = np.concatenate([m_of, off])
    nf = len(faces)
    mirror_face = np.concatenate([np.arange(nf) + nf, np.arange(nf)])
    return all_v, all_f, mirror, mirror_face


def _edges(faces: np.ndarray) -> np.ndarray:
    """Undirected edges (E, 2) of a triangle mesh, each listed once, sorted rows."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    return np.unique(e, axis=0)


def _laplacian(verts: np.ndarray, faces: np.ndarray) -> sparse.csr_matrix:
    """Uniform averaging operator: (A @ v)[i] = mean of the neighbours of vertex i."""
    e = _edges(faces)
    n = len(verts)
    a = sparse.coo_matrix(
        (np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(n, n)
    ).tocsr()
    deg = np.asarray(a.sum(axis=1)).ravel()
    return sparse.diags(1.0 / np.maximum(deg, 1.0)) @ a


def _face_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted face normals (F, 3) (length = 2 x area)."""
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    return np.cross(v1 - v0, v2 - v0)


def _vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    fn = _face_normals(verts, faces)
    vn = np.zeros_like(verts)
    for k in range(3):
        np.add.at(vn, faces[:, k], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)


def _symmetrise(verts: np.ndarray, mirror: np.ndarray, odd_x: bool = True) -> np.ndarray:
    """Exact mirror symmetry: v[mirror[i]] == M v[i] bit for bit (M = diag(-1, 1, 1))."""
    out = 0.5 * (verts + verts[mirror])
    if odd_x:
        out[:, 0] = 0.5 * (verts[:, 0] - verts[mirror, 0])
    return out


def _project_to_surface(verts: np.ndarray, steps: int = 2, max_step: float = 1.5) -> np.ndarray:
    """Newton steps toward the zero set of the implicit along its gradient."""
    v = verts.copy()
    for _ in range(steps):
        f = head_implicit(v)
        g = _implicit_gradient(v)
        g2 = np.maximum(np.einsum("ij,ij->i", g, g), 1e-6)
        delta = (f / g2)[:, None] * g
        norm = np.linalg.norm(delta, axis=1, keepdims=True)
        v -= delta * np.minimum(1.0, max_step / np.maximum(norm, 1e-12))
    return v


def _folded_faces(verts: np.ndarray, faces: np.ndarray, orient: float) -> np.ndarray:
    """Faces whose normal disagrees with the implicit's gradient (local folds), (F,) bool."""
    fn = _face_normals(verts, faces)
    g = _implicit_gradient(verts[faces].mean(axis=1))
    cos = orient * np.einsum("ij,ij->i", fn, g)
    return cos <= 0.05 * np.linalg.norm(fn, axis=1) * np.linalg.norm(g, axis=1)


def _relax(verts, faces, mirror, iterations: int = 4, lam: float = 0.5):
    """Tangential Laplacian relaxation + projection back onto the implicit surface.

    Vertices of faces that end up folded (normal against the implicit's gradient) go back
    to their input positions, so relaxation never creates a fold.
    """
    orient = np.sign(_signed_volume(verts, faces))
    avg = _laplacian(verts, faces)
    v = verts
    for _ in range(iterations):
        n = _vertex_normals(v, faces)
        lap = avg @ v - v
        lap -= np.einsum("ij,ij->i", lap, n)[:, None] * n
        v = _project_to_surface(v + lam * lap, steps=1)
        v = _symmetrise(v, mirror)
    v = _symmetrise(_project_to_surface(v, steps=2), mirror)
    already = _folded_faces(verts, faces, orient)
    for _ in range(8):
        bad = _folded_faces(v, faces, orient) & ~already
        if not bad.any():
            break
        idx = np.unique(faces[bad])
        idx = np.union1d(idx, mirror[idx])
        v[idx] = verts[idx]
    return v


def _signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    v0, v1, v2 = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    return float(np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0)


def _is_closed_manifold(faces: np.ndarray) -> bool:
    """Every edge is shared by exactly two faces, with opposite directions."""
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    return bool(np.all(counts == 2)) and len(np.unique(directed, axis=0)) == len(directed)


def _symmetric_mesh(h: float):
    """Marching cubes on the half grid, decimation, mirror: a closed symmetric manifold."""
    values, origin = _half_grid(h)
    v0, f0 = _largest_component(*_marching_cubes(values, origin, h))
    for target in (_TARGET_FACES // 2, _TARGET_FACES * 3 // 5, _TARGET_FACES, None):
        v, f = (v0, f0) if target is None else _decimate(v0, f0, target)
        f = _drop_seam_flaps(v, f, v[:, 0] == 0.0)
        v, f = _compact(v, f)
        merged = _mirror_merge(v, f, v[:, 0] == 0.0)
        if _is_closed_manifold(merged[1]):
            return merged
    raise RuntimeError(f"head.py: no closed manifold head mesh at resolution {h} mm")


def _build_mesh(h: float):
    """Closed, symmetric, hairline-cut head mesh.

    Returns (verts (V, 3) float64, faces (F, 3) int64, mirror_vertex (V,), mirror_face (F,),
    scalp (F,) bool).
    """
    v, f, mirror, mirror_face = _symmetric_mesh(h)
    v = _relax(v, f, mirror)
    # Cut the relaxed half along the hairline, then glue the halves again.
    n_half = int(np.max(f[: len(f) // 2])) + 1
    v, f = v[:n_half], f[: len(f) // 2]
    v, f, scalp = _cut_along_zero(v, f, scalp_field)
    seam = v[:, 0] == 0.0
    v, f, mirror, mirror_face = _mirror_merge(v, f, seam)
    scalp = np.concatenate([scalp, scalp])
    if _signed_volume(v, f) < 0:
        f = f[:, ::-1].copy()
    return v, f, mirror, mirror_face, scalp


# ---------------------------------------------------------------------------------------------
# Scalp region.
# ---------------------------------------------------------------------------------------------

SCALP_CENTER = np.array([0.0, 40.0, -4.0])  # centre of the scalp coordinates (phi, psi)
SCALP_CENTER.flags.writeable = False

# Hairline: height (mm, frame H) above which hair grows, against |azimuth| (degrees) about
# the vertical axis through SCALP_CENTER. Front hairline ~65 mm above the brows, a slight
# temple recession, the temple edge coming down to a sideburn in front of the ear, around
# the ear (see _ear_field), and the nape hairline just above the neck.
_HAIRLINE_DEG = np.array(
    [0, 12, 24, 30, 35, 39, 43, 47, 51, 54, 57, 60, 75, 90, 115, 140, 160, 180], dtype=float
)
_HAIRLINE_Y = np.array(
    [98, 98.5, 100, 102, 101, 94, 80, 62, 44, 30, 12, 3, 0, -8, -24, -38, -45, -47], dtype=float
)
_HAIRLINE_EPS = 0.05  # mm: vertices closer than this to the hairline are put on it


def scalp_coordinates(points: np.ndarray) -> np.ndarray:
    """Scalp coordinates (phi, psi) of points, radians.

    phi is the azimuth about the vertical line x = 0, z = SCALP_CENTER[2]:
    phi = atan2(x, z - c_z) in (-pi, pi], 0 toward the face (+z), +pi/2 at the subject's left
    (+x), +-pi at the nape (pi on the midline). psi is the elevation from the crown: the angle
    between +y and p - SCALP_CENTER, 0 at the top of the head, pi/2 at the height of the centre.

    Parameters
    ----------
    points : (N, 3) float, mm, frame H.

    Returns
    -------
    (N, 2) float64: columns phi, psi.
    """
    q = np.asarray(points, dtype=np.float64).reshape(-1, 3) - SCALP_CENTER
    phi = np.arctan2(q[:, 0], q[:, 2])
    phi = np.where(phi <= -np.pi, np.pi, phi)
    r = np.maximum(np.linalg.norm(q, axis=1), 1e-12)
    psi = np.arccos(np.clip(q[:, 1] / r, -1.0, 1.0))
    return np.stack([phi, psi], axis=1)


def _hairline_y(abs_phi_deg: np.ndarray) -> np.ndarray:
    from scipy.interpolate import PchipInterpolator

    return PchipInterpolator(_HAIRLINE_DEG, _HAIRLINE_Y)(abs_phi_deg)


def _ear_field(p: np.ndarray) -> np.ndarray:
    """~mm, positive outside the hairless zone around the ear (side view ellipse)."""
    q = _rot_x(p * np.array([0.0, 1.0, 1.0]), (0.0, EAR_CENTER[1], EAR_CENTER[2]), -14.0)
    az = np.where(q[:, 2] > 0, 22.0, 25.0)  # closer in front (sideburn), wider behind
    ay = np.where(q[:, 1] > 0, 39.0, 36.0)
    r = np.sqrt((q[:, 2] / az) ** 2 + ((q[:, 1] + 1.0) / ay) ** 2)
    return np.where(np.abs(p[:, 0]) > 45.0, 25.0 * (r - 1.0), 1e3)


def scalp_field(points: np.ndarray) -> np.ndarray:
    """Signed hairline field, ~mm: positive where hair grows (above the hairline, off the ears).

    Parameters
    ----------
    points : (N, 3) float, mm, frame H (points on or near the head surface).

    Returns
    -------
    (N,) float64, exactly symmetric in x.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    phi = np.degrees(np.abs(scalp_coordinates(p)[:, 0]))
    return np.minimum(p[:, 1] - _hairline_y(phi), _ear_field(p))


def _cut_along_zero(verts: np.ndarray, faces: np.ndarray, field_fn, bisections: int = 12):
    """Split triangles along the zero line of a field sampled at the vertices.

    Each edge whose end values have opposite signs gets a new vertex at the field's zero on
    that edge (bisection). Returns (verts, faces, side) where every output face lies on one
    side: side (F,) bool is True where the field is positive. New vertices are shared by the
    two faces of each edge, so a watertight mesh stays watertight.
    """
    g = field_fn(verts)
    g = np.where(np.abs(g) < _HAIRLINE_EPS, 0.0, g)
    e = _edges(faces)
    cross = g[e[:, 0]] * g[e[:, 1]] < 0
    ce = e[cross]
    a, b = verts[ce[:, 0]], verts[ce[:, 1]]
    lo, hi = np.zeros(len(ce)), np.ones(len(ce))
    positive_at_a = g[ce[:, 0]] > 0
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        same = (field_fn(a + mid[:, None] * (b - a)) > 0) == positive_at_a
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    t = 0.5 * (lo + hi)
    new_v = a + t[:, None] * (b - a)
    nv = len(verts)
    key = ce[:, 0] * nv + ce[:, 1]  # sorted because _edges sorts by (a, b)

    def mid(a, b):
        k = np.minimum(a, b) * nv + np.maximum(a, b)
        return nv + np.searchsorted(key, k)

    s = np.sign(g[faces])
    # Rotate each face so that its special vertex comes first: the vertex whose sign differs
    # from both others (two crossings) or the zero vertex between opposite signs (one).
    lone = np.stack(
        [(s[:, k] != s[:, (k + 1) % 3]) & (s[:, k] != s[:, (k + 2) % 3]) for k in range(3)], 1
    )
    two = lone.any(axis=1) & (s != 0).all(axis=1)
    one = (s == 0).sum(axis=1) == 1
    one &= (s.max(axis=1) > 0) & (s.min(axis=1) < 0)
    special = np.where(two, lone.argmax(axis=1), np.where(one, (s == 0).argmax(axis=1), 0))
    rot = (special[:, None] + np.arange(3)) % 3
    fr = np.take_along_axis(faces, rot, axis=1)
    keep = faces[~(two | one)]
    a, b, c = fr[one].T
    m = mid(b, c)
    f_one = np.concatenate([np.stack([a, b, m], 1), np.stack([a, m, c], 1)])
    a, b, c = fr[two].T
    mab, mac = mid(a, b), mid(a, c)
    f_two = np.concatenate(
        [np.stack([a, mab, mac], 1), np.stack([mab, b, c], 1), np.stack([mab, c, mac], 1)]
    )
    out_f = np.concatenate([keep, f_one, f_two])
    out_v = np.vstack([verts, new_v])
    gv = np.concatenate([g, np.zeros(len(new_v))])
    side = gv[out_f].sum(axis=1) > 0
    return out_v, out_f, side


# ---------------------------------------------------------------------------------------------
# Landmarks (iBUG-300W 68-point order).
# ---------------------------------------------------------------------------------------------

LANDMARK_NAMES: tuple[str, ...] = (
    *(f"jaw_{i:02d}" for i in range(17)),
    *(f"right_brow_{i}" for i in range(5)),
    *(f"left_brow_{i}" for i in range(5)),
    "nose_bridge_0_nasion",
    "nose_bridge_1",
    "nose_bridge_2",
    "nose_bridge_3_tip",
    "nostril_right_outer",
    "nostril_right",
    "subnasale",
    "nostril_left",
    "nostril_left_outer",
    "right_eye_outer_corner",
    "right_eye_upper_outer",
    "right_eye_upper_inner",
    "right_eye_inner_corner",
    "right_eye_lower_inner",
    "right_eye_lower_outer",
    "left_eye_inner_corner",
    "left_eye_upper_inner",
    "left_eye_upper_outer",
    "left_eye_outer_corner",
    "left_eye_lower_outer",
    "left_eye_lower_inner",
    "mouth_right_corner",
    "upper_lip_right_outer",
    "upper_lip_right_inner",
    "upper_lip_top",
    "upper_lip_left_inner",
    "upper_lip_left_outer",
    "mouth_left_corner",
    "lower_lip_left_outer",
    "lower_lip_left_inner",
    "lower_lip_bottom",
    "lower_lip_right_inner",
    "lower_lip_right_outer",
    "inner_mouth_right_corner",
    "inner_upper_lip_right",
    "inner_upper_lip_centre",
    "inner_upper_lip_left",
    "inner_mouth_left_corner",
    "inner_lower_lip_left",
    "inner_lower_lip_centre",
    "inner_lower_lip_right",
)

_MIRROR_PAIRS = (
    [(i, 16 - i) for i in range(8)]
    + [(17, 26), (18, 25), (19, 24), (20, 23), (21, 22), (31, 35), (32, 34)]
    + [(36, 45), (37, 44), (38, 43), (39, 42), (40, 47), (41, 46)]
    + [(48, 54), (49, 53), (50, 52), (55, 59), (56, 58), (60, 64), (61, 63), (65, 67)]
)
LANDMARK_MIRROR = np.arange(68)
for _a, _b in _MIRROR_PAIRS:
    LANDMARK_MIRROR[_a], LANDMARK_MIRROR[_b] = _b, _a
LANDMARK_MIRROR.flags.writeable = False

# Frontal landmarks on the subject's right (x <= 0) and the midline: (index, x, y), found by a
# ray toward -z (what a frontal photograph sees). Each is the mean of an anatomical placement
# and of where dlib's 68-point predictor puts that landmark on frontal renders of this head
# (its shallow eyes read higher than they are): a compromise that keeps both real photos and
# renders within a few % of the face width.
_FRONTAL = np.array(
    [
        (17, -51.5, 32.1), (18, -42.5, 36.1), (19, -32.2, 36.9), (20, -22.1, 35.6),
        (21, -12.3, 32.2), (27, 0.0, 17.9), (28, 0.0, 6.5), (29, 0.0, -5.7),
        (30, 0.0, -18.4), (31, -12.7, -27.2), (32, -6.5, -29.6), (33, 0.0, -30.7),
        (36, -42.2, 18.6), (37, -34.2, 22.9), (38, -25.9, 22.8), (39, -18.4, 17.2),
        (40, -26.6, 15.0), (41, -34.7, 15.3), (48, -25.4, -50.1), (49, -16.2, -46.1),
        (50, -7.0, -44.1), (51, 0.0, -45.3), (57, 0.0, -61.1), (58, -7.8, -60.5),
        (59, -17.0, -57.5), (60, -21.6, -50.6), (61, -7.5, -49.6), (62, 0.0, -50.1),
        (66, 0.0, -52.3), (67, -7.6, -51.9),
    ]
)  # fmt: skip
# Jaw contour 0..8: rays in the plane z = z_k toward (0, -25, z_k) from the direction theta_k
# (degrees in the x-y plane, 180 = subject's right, 270 = straight down).
_JAW_THETA = np.array([150.0, 162.0, 175.0, 188.0, 202.0, 218.0, 236.0, 254.0, 270.0])
_JAW_Z = np.array([22.0, 24.0, 27.0, 31.0, 37.0, 47.0, 60.0, 72.0, 80.0])
_EYE_XY = (31.0, 15.0)


def ray_hits(
    verts: np.ndarray, faces: np.ndarray, origins: np.ndarray, dirs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """First intersection of rays with a triangle mesh (Moller-Trumbore, vectorised).

    Parameters
    ----------
    verts : (V, 3) float, mm.  faces : (F, 3) int.
    origins, dirs : (R, 3) float; dirs need not be unit.

    Returns
    -------
    points (R, 3) float64 (NaN where a ray misses) and face index (R,) int64 (-1 on a miss).
    """
    v0 = verts[faces[:, 0]].astype(np.float64)
    e1 = verts[faces[:, 1]] - v0
    e2 = verts[faces[:, 2]] - v0
    origins = np.asarray(origins, dtype=np.float64)
    dirs = np.asarray(dirs, dtype=np.float64)
    pts = np.full((len(origins), 3), np.nan)
    idx = np.full(len(origins), -1, dtype=np.int64)
    chunk = max(1, 2_000_000 // max(len(faces), 1))
    for s in range(0, len(origins), chunk):
        o, d = origins[s : s + chunk, None, :], dirs[s : s + chunk, None, :]
        pv_ = np.cross(d, e2[None])
        det = np.einsum("rfk,fk->rf", pv_, e1)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        tv = o - v0[None]
        u = np.einsum("rfk,rfk->rf", tv, pv_) * inv
        qv = np.cross(tv, e1[None])
        w = np.einsum("rfk,rfk->rf", np.broadcast_to(d, qv.shape), qv) * inv
        t = np.einsum("rfk,fk->rf", qv, e2) * inv
        hit = ok & (u >= -1e-9) & (w >= -1e-9) & (u + w <= 1.0 + 1e-9) & (t > 0)
        t = np.where(hit, t, np.inf)
        best = t.argmin(axis=1)
        tb = t[np.arange(len(best)), best]
        good = np.isfinite(tb)
        rows = np.arange(s, s + len(best))[good]
        pts[rows] = origins[rows] + tb[good, None] * dirs[rows]
        idx[rows] = best[good]
    return pts, idx


def _place_landmarks(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(68, 3) float64 landmarks on the surface, exactly mirror-paired (LANDMARK_MIRROR)."""
    k = np.arange(9)
    th = np.radians(_JAW_THETA)
    jaw_dir = np.stack([np.cos(th), np.sin(th), np.zeros(9)], axis=1)
    jaw_c = np.stack([np.zeros(9), np.full(9, -25.0), _JAW_Z], axis=1)
    ids = np.concatenate([k, _FRONTAL[:, 0].astype(int)])
    origins = np.vstack(
        [jaw_c + 300.0 * jaw_dir, np.c_[_FRONTAL[:, 1:], np.full(len(_FRONTAL), 300.0)]]
    )
    dirs = np.vstack([-jaw_dir, np.tile([0.0, 0.0, -1.0], (len(_FRONTAL), 1))])
    pts, hit = ray_hits(verts, faces, origins, dirs)
    if (hit < 0).any():
        raise ValueError(f"head.py: landmark rays missed the head: {ids[hit < 0].tolist()}")
    lm = np.zeros((68, 3))
    lm[ids] = pts
    mid = LANDMARK_MIRROR[ids] == ids
    lm[ids[mid], 0] = 0.0
    side = ids[~mid]
    lm[LANDMARK_MIRROR[side]] = lm[side] * np.array([-1.0, 1.0, 1.0])
    return lm


def _eye_centers(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Front of the eyeballs, (2, 3): [subject's right eye (x < 0), left eye (x > 0)]."""
    ex, ey = _EYE_XY
    pts, _ = ray_hits(verts, faces, np.array([[-ex, ey, 300.0]]), np.array([[0.0, 0.0, -1.0]]))
    return np.vstack([pts, pts * np.array([-1.0, 1.0, 1.0])])


# ---------------------------------------------------------------------------------------------
# The standard head.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StandardHead:
    """The standard head in frame H (mm), exactly symmetric about x = 0.

    Attributes
    ----------
    vertices : (V, 3) float32, mm.
    faces : (F, 3) int32, counter-clockwise seen from outside (outward normals).
    vertex_normals : (V, 3) float32, unit, outward.
    scalp_faces : (F,) bool, the faces where hair grows (above a natural hairline, off the
        face, ears and neck); its boundary follows :func:`scalp_field` = 0 exactly.
    landmarks : (68, 3) float32, mm, on the surface, iBUG-300W order (0-16 jaw contour from
        the subject's right to left, 17-26 brows, 27-35 nose, 36-47 eyes, 48-67 mouth);
        landmarks[LANDMARK_MIRROR] == landmarks mirrored (x -> -x).
    landmark_names : 68 names.
    mirror_vertex : (V,) int64 permutation, vertices[mirror_vertex[i]] == M vertices[i] with
        M = diag(-1, 1, 1) (an involution; seam vertices at x = 0 map to themselves).
    mirror_face : (F,) int64 permutation, face mirror_face[j] is the mirror image of face j.
    eye_centers : (2, 3) float32, mm, front of the eyeballs on the surface:
        [subject's right eye (x < 0), left eye (x > 0)].
    face_width_mm : distance between landmarks 0 and 16 (face contour at eye level).
    top_y : highest y of the head (vertex of the skull), mm.
    chin_y : y of the menton (landmark 8, bottom of the chin), mm.
    resolution_mm : marching-cubes grid spacing used to build the head.
    """

    vertices: np.ndarray
    faces: np.ndarray
    vertex_normals: np.ndarray
    scalp_faces: np.ndarray
    landmarks: np.ndarray
    landmark_names: tuple[str, ...]
    mirror_vertex: np.ndarray
    mirror_face: np.ndarray
    eye_centers: np.ndarray
    face_width_mm: float
    top_y: float
    chin_y: float
    resolution_mm: float = 2.0


def build_standard_head(resolution_mm: float = 2.0) -> StandardHead:
    """Build the standard head (deterministic; about 2-3 s at 2 mm).

    Parameters
    ----------
    resolution_mm : marching-cubes grid spacing, mm, in [0.75, 6]. The result is decimated
        to about 24k triangles when the grid gives more.

    Returns
    -------
    StandardHead (see its attributes).
    """
    h = float(resolution_mm)
    if not 0.75 <= h <= 6.0:
        raise ValueError(f"head.py: resolution_mm must be in [0.75, 6], got {resolution_mm}")
    v, f, mirror, mirror_face, scalp = _build_mesh(h)
    normals = _vertex_normals(v, f)
    normals = _symmetrise(normals, mirror)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    lm = _place_landmarks(v, f)
    eyes = _eye_centers(v, f)
    v32 = v.astype(np.float32)
    v32[mirror, 0] = -v32[:, 0]  # float32 rounding is sign-symmetric; keep it bit-exact
    return StandardHead(
        vertices=v32,
        faces=f.astype(np.int32),
        vertex_normals=normals.astype(np.float32),
        scalp_faces=scalp,
        landmarks=lm.astype(np.float32),
        landmark_names=LANDMARK_NAMES,
        mirror_vertex=mirror.astype(np.int64),
        mirror_face=mirror_face.astype(np.int64),
        eye_centers=eyes.astype(np.float32),
        face_width_mm=float(np.linalg.norm(lm[16] - lm[0])),
        top_y=float(v[:, 1].max()),
        chin_y=float(lm[8, 1]),
        resolution_mm=h,
    )


# ---------------------------------------------------------------------------------------------
# Signed distance fields.
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SDFGrid:
    """A signed distance field (positive outside) on a :class:`~hairgraph.hair.grid.Grid`,
    frame H, mm. A value holder: sampling goes through the grid's one trilinear sampler.

    Node (i, j, k) sits at origin + spacing * (i, j, k).

    Attributes
    ----------
    origin : (3,) float64, mm, position of node (0, 0, 0).
    spacing : float, mm.
    values : (Nx, Ny, Nz) float32, mm.
    """

    origin: np.ndarray
    spacing: float
    values: np.ndarray

    @cached_property
    def grid(self) -> Grid:
        """The grid of ``values``."""
        return Grid(origin=self.origin, spacing=self.spacing, dims=self.values.shape)

    @property
    def upper(self) -> np.ndarray:
        """(3,) float64, mm, position of the last node."""
        return self.grid.upper

    @cached_property
    def table(self) -> np.ndarray:
        """(Nx*Ny*Nz, 4) float32: value and np.gradient (x, y, z) at every node (16 B/node)."""
        v = self.values.astype(np.float32)
        grads = np.gradient(v, self.spacing) if min(v.shape) > 1 else [np.zeros_like(v)] * 3
        return np.stack([v, *grads], axis=-1).reshape(-1, 4).astype(np.float32)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Trilinear signed distance at points, (N,) float64 mm: ``sample``'s distance without
        the gradient table (a quarter of the memory traffic; e.g. inside/outside tests).

        Parameters
        ----------
        points : (N, 3) float, mm.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = np.clip(p, self.origin, self.upper)
        u = self.grid.world_to_index(q)
        flat = self.values.astype(np.float32, copy=False).reshape(-1, 1)
        d = trilinear_index(flat, self.grid.dims, u)[:, 0].astype(np.float64)
        out_dist = np.linalg.norm(p - q, axis=1)
        outside = out_dist > 0
        d[outside] = np.maximum(d[outside], 0.0) + out_dist[outside]
        return d

    def sample(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Trilinear signed distance and unit gradient at points.

        The gradient is the trilinear interpolation of ``np.gradient(values)`` (:attr:`table`,
        built on first use). A point outside the grid gets d_box + dist_to_box (positive),
        d_box being the value at the nearest point of the grid box.

        Parameters
        ----------
        points : (N, 3) float, mm.

        Returns
        -------
        d : (N,) float64, mm.  grad : (N, 3) float64, unit.
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        q = np.clip(p, self.origin, self.upper)
        u = self.grid.world_to_index(q)
        vg = trilinear_index(self.table, self.grid.dims, u).astype(np.float64)
        d, grad = vg[:, 0], vg[:, 1:]
        out_vec = p - q
        out_dist = np.linalg.norm(out_vec, axis=1)
        outside = out_dist > 0
        if outside.any():
            unit_out = out_vec[outside] / out_dist[outside, None]
            gn = grad[outside]
            gn = gn / np.maximum(np.linalg.norm(gn, axis=1, keepdims=True), 1e-12)
            grad[outside] = unit_out + gn
            d[outside] = np.maximum(d[outside], 0.0) + out_dist[outside]
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        flat = norm[:, 0] < 1e-12
        grad = grad / np.maximum(norm, 1e-12)
        grad[flat] = (0.0, 1.0, 0.0)
        return d, grad


def _column_parity_inside(verts: np.ndarray, faces: np.ndarray, origin, h, shape) -> np.ndarray:
    """Inside mask (Nx, Ny, Nz) bool of a closed mesh by ray parity along +z at every (x, y).

    Each column counts the triangles it crosses below each node; a point on an edge or a
    vertex shared by several triangles is counted once (top-left rule after orienting every
    projected triangle counter-clockwise), so the parity is exact on a watertight mesh.
    """
    nx, ny, nz = shape
    tri = verts[faces].astype(np.float64)  # (F, 3, 3)
    a2 = tri[:, :, :2]
    area = (a2[:, 1, 0] - a2[:, 0, 0]) * (a2[:, 2, 1] - a2[:, 0, 1]) - (
        a2[:, 2, 0] - a2[:, 0, 0]
    ) * (a2[:, 1, 1] - a2[:, 0, 1])
    keep = area != 0
    tri, area = tri[keep], area[keep]
    cw = area < 0
    tri[cw] = tri[cw][:, [0, 2, 1]]
    lo = np.ceil((tri[:, :, :2].min(axis=1) - origin[:2]) / h).astype(np.int64)
    hi = np.floor((tri[:, :, :2].max(axis=1) - origin[:2]) / h).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, np.array([nx - 1, ny - 1]))
    cnt = np.maximum(hi - lo + 1, 0)
    ncell = cnt[:, 0] * cnt[:, 1]
    t_id = np.repeat(np.arange(len(tri)), ncell)
    start = np.cumsum(ncell) - ncell
    local = np.arange(t_id.size) - start[t_id]
    ci = lo[t_id, 0] + local // np.maximum(cnt[t_id, 1], 1)
    cj = lo[t_id, 1] + local % np.maximum(cnt[t_id, 1], 1)
    px = origin[0] + ci * h
    py = origin[1] + cj * h
    t = tri[t_id]
    inside = np.ones(t_id.size, dtype=bool)
    bary = np.zeros((t_id.size, 3))
    for k in range(3):
        p0, p1 = t[:, (k + 1) % 3, :2], t[:, (k + 2) % 3, :2]
        ex, ey = p1[:, 0] - p0[:, 0], p1[:, 1] - p0[:, 1]
        w = ex * (py - p0[:, 1]) - ey * (px - p0[:, 0])  # edge function, > 0 inside (CCW)
        top_left = (ey < 0) | ((ey == 0) & (ex < 0))
        inside &= (w > 0) | ((w == 0) & top_left)
        bary[:, k] = w
    bary /= np.maximum(bary.sum(axis=1, keepdims=True), 1e-300)
    z = np.einsum("nk,nk->n", bary, t[:, :, 2])
    ci, cj, z = ci[inside], cj[inside], z[inside]
    k0 = np.floor((z - origin[2]) / h).astype(np.int64) + 1  # first node strictly above
    ok = k0 < nz
    k0 = np.maximum(k0[ok], 0)
    toggles = np.bincount((ci[ok] * ny + cj[ok]) * nz + k0, minlength=nx * ny * nz)
    return (np.cumsum(toggles.reshape(nx, ny, nz), axis=2) & 1).astype(bool)


_BAND_VOXELS = 2.0  # exact point-to-triangle distances within this many voxels of the mesh


def _closest_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Euclidean distance from points p to triangles (a, b, c); all (N, 3), result (N,).

    Closest-point regions after Ericson, Real-Time Collision Detection, 5.1.5.
    """
    p, a, b, c = (np.ascontiguousarray(np.asarray(x, dtype=np.float64).T) for x in (p, a, b, c))

    def dot(u, v):
        return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]

    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    d1, d2 = dot(ab, ap), dot(ac, ap)
    d3, d4 = dot(ab, bp), dot(ac, bp)
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        den = va + vb + vc
        v = np.where(den != 0, vb / den, 0.0)
        w = np.where(den != 0, vc / den, 0.0)
        q = a + ab * v + ac * w
        e43, e56 = d4 - d3, d5 - d6
        regions = [
            ((va <= 0) & (e43 >= 0) & (e56 >= 0), b, c - b, e43 / (e43 + e56)),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a, ac, d2 / (d2 - d6)),
            ((d6 >= 0) & (d5 <= d6), c, None, None),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a, ab, d1 / (d1 - d3)),
            ((d3 >= 0) & (d4 <= d3), b, None, None),
            ((d1 <= 0) & (d2 <= 0), a, None, None),
        ]
        for m, origin, edge, t in regions:  # later regions take precedence (Ericson's order)
            if edge is None:
                q[:, m] = origin[:, m]
            else:
                q[:, m] = origin[:, m] + edge[:, m] * t[m]
    r = p - q
    return np.sqrt(dot(r, r))


def _mesh_distance(verts: np.ndarray, faces: np.ndarray, points: np.ndarray, k: int = 8):
    """Unsigned distance (N,) from points to a triangle mesh, exact up to candidate choice.

    Candidate triangles are those owning the k surface samples nearest to each point
    (samples: vertices' faces, centroids and ~1 per mm^2), then the exact point-triangle
    distance is taken over the candidates.
    """
    from scipy.spatial import cKDTree

    tri = verts[faces].astype(np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    extra = np.floor(area).astype(np.int64)
    fid = np.concatenate([np.arange(len(faces)), np.repeat(np.arange(len(faces)), extra)])
    rng = np.random.default_rng(0)
    r1, r2 = rng.random(fid.size), rng.random(fid.size)
    r1[: len(faces)], r2[: len(faces)] = 1.0 / 9.0, 0.5  # centroids first
    s1 = np.sqrt(r1)
    w = np.stack([1.0 - s1, s1 * (1.0 - r2), s1 * r2], axis=1)
    samples = np.einsum("nk,nkd->nd", w, tri[fid])
    samples = np.vstack([samples, tri.reshape(-1, 3)])
    fid = np.concatenate([fid, np.repeat(np.arange(len(faces)), 3)])
    _, nn = cKDTree(samples).query(points, k=k, workers=-1)
    cand = np.sort(fid[nn], axis=1)  # (N, k) candidate triangles, duplicates adjacent
    fresh = np.ones(cand.shape, dtype=bool)
    fresh[:, 1:] = cand[:, 1:] != cand[:, :-1]
    row, col = np.nonzero(fresh)
    c = cand[row, col]
    d = _closest_distance(points[row], tri[c, 0], tri[c, 1], tri[c, 2])
    out = np.full(len(points), np.inf)
    np.minimum.at(out, row, d)
    return out


def head_sdf_grid(head: StandardHead, spacing_mm: float = 1.0, pad_mm: float = 40.0) -> SDFGrid:
    """Signed distance grid of the head mesh (positive outside), symmetric about x = 0.

    Inside mask by exact ray parity, then sdf = edt(outside) - edt(inside) with a half-voxel
    shift so the zero level sits between voxels of opposite sign (accuracy ~ spacing / 2);
    within two voxels of the mesh the distance is the exact point-to-triangle distance.
    The x nodes are at +-spacing/2, +-3 spacing/2, ... so ``np.flip(values, 0)`` is the mirror.

    Parameters
    ----------
    head : StandardHead.  spacing_mm : grid spacing, mm.  pad_mm : margin around the mesh, mm.

    Returns
    -------
    SDFGrid.
    """
    h = float(spacing_mm)
    if h <= 0 or pad_mm < 0:
        raise ValueError("head.py: spacing_mm must be > 0 and pad_mm >= 0")
    v = np.asarray(head.vertices, dtype=np.float64)
    lo, hi = v.min(axis=0) - pad_mm, v.max(axis=0) + pad_mm
    half = max(abs(lo[0]), abs(hi[0]))
    nx = 2 * int(np.ceil(half / h + 0.5))
    nyz = (np.ceil((hi[1:] - lo[1:]) / h) + 1).astype(int)
    origin = np.array([-(nx - 1) * h / 2.0, lo[1], lo[2]])
    shape = (nx, int(nyz[0]), int(nyz[1]))
    inside = _column_parity_inside(v, head.faces, origin, h, shape)
    d_out = ndimage.distance_transform_edt(~inside, sampling=h)
    values = d_out - 0.5 * h
    del d_out
    # Inside distances only need the box of the inside voxels plus one voxel (exact).
    box = tuple(
        slice(max(int(np.min(ix)) - 1, 0), int(np.max(ix)) + 2) for ix in np.nonzero(inside)
    )
    sub = inside[box]
    vsub = values[box]
    vsub[sub] = (0.5 * h - ndimage.distance_transform_edt(sub, sampling=h))[sub]
    near = np.flatnonzero(np.abs(values.reshape(-1)) < _BAND_VOXELS * h)
    ijk = np.stack(np.unravel_index(near, shape), axis=1)
    dist = _mesh_distance(v, head.faces, origin + ijk * h)
    flat = values.reshape(-1)
    flat[near] = np.where(inside.reshape(-1)[near], -dist, dist)
    values = 0.5 * (values + values[::-1])  # exactly symmetric (the x nodes are symmetric)
    return SDFGrid(origin=origin, spacing=h, values=values.astype(np.float32))


# Body under the head (analytic): neck, shoulders, upper torso. Symmetric about x = 0.
# Adult proportions: shoulders (acromion) ~90 mm below the chin, biacromial breadth ~380 mm,
# chest ~300 mm wide and ~190 mm deep.
_BODY_NECK = ((0.0, -110.0, -19.0), (0.0, -230.0, -28.0), 52.0, 58.0)
_BODY_SHOULDER = ((30.0, -165.0, -34.0), (168.0, -200.0, -32.0), 44.0, 40.0)
_BODY_CHEST = ((0.0, -275.0, -30.0), (150.0, 92.0, 95.0))
_BODY_WAIST_Y = -700.0


def body_sdf(points: np.ndarray) -> np.ndarray:
    """Approximate signed distance (mm, positive outside) of the neck, shoulders and torso.

    A tapered capsule for the neck (continuing the head's neck downward), one capsule per
    shoulder and a torso (a rounded top over an elliptic cylinder down to y = -700 mm, so
    long hair falls down the back and over the chest), smoothly united. There are no arms.

    Parameters
    ----------
    points : (N, 3) float, mm, frame H.

    Returns
    -------
    (N,) float64.
    """
    p = np.array(points, dtype=np.float64, copy=True).reshape(-1, 3)
    p[:, 0] = np.abs(p[:, 0])
    a, b, ra, rb = _BODY_NECK
    d = _capsule(p, a, b, ra, rb)
    a, b, ra, rb = _BODY_SHOULDER
    d = _smin(d, _capsule(p, a, b, ra, rb), 40.0)
    c, r = _BODY_CHEST
    top = _ellipsoid(p, c, r)
    trunk = _smax(_ellipse(p[:, 0] - c[0], p[:, 2] - c[2], r[0], r[2]), p[:, 1] - c[1], 1.0)
    trunk = _smax(trunk, _BODY_WAIST_Y - p[:, 1], 10.0)
    torso = np.minimum(top, trunk)
    return _smin(d, torso, 40.0)
