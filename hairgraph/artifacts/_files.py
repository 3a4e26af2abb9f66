"""Helpers shared by the built-in artifact modules: JSON documents with provenance."""

from __future__ import annotations

import json
from pathlib import Path

from ..atomic import atomic_write_text


def write_json_document(path: Path, doc: dict, provenance: dict) -> None:
    """Write ``doc`` plus ``{"hairgraph": provenance}`` as indented JSON, atomically."""
    atomic_write_text(path, json.dumps({**doc, "hairgraph": provenance}, indent=1,
                                       default=str))


def read_json_document(path: Path) -> dict:
    return json.loads(Path(path).read_text())
