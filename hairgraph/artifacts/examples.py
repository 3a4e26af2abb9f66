"""The ``Examples`` artifact: a set of example hairstyles (a folder of strand layers and
``examples.json``). The value is :class:`hairgraph.examples.ExampleSet`."""

from __future__ import annotations

from pathlib import Path

from ..examples import INDEX, ExampleSet
from . import ArtifactType
from ._folders import manifest_digest, write_folder

__all__ = ["ARTIFACT", "ExampleSet"]


def _read(path: Path, overrides: list[Path]) -> ExampleSet:
    return ExampleSet.open(path)


def _digest(path: Path) -> str | None:
    return manifest_digest(path, INDEX, lambda doc: [e["file"] for e in doc.get("examples", [])
                                                     if isinstance(e, dict) and "file" in e])


ARTIFACT = ArtifactType(
    "Examples", 1, "", write_folder, _read, digest=_digest,
    doc="a set of example hairstyles: a folder of strand layers and examples.json")
