"""Artifact types: how each kind of node output is written to and read from disk.

An artifact type has a ``name`` (the port type in node declarations), a file ``suffix`` and
``write``/``read`` functions. Types whose files are USD layers are ``composable``: a node's
``override:`` layer is composed over them when downstream nodes read them.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .atomic import atomic_write_text


@dataclass(frozen=True)
class ArtifactType:
    """How one kind of output lives on disk.

    ``write(value, path, provenance)`` writes ``value`` to ``path`` (a file with ``suffix``,
    or a folder when ``suffix`` is ""); ``read(path, overrides)`` loads it, composing the
    override layers (strongest first) when ``composable``. ``export(path, dest)`` places a
    cached artifact in a run's output folder (a copy by default).
    """

    name: str
    suffix: str
    write: Callable[[Any, Path, dict], None]
    read: Callable[[Path, list[Path]], Any]
    composable: bool = False
    doc: str = ""
    export: Callable[[Path, Path], None] | None = None


_TYPES: dict[str, ArtifactType] = {}


def register_artifact(kind: ArtifactType) -> None:
    """Add an artifact type (node plug-ins may add their own)."""
    _TYPES[kind.name] = kind


def artifact_type(name: str) -> ArtifactType:
    try:
        return _TYPES[name]
    except KeyError:
        raise KeyError(f"unknown artifact type {name!r} (known: {', '.join(_TYPES)})") from None


def artifact_types() -> dict[str, ArtifactType]:
    return dict(_TYPES)


def copy_export(src: Path, dest: Path) -> None:
    """Copy a file or folder into the output folder through a temporary name."""
    from .atomic import atomic_path

    if src.is_dir():
        tmp = dest.with_name(f".tmp-{dest.name}")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, tmp)
        shutil.rmtree(dest, ignore_errors=True)
        tmp.rename(dest)
        return
    with atomic_path(dest) as tmp:
        shutil.copyfile(src, tmp)


# Built-in types ---------------------------------------------------------------------------
def _write_strands(value, path: Path, provenance: dict) -> None:
    from .usd_io import write_strands

    write_strands(value, path, provenance=provenance)


def _read_strands(path: Path, overrides: list[Path]):
    from .usd_io import read_strands

    return read_strands(path, overrides=overrides)


def _write_json(value, path: Path, provenance: dict) -> None:
    atomic_write_text(path, json.dumps({"value": value, "hairgraph": provenance}, indent=1))


def _read_json(path: Path, overrides: list[Path]):
    return json.loads(path.read_text())["value"]


register_artifact(ArtifactType(
    "Strands", ".usdc", _write_strands, _read_strands, composable=True,
    doc="hair strands as a USD BasisCurves layer (DESIGN §6)"))
register_artifact(ArtifactType(
    "Json", ".json", _write_json, _read_json,
    doc="a small JSON value (reports, statistics)"))
