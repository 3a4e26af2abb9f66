"""The style catalogue's source files, for the nodes that grow catalogue styles."""

from pathlib import Path


def catalogue_files() -> list[Path]:
    """The files of :func:`hairgraph.examples.catalogue_source_files` (``hairgraph/hair/
    styles/*.py``, sorted), found without importing the catalogue: it imports scipy and
    numba, and a node's ``data_files`` are needed for every key, cooked or cached."""
    from importlib.util import find_spec

    spec = find_spec("hairgraph.hair.styles")
    assert spec is not None and spec.origin is not None
    return sorted(Path(spec.origin).parent.glob("*.py"))
