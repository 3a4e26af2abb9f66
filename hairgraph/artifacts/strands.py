"""The ``Strands`` artifact: hair strands as a USD BasisCurves layer (DESIGN §6).

The value is :class:`hairgraph.strands.Strands`. The layer composes artist override layers
when read, and a user's USD file is keyed on every layer it composes (sublayers, references,
payloads), not only on itself.
"""

from __future__ import annotations

from pathlib import Path

from ..strands import Strands
from . import ArtifactType, ReviewPart

__all__ = ["ARTIFACT", "Strands"]

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def _write(value: Strands, path: Path, provenance: dict) -> None:
    from ..usd_io import write_strands

    write_strands(value, path, provenance=provenance)


def _read(path: Path, overrides: list[Path]) -> Strands:
    from ..usd_io import read_strands

    return read_strands(path, overrides=overrides)


def _digest(path: Path) -> str | None:
    """A USD file is keyed on itself and every file it composes."""
    if path.suffix.lower() not in USD_SUFFIXES or not path.is_file():
        return None
    from ..cache import digest_tree
    from ..usd_io import layer_dependencies

    files = layer_dependencies(path)
    return digest_tree(files, root=_common_root(files))


def _common_root(files: list[Path]) -> Path:
    import os

    return Path(os.path.commonpath([str(f.parent) for f in files]))


def _review(path: Path) -> ReviewPart:
    return ReviewPart("variant", path)


ARTIFACT = ArtifactType(
    "Strands", 1, ".usdc", _write, _read, composable=True, digest=_digest, review=_review,
    doc="hair strands as a USD BasisCurves layer (DESIGN §6)")
