"""The content-addressed cook cache.

A node's **key** is a pure function of its type and version, its resolved params (files named
by path params enter as content digests, never as paths or timestamps), and the keys of the
outputs it reads (which include the digests of upstream override layers). An **entry** is a
folder ``entries/<kk>/<key>/`` holding the node's output files and ``entry.json``. Entries are
cooked into ``tmp/`` and renamed into place, so an entry exists only complete; a lock file per
key lets concurrent cooks on one cache wait for each other instead of cooking twice.
``digests/`` remembers the content digests of the files keys are made of (photos, a database
folder named by path, ...), so a later run does not hash unchanged files again (see
:func:`digest_file` for when a file counts as unchanged, :class:`DigestStore` for the layout).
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

#: The digest store of the cook in progress (see :func:`using_digest_store`), or None.
_STORE: DigestStore | None = None

#: A file changed less than this long ago is hashed but not stored for later processes: a
#: second write within the file system's timestamp tick could leave its stat unchanged.
RACY_WINDOW_NS = 2_000_000_000


def digest_file(path: str | os.PathLike) -> str:
    """SHA-256 of a file's content, memoised on what ``stat`` says of it.

    The memo key is the file's resolved path, size, ``st_mtime_ns``, inode and
    ``st_ctime_ns``. A digest is remembered for the rest of the process and, while a cook
    has a :class:`DigestStore` in use (:func:`using_digest_store`; the cook engine uses
    ``<cache>/digests``), stored for later processes too, so an unchanged 1 GB database is
    hashed once, not on every run.

    Staleness rule (make's and git's): a file whose size, mtime, inode and ctime are all
    unchanged is taken to be unchanged and is not read again. Editing a file changes its
    mtime (and ctime), so it is hashed again; a rewrite that restores the size and the mtime
    (``touch -d``, ``cp -p``, ``rsync -t``) still changes the ctime, which no program can set
    back, as git checks with ``core.trustctime``. What is missed: content changed without the
    inode's times changing (a raw write to the block device, a file system with no ctime, or
    a clock set back), exactly what make and git miss too. A file whose mtime or ctime is
    less than :data:`RACY_WINDOW_NS` older than the hash is not stored (git's "racily clean"
    entries: a second write in the same timestamp tick would not show), and a file that
    changes while it is read is neither memoised nor stored.
    """
    path = Path(path)
    st = path.stat()
    memo = _memo_key(str(path.resolve()), st)
    hit = _DIGESTS.get(memo)
    if hit is not None:
        return hit
    store = _STORE
    hit = store.get(memo) if store is not None else None
    if hit is None:
        hit, stable = _hash_file(path, st)
        if not stable:
            return hit
        if store is not None and time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) \
                > RACY_WINDOW_NS:
            store.put(memo, hit)
    _DIGESTS[memo] = hit
    return hit


def _memo_key(resolved: str, st: os.stat_result) -> tuple:
    return (resolved, st.st_size, st.st_mtime_ns, st.st_ino, st.st_ctime_ns)


def _hash_file(path: Path, st: os.stat_result) -> tuple[str, bool]:
    """The SHA-256 of ``path`` and whether the file is the one ``st`` describes, unchanged
    from before the first byte was read until after the last."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        before = os.fstat(f.fileno())
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
        after = os.fstat(f.fileno())
    stable = _memo_key("", before) == _memo_key("", after) == _memo_key("", st)
    return h.hexdigest(), stable


class DigestStore:
    """File digests kept for later processes: ``<folder>/<kk>/<sha256 of the path>.json``.

    One small JSON entry per file path, holding the memo key of :func:`digest_file` (path,
    size, mtime_ns, inode, ctime_ns) and the SHA-256. An entry is written to a temporary name
    and renamed into place, so concurrent cooks (on one machine or sharing the cache over a
    network file system, where SQLite's locking is not to be trusted) never see half an
    entry; the last writer wins, and each entry is complete and self-describing. An entry
    is used only when its key equals the file's current one in every field; anything else
    (another version of the file, a truncated or corrupt entry left by a crash, a hand
    edit) is ignored, and the file is hashed again and its entry replaced. Entries are not
    fsynced: a crash can at worst leave an empty entry, which reads as a miss. A file
    changed since its entry was written has a new key, so it is simply hashed again.
    ``writable=False`` reads entries but never writes (cache mode ``read``).
    """

    VERSION = 1

    def __init__(self, folder: str | os.PathLike, writable: bool = True) -> None:
        self.folder = Path(folder)
        self.writable = writable

    def entry(self, resolved: str) -> Path:
        name = sha256(resolved.encode("utf-8", "surrogateescape"))
        return self.folder / name[:2] / f"{name}.json"

    def get(self, memo: tuple) -> str | None:
        """The stored digest for ``memo`` (a :func:`digest_file` key), or None."""
        try:
            doc = json.loads(self.entry(memo[0]).read_bytes())
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("version") != self.VERSION \
                or doc.get("key") != list(memo):
            return None
        digest = doc.get("sha256")
        if not isinstance(digest, str) or len(digest) != 64 \
                or digest.strip("0123456789abcdef"):
            return None
        return digest

    def put(self, memo: tuple, digest: str) -> None:
        """Store ``digest`` for ``memo``; a store that cannot be written is only slower."""
        if not self.writable:
            return
        from .atomic import atomic_path

        data = json.dumps({"version": self.VERSION, "key": list(memo), "sha256": digest})
        final = self.entry(memo[0])
        with contextlib.suppress(OSError), atomic_path(final) as tmp:
            tmp.write_text(data)


@contextlib.contextmanager
def using_digest_store(store: DigestStore | None) -> Iterator[None]:
    """Let :func:`digest_file` read and fill ``store`` inside the block (None: no store)."""
    global _STORE
    previous, _STORE = _STORE, store
    try:
        yield
    finally:
        _STORE = previous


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
        return sha256(canonical_json(["missing", kind, p.name]))  # not where it was looked for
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

    def digest_store(self, writable: bool = True) -> DigestStore:
        """The store of file digests, ``<root>/digests`` (see :class:`DigestStore`)."""
        return DigestStore(self.root / "digests", writable=writable)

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

    def touch(self, key: str) -> None:
        """Mark ``key``'s entry used now (its ``entry.json``'s mtime: what ``hairgraph cache
        prune`` goes by); a read-only cache is left as it is."""
        with contextlib.suppress(OSError):
            os.utime(self.entry_dir(key) / ENTRY_FILE)

    def lock_file(self, key: str) -> Path:
        """The file :meth:`lock` locks for ``key`` (``hairgraph cache prune`` tests it)."""
        return self.root / "locks" / f"{key}.lock"

    @contextlib.contextmanager
    def lock(self, key: str) -> Iterator[None]:
        """Hold an exclusive lock on ``key`` (blocks while another process holds it).

        ``flock`` locks die with their process, so a killed cook never leaves a stale lock.
        """
        path = self.lock_file(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "a+") as f:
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
