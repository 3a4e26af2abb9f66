"""One store for memoised pieces of long cooks (``ctx.memo`` and ``ctx.memo_map``).

A piece is named by ``parts``, a JSON-able dict (always including the node type and version);
its key is ``sha256(canonical_json(parts))`` and it lives in ``<root>/<kk>/<key>/``. A piece is
built into a temporary folder under ``<tmp>`` and committed by one path: the completion
marker ``entry.json`` (holding ``parts``) is written and fsynced last, then the folder is
renamed into place. A piece exists only complete, so a killed cook keeps every piece that had
finished and rebuilds only the rest. With a cache the store lives in ``<cache>/memo``; without
one (cache modes ``read``/``off``, or a bare Context in a test) in the cook's own folder.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from .cache import ENTRY_FILE, canonical_json, fsync_dir, sha256


class MemoStore:
    """Pieces under ``root``; temporary build folders under ``tmp`` (same file system) and
    lock files under ``locks``."""

    def __init__(self, root: str | os.PathLike, tmp: str | os.PathLike | None = None,
                 locks: str | os.PathLike | None = None) -> None:
        self.root = Path(root)
        self.tmp = Path(tmp) if tmp is not None else self.root / ".tmp"
        self.locks = Path(locks) if locks is not None else self.root / ".locks"

    @staticmethod
    def key(parts: dict) -> str:
        return sha256(canonical_json(parts))

    def folder(self, parts: dict) -> Path:
        """Where the piece named by ``parts`` lives (whether or not it is built yet)."""
        key = self.key(parts)
        return self.root / key[:2] / key

    def is_complete(self, parts: dict) -> bool:
        return (self.folder(parts) / ENTRY_FILE).is_file()

    def scratch(self) -> Path:
        """A fresh temporary folder to build one piece into."""
        self.tmp.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix="memo-", dir=self.tmp))

    def commit(self, built: Path, parts: dict) -> Path:
        """Mark ``built`` complete (fsynced marker last) and rename it into place.

        A piece is the same whoever built it: if another cook committed it meanwhile, theirs
        is kept and ``built`` removed.
        """
        final = self.folder(parts)
        with open(built / ENTRY_FILE, "w") as f:
            json.dump({"memo": parts}, f, default=str)
            f.flush()
            os.fsync(f.fileno())
        final.parent.mkdir(parents=True, exist_ok=True)
        try:
            built.rename(final)
        except OSError:
            if not (final / ENTRY_FILE).is_file():
                raise
            shutil.rmtree(built, ignore_errors=True)
        fsync_dir(final.parent)
        return final

    def get(self, parts: dict, build: Callable[[Path], None]) -> Path:
        """The piece for ``parts``, built by ``build(folder)`` unless it is stored already."""
        final = self.folder(parts)
        if (final / ENTRY_FILE).is_file():
            with contextlib.suppress(OSError):  # used now (``hairgraph cache prune``)
                os.utime(final / ENTRY_FILE)
            return final
        with self._lock(self.key(parts)):
            if (final / ENTRY_FILE).is_file():  # built by another process meanwhile
                return final
            built = self.scratch()
            try:
                build(built)
                return self.commit(built, parts)
            except BaseException:
                shutil.rmtree(built, ignore_errors=True)
                raise

    def lock_file(self, key: str) -> Path:
        """The file the piece ``key``'s builder locks (``hairgraph cache prune`` tests it)."""
        return self.locks / f"memo-{key}.lock"

    @contextlib.contextmanager
    def _lock(self, key: str) -> Iterator[None]:
        """An exclusive ``flock`` on the piece (dies with its process: never stale)."""
        self.locks.mkdir(parents=True, exist_ok=True)
        with open(self.lock_file(key), "a+") as f:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(f.fileno(), fcntl.LOCK_UN)

