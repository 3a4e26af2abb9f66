"""The content-addressed cook cache.

A node's **key** is a pure function of its type and version, its resolved params (files named
by path params enter as content digests, never as paths or timestamps), and the keys of the
outputs it reads (which include the digests of upstream override layers). An **entry** is a
folder ``entries/<kk>/<key>/`` holding the node's output files and ``entry.json``. Entries are
cooked into ``tmp/`` and renamed into place, so an entry exists only complete; a lock file per
key lets concurrent cooks on one cache wait for each other instead of cooking twice.
"""

from __future__ import annotations

import contextlib
import fcntl
import glob as globlib
import hashlib
import json
import os
import shutil
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

CACHE_MODES = ("auto", "read", "write", "off")
ENTRY_FILE = "entry.json"


def canonical_json(value: Any) -> bytes:
    """Deterministic JSON bytes: sorted keys, no whitespace, so equal values hash equal."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True,
                      allow_nan=False).encode()


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


_DIGESTS: dict[tuple, str] = {}


def digest_file(path: str | os.PathLike) -> str:
    """SHA-256 of a file's content (memoised per process on path, size, mtime and inode)."""
    path = Path(path)
    st = path.stat()
    memo = (str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino)
    hit = _DIGESTS.get(memo)
    if hit is None:
        h = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
        hit = _DIGESTS[memo] = h.hexdigest()
    return hit


def digest_tree(paths: list[Path], root: Path | None = None) -> str:
    """One digest over several files: their names (relative to ``root``) and contents."""
    items = []
    for p in sorted(paths):
        name = str(p.relative_to(root)) if root else p.name
        items.append([name, digest_file(p)])
    return sha256(canonical_json(items))


def digest_path(value: str, kind: str) -> str:
    """Digest of what a path param names: a file, a folder's files, or a glob's matches.

    A hairgraph database or example-set folder is identified by its manifest, which records
    everything the folder holds, so a gigabyte of fields is not re-read on every cook.
    """
    p = Path(value)
    if p.is_file():
        return digest_file(p)
    for manifest in ("database.json", "examples.json"):
        if (p / manifest).is_file():  # a built hairgraph folder is named by its manifest
            return digest_file(p / manifest)
    if p.is_dir():
        files = [f for f in p.rglob("*") if f.is_file()]
        return digest_tree(files, p)
    if kind == "glob":
        return digest_tree([Path(f) for f in globlib.glob(value, recursive=True)
                            if Path(f).is_file()])
    return sha256(canonical_json(["missing", value]))


def digest_with_references(value: str) -> str:
    """Digest of a JSON file and of every existing file its top-level string values name."""
    path = Path(value)
    files = [path]
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        doc = {}
    if isinstance(doc, dict):
        for item in doc.values():
            if isinstance(item, str) and (path.parent / item).is_file():
                files.append(path.parent / item)
    return digest_tree(files, path.parent)


def node_key(type_name: str, version: int, params: dict, inputs: dict[str, str]) -> str:
    """The cache key of one cook: type, version, key-ready params and input keys."""
    return sha256(canonical_json({"type": type_name, "version": version, "params": params,
                                  "inputs": inputs}))


def output_key(key: str, output: str, override_digest: str | None) -> str:
    """The key a downstream node sees for ``output`` of a node with cook key ``key``.

    A node's override layer changes what downstream nodes read, so its digest is part of
    this key but not of the node's own cook key (the override is never written by the node).
    """
    return sha256(canonical_json([key, output, override_digest]))


class Cache:
    """Entries on disk under ``root``; see the module docstring for the layout."""

    def __init__(self, root: str | os.PathLike) -> None:
        self.root = Path(root)

    def entry_dir(self, key: str) -> Path:
        return self.root / "entries" / key[:2] / key

    def lookup(self, key: str) -> dict | None:
        """The manifest of a complete entry for ``key``, or None."""
        entry = self.entry_dir(key)
        try:
            manifest = json.loads((entry / ENTRY_FILE).read_text())
        except (FileNotFoundError, NotADirectoryError):
            return None
        except (OSError, ValueError):
            return None  # unreadable manifest: treat as a miss; a cook replaces it
        files = [o["file"] for o in manifest.get("outputs", {}).values()]
        files += manifest.get("extras", [])
        if not all((entry / f).exists() for f in files):
            return None
        return manifest

    @contextlib.contextmanager
    def lock(self, key: str) -> Iterator[None]:
        """Hold an exclusive lock on ``key`` (blocks while another process holds it).

        ``flock`` locks die with their process, so a killed cook never leaves a stale lock.
        """
        lock_dir = self.root / "locks"
        lock_dir.mkdir(parents=True, exist_ok=True)
        with open(lock_dir / f"{key}.lock", "a+") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)

    def begin(self, key: str) -> Path:
        """A fresh temporary folder to cook ``key`` into. Call with the key's lock held:
        leftovers of a killed cook of the same key are removed first."""
        tmp_root = self.root / "tmp"
        tmp_root.mkdir(parents=True, exist_ok=True)
        for stale in tmp_root.glob(f"{key}.*"):
            shutil.rmtree(stale, ignore_errors=True)
        tmp = tmp_root / f"{key}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        tmp.mkdir()
        return tmp

    def commit(self, key: str, tmp: Path, manifest: dict) -> Path:
        """Write the manifest last and rename ``tmp`` into place as the entry for ``key``."""
        final = self.entry_dir(key)
        self.commit_folder(tmp, final, manifest)
        return final

    def memo(self, parts: dict, build) -> Path:
        """A stored piece of a computation (see :attr:`hairgraph.node.Context.memo`)."""
        key = sha256(canonical_json(parts))
        final = self.root / "memo" / key[:2] / key
        if (final / ENTRY_FILE).exists():
            return final
        with self.lock(f"memo-{key}"):
            if (final / ENTRY_FILE).exists():
                return final
            tmp = self.begin(f"memo-{key}")
            try:
                build(tmp)
                self.commit_folder(tmp, final, {"memo": parts})
            except BaseException:
                self.discard(tmp)
                raise
        return final

    def commit_folder(self, tmp: Path, final: Path, manifest: dict) -> None:
        """Write ``manifest`` into ``tmp`` last, then rename ``tmp`` onto ``final``."""
        with open(tmp / ENTRY_FILE, "w") as f:
            json.dump(manifest, f, indent=1, default=str)
            f.flush()
            os.fsync(f.fileno())
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists() and "memo" in manifest:  # a memo piece is the same whoever built it
            shutil.rmtree(tmp, ignore_errors=True)
            return
        if final.exists():
            trash = self.root / "tmp" / f"{final.name}.old.{uuid.uuid4().hex[:8]}"
            final.rename(trash)
            shutil.rmtree(trash, ignore_errors=True)
        tmp.rename(final)
        _fsync_dir(final.parent)

    def discard(self, tmp: Path) -> None:
        shutil.rmtree(tmp, ignore_errors=True)

    def clean_stale_tmp(self, older_than_s: float = 24 * 3600) -> None:
        """Remove temporary cook folders older than ``older_than_s`` (from killed cooks)."""
        tmp_root = self.root / "tmp"
        if not tmp_root.is_dir():
            return
        now = time.time()
        for d in tmp_root.iterdir():
            with contextlib.suppress(OSError):
                if now - d.stat().st_mtime > older_than_s:
                    shutil.rmtree(d, ignore_errors=True)


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
