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
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from .memo import MemoStore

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


def expand_path(value: str, suffixes: tuple[str, ...] = ()) -> list[Path]:
    """The files a path param names, exactly as a node reads them: the file itself; a
    folder's files (top level); or a glob's matching files; sorted. ``suffixes`` (lower
    case, e.g. ``(".hair", ".usdc")``) keeps only files a node can read; empty keeps all."""
    p = Path(value)
    if p.is_file():
        return [p]
    if p.is_dir():
        found = [f for f in p.iterdir() if f.is_file()]
    else:
        found = [Path(f) for f in globlib.glob(value, recursive=True) if Path(f).is_file()]
    return sorted(f for f in found if not suffixes or f.suffix.lower() in suffixes)


def digest_path(value: str, kind: str, suffixes: tuple[str, ...] = ()) -> str:
    """Digest of what a path param names: exactly the files the node reads.

    A file or folder that a registered artifact type knows (a USD layer and every layer it
    composes, a built database and the files its manifest lists) is digested by that type's
    ``digest`` hook; anything else by content, file by file (see :func:`expand_path`).
    """
    from .artifacts import digest_user_path

    p = Path(value)
    if p.exists():
        known = digest_user_path(p)
        if known is not None:
            return known
    if p.is_file():
        return digest_file(p)  # the content alone: the same file elsewhere, the same key
    files = expand_path(value, suffixes)
    if not files:
        return sha256(canonical_json(["missing", kind, value]))
    root = p if p.is_dir() else None
    return sha256(canonical_json([[str(f.relative_to(root)) if root else f.name,
                                   digest_user_path(f) or digest_file(f)] for f in files]))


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


def node_key(type_name: str, version: int, params: dict, inputs: dict[str, str],
             data: str | None = None) -> str:
    """The cache key of one cook: type, version, key-ready params, input keys and the digest
    of the node's model/data files (None when it reads none)."""
    doc = {"type": type_name, "version": version, "params": params, "inputs": inputs}
    if data is not None:
        doc["data"] = data
    return sha256(canonical_json(doc))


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

    def memo_store(self) -> MemoStore:
        """The store of memoised pieces of long cooks, ``<root>/memo``."""
        from .memo import MemoStore

        return MemoStore(self.root / "memo", tmp=self.root / "tmp", locks=self.root / "locks")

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

    def commit_folder(self, tmp: Path, final: Path, manifest: dict) -> None:
        """Write ``manifest`` into ``tmp`` last, then rename ``tmp`` onto ``final``."""
        with open(tmp / ENTRY_FILE, "w") as f:
            json.dump(manifest, f, indent=1, default=str)
            f.flush()
            os.fsync(f.fileno())
        final.parent.mkdir(parents=True, exist_ok=True)
        if final.exists():
            trash = self.root / "tmp" / f"{final.name}.old.{uuid.uuid4().hex[:8]}"
            final.rename(trash)
            shutil.rmtree(trash, ignore_errors=True)
        tmp.rename(final)
        fsync_dir(final.parent)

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


def fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
