"""The ``Json`` artifact: a small JSON value (reports, statistics)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import ArtifactType
from ._files import read_json_document, write_json_document


def _write(value: Any, path: Path, provenance: dict) -> None:
    write_json_document(path, {"value": value}, provenance)


def _read(path: Path, overrides: list[Path]) -> Any:
    return read_json_document(path)["value"]


ARTIFACT = ArtifactType("Json", 1, ".json", _write, _read,
                        doc="a small JSON value (reports, statistics)")
