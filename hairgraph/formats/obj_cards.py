"""Wavefront OBJ hair-card meshes (and OBJ polylines) to strands.

Parses ``v`` (first 3 values), ``vt`` (first 2), ``f`` (``v``, ``v/vt``, ``v//vn``, ``v/vt/vn``,
negative = relative indices; polygons are fan-triangulated), ``g``/``o`` (groups by name) and
``l`` polylines; everything else is ignored. Faces become strands with
:func:`hairgraph.hair.cards.cards_to_strands`; polylines (stored vertex after vertex, as Blender
writes curves) are strands themselves.

The card conversion works in millimetres (1 mm strand spacing, 5 mm minimum fragment), but an
OBJ file carries no units, so they are guessed from the bounding-box diagonal D of the
vertices: D < 5 is metres, D < 150 centimetres, otherwise millimetres (``units_hint``
reports the guess). The strands are returned in the file's units, like every reader's.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hairgraph.formats import (
    HairFileError,
    chain_consecutive_edges,
    check_card_budget,
    make_strands,
    read_bytes,
)
from hairgraph.strands import Strands

_SEP = "\x01"  # a non-whitespace token marking the end of each row in a joined token list
_UNIT_GUESSES = ((5.0, "m", 1000.0), (150.0, "cm", 10.0), (np.inf, "mm", 1.0))


def read_obj_cards(
    path: str | os.PathLike, *, mm_per_unit: float | None = None, spacing_mm: float = 1.0
) -> Strands:
    """Read an OBJ hair-card mesh (and/or polylines) as strands, in file units.

    Parameters
    ----------
    mm_per_unit : millimetres per file unit; None guesses it from the extent.
    spacing_mm : strand spacing across each card, mm.

    Returns
    -------
    Strands (card strands first, then polylines); root = the end with larger y.
    Metadata adds ``groups`` (names), ``num_faces``, ``uvs_used`` and ``mm_per_unit``.
    """
    from hairgraph.hair.cards import cards_to_strands  # scipy: only when a file is read

    name = Path(path).name
    mesh = parse_obj(read_bytes(path).decode("utf-8", errors="replace"), name)
    vertices = mesh["vertices"]
    units, guessed = _guess_units(vertices)
    scale = guessed if mm_per_unit is None else float(mm_per_unit)
    parts_p, parts_c = [], []
    if mesh["faces"].shape[0]:
        check_card_budget(vertices * scale, mesh["faces"], spacing_mm, 1.0, name)
        pts, cnt = cards_to_strands(
            vertices * scale, mesh["faces"], mesh["uvs"], mesh["face_uvs"], mesh["groups"],
            spacing_mm=spacing_mm,
        )
        parts_p.append(pts / np.float32(scale))
        parts_c.append(cnt)
    if mesh["line_edges"].shape[0]:
        counts = chain_consecutive_edges(mesh["line_edges"], vertices.shape[0], name)
        on_line = np.repeat(counts >= 2, counts)
        parts_p.append(vertices[on_line])
        parts_c.append(counts[counts >= 2])
    if not parts_p:
        raise HairFileError(f"{name}: no faces and no polylines ('f' or 'l' lines)")
    return make_strands(
        path,
        "obj-cards",
        np.concatenate(parts_p),
        np.concatenate(parts_c),
        units_hint=units if mm_per_unit is None else "unknown",
        metadata={
            "groups": mesh["group_names"],
            "num_faces": int(mesh["faces"].shape[0]),
            "uvs_used": mesh["uvs"] is not None,
            "mm_per_unit": scale,
            "units_guessed": mm_per_unit is None,
        },
    )


def _guess_units(vertices: np.ndarray) -> tuple[str, float]:
    if vertices.shape[0] == 0:
        return "mm", 1.0
    diagonal = float(np.linalg.norm(vertices.max(axis=0) - vertices.min(axis=0)))
    return next((unit, scale) for limit, unit, scale in _UNIT_GUESSES if diagonal < limit)


# --------------------------------------------------------------------------- parsing


def parse_obj(text: str, name: str) -> dict:
    """The geometry of an OBJ file.

    Returns
    -------
    dict with ``vertices`` (V, 3) float64, ``uvs`` (T, 2) float64 or None, ``faces`` (F, 3)
    int64 (0-based, fan-triangulated), ``face_uvs`` (F, 3) int64 or None (when any face corner
    lacks a ``vt``), ``groups`` (F,) int64, ``group_names`` list[str] (index = group id,
    "" = faces before any g/o) and ``line_edges`` (E, 2) int64 polyline segments.
    """
    lines = np.array(text.replace("\t", " ").splitlines(), dtype=object)
    head, rest = _split_keyword(lines)
    vertices = _numbers(rest[head == "v"], 3, name, "v")
    tex = rest[head == "vt"]
    uvs = _numbers(tex, 2, name, "vt") if tex.size else None
    is_v, is_vt = np.cumsum(head == "v"), np.cumsum(head == "vt")
    face_rows = np.flatnonzero(head == "f")
    tokens, lengths = _ragged_tokens(rest[face_rows])
    if lengths.size and lengths.min() < 3:
        row = int(face_rows[np.argmax(lengths < 3)]) + 1
        raise HairFileError(f"{name}: line {row}: face with fewer than 3 vertices")
    owner_row = np.repeat(face_rows, lengths)
    vi, ti = _corner_indices(tokens, name, "f")
    vi = _absolute(vi, is_v[owner_row], vertices.shape[0], owner_row, name, "vertex")
    faces, tri_owner = _fan(vi, lengths)
    face_uvs = None
    if uvs is not None and ti.size and np.all(ti != 0):
        ti = _absolute(ti, is_vt[owner_row], uvs.shape[0], owner_row, name, "texture vertex")
        face_uvs = _fan(ti, lengths)[0]
    groups, group_names = _groups(head, rest, face_rows[tri_owner])
    line_rows = np.flatnonzero(head == "l")
    ltok, llen = _ragged_tokens(rest[line_rows])
    lowner = np.repeat(line_rows, llen)
    lv = _absolute(_corner_indices(ltok, name, "l")[0], is_v[lowner], vertices.shape[0],
                   lowner, name, "vertex")
    row_end = np.cumsum(llen) - 1
    not_last = np.ones(lv.size, dtype=bool)
    not_last[row_end[llen > 0]] = False
    line_edges = np.stack([lv[not_last], lv[np.flatnonzero(not_last) + 1]], axis=1)
    return {
        "vertices": vertices,
        "uvs": uvs if face_uvs is not None else None,
        "faces": faces,
        "face_uvs": face_uvs,
        "groups": groups,
        "group_names": group_names,
        "line_edges": line_edges.reshape(-1, 2),
    }


def _split_keyword(lines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(keyword, rest of line) arrays of object strings."""
    parts = np.char.partition(np.char.strip(lines.astype(str)), " ") if lines.size else None
    if parts is None:
        empty = np.zeros(0, dtype=object)
        return empty, empty
    head = np.char.strip(parts[:, 0]).astype(object)
    return head, parts[:, 2].astype(object)


def _ragged_tokens(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All whitespace-separated tokens of ``rows`` (str array) and the count per row."""
    if rows.size == 0:
        return np.zeros(0, dtype=str), np.zeros(0, dtype=np.int64)
    tokens = np.array((f" {_SEP} ".join(rows.tolist()) + f" {_SEP}").split())
    sep = tokens == _SEP
    ends = np.flatnonzero(sep)
    lengths = np.diff(np.concatenate([[-1], ends])) - 1
    return tokens[~sep], lengths


def _numbers(rows: np.ndarray, width: int, name: str, keyword: str) -> np.ndarray:
    """(len(rows), width) float64: the first ``width`` numbers of each row."""
    tokens, lengths = _ragged_tokens(rows)
    if lengths.size and lengths.min() < width:
        raise HairFileError(f"{name}: a '{keyword}' line has fewer than {width} values")
    first = np.cumsum(lengths) - lengths
    picked = tokens[(first[:, None] + np.arange(width)).reshape(-1)]
    try:
        values = picked.astype(np.float64).reshape(-1, width)
    except ValueError:
        raise HairFileError(f"{name}: a '{keyword}' line has a non-numeric value") from None
    if not np.isfinite(values).all():
        row = int(np.argmax(~np.isfinite(values).all(axis=1)))
        raise HairFileError(f"{name}: '{keyword}' number {row + 1} is NaN or infinite")
    return values


def _corner_indices(tokens: np.ndarray, name: str, keyword: str):
    """(vertex, texture) 1-based/negative indices of ``v[/vt[/vn]]`` tokens; 0 = absent."""
    if tokens.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    vpart, _, rest = np.char.partition(tokens, "/").T
    tpart = np.char.partition(rest, "/")[:, 0]
    tpart = np.where(tpart == "", "0", tpart)
    try:
        return vpart.astype(np.int64), tpart.astype(np.int64)
    except ValueError:
        raise HairFileError(f"{name}: an '{keyword}' line has a malformed vertex index") from None


def _absolute(idx, defined_before, total, owner_row, name, what) -> np.ndarray:
    """0-based indices from 1-based (or negative, relative to the lines above) OBJ indices."""
    out = np.where(idx < 0, defined_before + idx, idx - 1)
    bad = (idx == 0) | (out < 0) | (out >= total)
    if bad.any():
        k = int(np.argmax(bad))
        raise HairFileError(
            f"{name}: line {int(owner_row[k]) + 1} refers to {what} {int(idx[k])} but the "
            f"file has {total}"
        )
    return out


def _fan(corners: np.ndarray, lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Fan triangles (F', 3) of polygons with ``lengths`` corners, and each one's polygon."""
    ntri = np.maximum(lengths - 2, 0)
    owner = np.repeat(np.arange(lengths.size), ntri)
    start = (np.cumsum(lengths) - lengths)[owner]
    i = np.arange(owner.size) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
    tri = np.stack([corners[start], corners[start + i], corners[start + i + 1]], axis=1)
    return tri.reshape(-1, 3).astype(np.int64), owner


def _groups(head: np.ndarray, rest: np.ndarray, tri_rows: np.ndarray):
    """Per-triangle group id from the last ``g``/``o`` statement above it, and group names."""
    is_group = (head == "g") | (head == "o")
    statement = np.cumsum(is_group)  # 0 before any g/o
    labels = np.array([""] + [str(s).strip() for s in rest[is_group]], dtype=object)
    names, ids = np.unique(labels.astype(str), return_inverse=True)
    return ids[statement[tri_rows]].astype(np.int64), [str(n) for n in names]
