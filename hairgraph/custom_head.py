"""A studio's own head in place of the standard head: mesh + scalp selection + landmarks.

A head description is a small JSON file::

    {"mesh": "head.obj",            # OBJ or USD mesh, frame H: mm, y up, facing +z,
                                    # origin between the ear canals, symmetric about x = 0
     "scalp": "scalp",              # USD face set name, or a JSON file of scalp face indices
     "landmarks": "landmarks.json", # 68 iBUG-300W points [[x, y, z], ...] in mm
     "scale": 1.0}                  # optional: mm per mesh unit

Paths are relative to the description. The head must be closed (its signed distance field is
built from it) and symmetric about x = 0 within a millimetre, because database mirroring maps
every root onto its mirror image.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from .errors import DataError

#: Largest mirror mismatch accepted for a custom head, mm.
SYMMETRY_TOLERANCE_MM = 1.0


class HeadError(DataError):
    """A head description, its mesh, scalp selection or landmarks is unusable."""


def description_files(path: str | Path) -> list[Path]:
    """The description and every file it names (for cache keys)."""
    path = Path(path)
    doc = _read_json(path)
    out = [path]
    for key in ("mesh", "scalp", "landmarks"):
        value = doc.get(key)
        if isinstance(value, str) and (path.parent / value).is_file():
            out.append(path.parent / value)
    return out


def read_head_description(path: str | Path):
    """A :class:`~hairgraph.hair.head.StandardHead` built from a head description file."""
    from .hair.head import LANDMARK_NAMES, StandardHead

    path = Path(path)
    doc = _read_json(path)
    for key in ("mesh", "scalp", "landmarks"):
        if key not in doc:
            raise HeadError(f"{path}: missing field '{key}'")
    scale = float(doc.get("scale", 1.0))
    vertices, faces, face_sets = _read_mesh(path.parent / doc["mesh"], path)
    vertices = vertices * scale
    _check_closed(faces, path.parent / doc["mesh"])
    scalp = _scalp_faces(doc["scalp"], path, faces.shape[0], face_sets)
    landmarks = _read_landmarks(path.parent / doc["landmarks"], path) * scale
    mirror_vertex = _mirror_permutation(vertices, path.parent / doc["mesh"], "vertices")
    centroids = vertices[faces].mean(axis=1)
    mirror_face = _mirror_permutation(centroids, path.parent / doc["mesh"], "faces")
    normals = _vertex_normals(vertices, faces)
    return StandardHead(
        vertices=vertices.astype(np.float32), faces=faces.astype(np.int32),
        vertex_normals=normals.astype(np.float32), scalp_faces=scalp,
        landmarks=landmarks.astype(np.float32), landmark_names=tuple(LANDMARK_NAMES),
        mirror_vertex=mirror_vertex, mirror_face=mirror_face,
        eye_centers=np.stack([landmarks[36:42].mean(0), landmarks[42:48].mean(0)]).astype(
            np.float32),
        face_width_mm=float(np.linalg.norm(landmarks[16] - landmarks[0])),
        top_y=float(vertices[:, 1].max()), chin_y=float(landmarks[8, 1]),
        resolution_mm=float(np.median(np.linalg.norm(
            vertices[faces[:, 0]] - vertices[faces[:, 1]], axis=1))),
    )


def _read_json(path: Path) -> dict:
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise HeadError(f"{path}: head description not found") from None
    except ValueError as exc:
        raise HeadError(f"{path}: not valid JSON: {exc}") from None
    if not isinstance(doc, dict):
        raise HeadError(f"{path}: a head description is a JSON object")
    return doc


def _read_mesh(mesh: Path, where: Path):
    if not mesh.is_file():
        raise HeadError(f"{where}: mesh file not found: {mesh}")
    if mesh.suffix.lower() == ".obj":
        from .formats.obj_cards import parse_obj

        data = parse_obj(mesh.read_text(errors="replace"), mesh.name)
        return np.asarray(data["vertices"], np.float64), np.asarray(data["faces"]), {}
    from .usd_io import read_mesh

    data = read_mesh(mesh)
    return (np.asarray(data["points"], np.float64), np.asarray(data["faces"]),
            data.get("face_sets", {}))


def _check_closed(faces: np.ndarray, mesh: Path) -> None:
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if np.any(counts != 2):
        raise HeadError(f"{mesh}: the head mesh is not closed ({int((counts != 2).sum())} "
                        "edges are not shared by exactly two faces)")


def _scalp_faces(value, where: Path, num_faces: int, face_sets: dict) -> np.ndarray:
    mask = np.zeros(num_faces, dtype=bool)
    candidate = where.parent / str(value)
    if candidate.is_file():
        index = np.asarray(_read_json_list(candidate), dtype=np.int64)
    elif value in face_sets:
        index = np.asarray(face_sets[value], dtype=np.int64)
    else:
        raise HeadError(f"{where}: scalp '{value}' is neither a file nor a face set of the "
                        f"mesh (face sets: {', '.join(face_sets) or 'none'})")
    if index.size == 0:
        raise HeadError(f"{where}: scalp '{value}' selects no faces: hair has nowhere to grow")
    if index.ndim != 1 or index.min() < 0 or index.max() >= num_faces:
        raise HeadError(f"{where}: scalp face indices must be a flat list in [0, {num_faces})")
    mask[index] = True
    return mask


def _read_json_list(path: Path):
    try:
        return json.loads(path.read_text())
    except ValueError as exc:
        raise HeadError(f"{path}: not valid JSON: {exc}") from None


def _read_landmarks(path: Path, where: Path) -> np.ndarray:
    if not path.is_file():
        raise HeadError(f"{where}: landmarks file not found: {path}")
    points = np.asarray(_read_json_list(path), dtype=np.float64)
    if points.shape != (68, 3) or not np.isfinite(points).all():
        raise HeadError(f"{path}: landmarks must be 68 finite [x, y, z] points (iBUG-300W "
                        f"order), got shape {points.shape}")
    return points


def _mirror_permutation(points: np.ndarray, mesh: Path, what: str) -> np.ndarray:
    mirrored = points * np.array([-1.0, 1.0, 1.0])
    dist, index = cKDTree(points).query(mirrored)
    if dist.max() > SYMMETRY_TOLERANCE_MM:
        raise HeadError(f"{mesh}: the head is not symmetric about x = 0 (its {what} miss "
                        f"their mirror images by up to {dist.max():.1f} mm; hairgraph needs "
                        f"<= {SYMMETRY_TOLERANCE_MM} mm to mirror the database)")
    return index.astype(np.int64)


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # area-weighted
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    return normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
