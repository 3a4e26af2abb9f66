"""The standard head, its roots and its signed distance field, built once and stored.

Building the head takes a couple of seconds, so nodes that need it (GenerateExamples,
BuildDatabase, HeadPose) share one stored copy through ``ctx.memo`` and worker processes
load it from the stored folder instead of rebuilding it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

#: Bump when the standard head or root construction changes (it is part of memo keys).
STANDARD_VERSION = 2
SDF_SPACING_MM = 2.0


def standard_geometry(ctx, root_count: int = 10000, root_seed: int = 0,
                      head: str | None = None) -> Path:
    """The folder holding head.npz, roots.npz and sdf.npz (built on first use).

    ``head`` is a custom head description (see :mod:`hairgraph.custom_head`), or None for
    hairgraph's standard head.
    """
    parts = {"piece": "standard-geometry", "version": STANDARD_VERSION,
             "roots": [root_count, root_seed], "sdf_mm": SDF_SPACING_MM}
    if head is not None:
        from .cache import digest_with_references

        parts["head"] = digest_with_references(head)
    return ctx.memo(parts, lambda folder: _build(folder, root_count, root_seed, head),
                    shared=True)


def _build(folder: Path, root_count: int, root_seed: int, head_file: str | None) -> None:
    from .hair.head import build_standard_head, head_sdf_grid
    from .hair.roots import scalp_roots

    if head_file is None:
        head = build_standard_head()
    else:
        from .custom_head import read_head_description

        head = read_head_description(head_file)
    roots = scalp_roots(head, count=root_count, seed=root_seed)
    sdf = head_sdf_grid(head, spacing_mm=SDF_SPACING_MM, pad_mm=40.0)
    _save_dataclass(folder / "head.npz", head)
    _save_dataclass(folder / "roots.npz", roots)
    np.savez(folder / "sdf.npz", origin=sdf.origin, spacing=sdf.spacing, values=sdf.values)


def load_standard(folder: str | Path):
    """``(head: StandardHead, roots: ScalpRoots, sdf: SDFGrid)`` from a stored folder."""
    from .hair.head import SDFGrid, StandardHead
    from .hair.roots import ScalpRoots

    folder = Path(folder)
    head = _load_dataclass(folder / "head.npz", StandardHead)
    roots = _load_dataclass(folder / "roots.npz", ScalpRoots)
    with np.load(folder / "sdf.npz") as s:
        sdf = SDFGrid(origin=s["origin"], spacing=float(s["spacing"]), values=s["values"])
    return head, roots, sdf


def _save_dataclass(path: Path, obj) -> None:
    """Arrays of a dataclass as npz entries, everything else as one JSON entry."""
    import json

    arrays, plain = {}, {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, np.ndarray):
            arrays[f.name] = value
        else:
            plain[f.name] = list(value) if isinstance(value, tuple) else value
    np.savez(path, _plain=np.array(json.dumps(plain, default=str)), **arrays)


def _load_dataclass(path: Path, cls):
    import json

    with np.load(path) as data:
        kwargs = {k: data[k] for k in data.files if k != "_plain"}
        plain = json.loads(str(data["_plain"]))
    names = {f.name for f in dataclasses.fields(cls)}
    for name in names & set(plain):
        value = plain[name]
        kwargs[name] = tuple(value) if isinstance(value, list) else value
    return cls(**{k: v for k, v in kwargs.items() if k in names})
