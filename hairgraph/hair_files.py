"""One entry point for reading any hair file: USD layers here, other formats via
:mod:`hairgraph.formats` (a registry of plain reader functions by extension)."""

from __future__ import annotations

from pathlib import Path

from .strands import Strands

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def read_hair_file(path: str | Path) -> Strands:
    """Read the strands of ``path`` (USD BasisCurves or a registered hair format)."""
    path = Path(path)
    if path.suffix.lower() in USD_SUFFIXES:
        from .usd_io import read_strands

        return read_strands(path)
    from .formats import read_hair

    return read_hair(path)
