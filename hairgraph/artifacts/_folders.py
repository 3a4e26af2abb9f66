"""Folder artifacts (example sets, databases): built in place by their node, cached whole,
keyed on the content of exactly the files their manifest names."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

from ..atomic import atomic_write_text


def write_folder(value, path: Path, provenance: dict) -> None:
    """A folder value is built in place by its node; one built elsewhere is copied."""
    src = Path(value.folder if hasattr(value, "folder") else value.path)
    if src.resolve() != path.resolve():
        shutil.copytree(src, path)
    atomic_write_text(path / "provenance.json", json.dumps(provenance, indent=1, default=str))


def manifest_digest(path: Path, manifest: str, listed: Callable[[dict], list[str]]) -> str | None:
    """Digest of a built folder named by a path param: its manifest and every file the
    manifest names (what a reader opens), or None when ``path`` is not such a folder."""
    index = path / manifest
    if not index.is_file():
        return None
    from ..cache import digest_tree

    try:
        doc = json.loads(index.read_text())
    except ValueError:
        return None  # not ours: the generic digest covers it, the reader reports it
    files = [index] + [path / rel for rel in sorted(set(listed(doc)))]
    return digest_tree([f for f in files if f.is_file()], root=path)
