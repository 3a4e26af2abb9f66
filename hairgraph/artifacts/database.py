"""The ``Database`` artifact: a hairstyle database folder (``database.json`` manifest, head,
roots, one layer per example, fields, coarse copy). The value is
:class:`hairgraph.database.Database`; the review stage shows its head mesh."""

from __future__ import annotations

from pathlib import Path

from ..database import MANIFEST, Database
from . import ArtifactType, ReviewPart
from ._folders import manifest_digest, write_folder

__all__ = ["ARTIFACT", "Database"]


def _read(path: Path, overrides: list[Path]) -> Database:
    return Database(path)


def _listed(doc: dict) -> list[str]:
    files = [doc[k] for k in ("head", "roots", "coarse") if isinstance(doc.get(k), str)]
    for entry in doc.get("examples", []):
        if isinstance(entry, dict):
            files += [entry[k] for k in ("strands", "field", "field_coarse")
                      if isinstance(entry.get(k), str)]
    return files


def _digest(path: Path) -> str | None:
    return manifest_digest(path, MANIFEST, _listed)


def _review(path: Path) -> ReviewPart | None:
    head = path / Database(path).manifest["head"]
    return ReviewPart("head", head) if head.is_file() else None


ARTIFACT = ArtifactType(
    "Database", 1, "", write_folder, _read, digest=_digest, review=_review,
    doc="a hairstyle database folder (database.json manifest, head, roots, examples, fields)")
