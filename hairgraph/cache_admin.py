"""What a cook cache holds, and pruning it (``hairgraph cache info`` / ``cache prune``).

A cache only grows: every changed param cooks new entries next to the old ones, and the
stroke editor stores every example's projection for each photo it opens (about 3.3 GB a photo
with the built-in database). Two kinds of items take the space:

* **entries** (``entries/<kk>/<key>/``): one node's cooked outputs;
* **memo pieces** (``memo/<kk>/<key>/``): memoised parts of long cooks (database examples,
  projections, cluster fits).

Each item's last use is the modification time of its ``entry.json``: a cook touches it when it
reuses the item (:meth:`hairgraph.cache.Cache.touch`, :meth:`hairgraph.memo.MemoStore.get`).
:func:`prune` removes the items not used for a given time, except the entries that given
graphs' current cooks use, and never an item used in the last :data:`GRACE_S` seconds or
locked by a cook (a running cook may be reading or writing it). An item is renamed into the
cache's ``tmp/`` before it is deleted, so a reader sees it whole or not at all.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from .cache import ENTRY_FILE, Cache

#: Items used this recently are never pruned (s): a cook may be reading them.
GRACE_S = 600.0
#: The cache's item areas: kind -> folder.
_AREAS = {"entry": "entries", "piece": "memo"}


@dataclass(frozen=True)
class Item:
    """One entry or memo piece.

    Attributes
    ----------
    kind : ``"entry"`` or ``"piece"``.  key : its cache key.  path : its folder.
    label : what made it: the node type of an entry; the node type and piece name of a
        memo piece, the piece name alone for a shared one (``"full_projection"``, which
        Retrieve and NearestExample share).
    size : bytes on disk (file sizes).  last_used : s since the epoch (``entry.json``'s mtime).
    """

    kind: str
    key: str
    path: Path
    label: str
    size: int
    last_used: float


def folder_size(path: Path) -> int:
    """Bytes of the files under ``path`` (0 if it is gone)."""
    total = 0
    with contextlib.suppress(OSError):
        for entry in os.scandir(path):
            with contextlib.suppress(OSError):
                if entry.is_dir(follow_symlinks=False):
                    total += folder_size(Path(entry.path))
                else:
                    total += entry.stat(follow_symlinks=False).st_size
    return total


def _label(kind: str, marker: Path) -> str:
    try:
        data = json.loads(marker.read_text())
    except (OSError, ValueError):
        return "?"
    if kind == "entry":
        return str(data.get("type", "?"))
    parts = data.get("memo", {}) if isinstance(data, dict) else {}
    return " ".join(str(parts[k]) for k in ("type", "piece") if k in parts) or "?"


def scan(root: Path) -> list[Item]:
    """Every complete entry and memo piece of the cache at ``root`` (incomplete folders, which
    only a killed cook leaves and the next cook replaces, are not items)."""
    items = []
    for kind, area in _AREAS.items():
        base = Path(root) / area
        if not base.is_dir():
            continue
        for shard in sorted(p for p in base.iterdir() if p.is_dir()):
            for folder in sorted(p for p in shard.iterdir() if p.is_dir()):
                marker = folder / ENTRY_FILE
                try:
                    used = marker.stat().st_mtime
                except OSError:
                    continue
                items.append(Item(kind, folder.name, folder, _label(kind, marker),
                                  folder_size(folder), used))
    return items


def area_sizes(root: Path) -> dict[str, int]:
    """Bytes per top-level folder of the cache (``entries``, ``memo``, ``digests``, ...)."""
    root = Path(root)
    if not root.is_dir():
        return {}
    return {p.name: folder_size(p) for p in sorted(root.iterdir()) if p.is_dir()}


@contextlib.contextmanager
def _unlocked(root: Path, kind: str, key: str):
    """Yield True holding the item's lock (the one its cook takes) if no cook holds it, else
    yield False."""
    cache = Cache(root)
    path = cache.lock_file(key) if kind == "entry" else cache.memo_store().lock_file(key)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as f:
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)


def prune(root: Path, unused_for_s: float, keep: Iterable[str] = (), *,
          dry_run: bool = False, now: float | None = None) -> tuple[list[Item], list[Item]]:
    """Remove the items of the cache at ``root`` not used for ``unused_for_s`` seconds.

    ``keep``: entry keys never removed (a graph's current cook). Items used in the last
    :data:`GRACE_S` seconds, or whose lock a cook holds, are kept whatever their age.
    ``dry_run``: remove nothing, report the same. Returns (removed, kept in use): the items
    removed (or that would be) and those skipped because a cook holds them.
    """
    now = time.time() if now is None else now
    keep = set(keep)
    removed, busy = [], []
    trash = Path(root) / "tmp"
    for item in scan(root):
        idle = now - item.last_used
        if item.kind == "entry" and item.key in keep:
            continue
        if idle < max(unused_for_s, GRACE_S):
            continue
        with _unlocked(root, item.kind, item.key) as free:
            if not free:
                busy.append(item)
                continue
            if not dry_run:
                trash.mkdir(parents=True, exist_ok=True)
                gone = trash / f"pruned-{item.key}.{uuid.uuid4().hex[:8]}"
                try:
                    item.path.rename(gone)
                except OSError:
                    continue  # removed meanwhile
                shutil.rmtree(gone, ignore_errors=True)
            removed.append(item)
    return removed, busy


def human_bytes(n: float) -> str:
    """``1.2 GB`` style (powers of 1000, as disk sizes are sold)."""
    for unit in ("B", "kB", "MB", "GB"):
        if abs(n) < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} GB"


def summarise(items: list[Item], top: int = 12) -> list[tuple[str, str, int, int, float]]:
    """Rows (kind, label, count, bytes, newest last use) grouped by kind and label, largest
    first, at most ``top`` rows."""
    groups: dict[tuple[str, str], list[Item]] = {}
    for item in items:
        groups.setdefault((item.kind, item.label), []).append(item)
    rows = [(kind, label, len(g), sum(i.size for i in g), max(i.last_used for i in g))
            for (kind, label), g in groups.items()]
    return sorted(rows, key=lambda r: -r[3])[:top]


def current_keys(graph, cache_dir: Path | None) -> set[str]:
    """The entry keys ``graph``'s cook uses now (every node's, whether cooked yet or not)."""
    from .cook import Cooker

    cooker = Cooker(graph, cache_dir=cache_dir, mode="read")
    return {cooker.key(name) for name in graph.order}


def info_lines(root: Path, current: set[str] | None = None, now: float | None = None) -> list[str]:
    """``hairgraph cache info``: sizes per area, the largest groups of items and, with
    ``current`` (a graph's keys), how much of the cache that graph's cook uses."""
    now = time.time() if now is None else now
    items = scan(root)
    lines = [f"cache {root}"]
    for area, size in area_sizes(root).items():
        lines.append(f"  {area:<8} {human_bytes(size):>9}")
    if items:
        lines.append(f"  {'kind':<6} {'made by':<34} {'items':>6} {'size':>9}  last used")
        for kind, label, count, size, used in summarise(items):
            lines.append(f"  {kind:<6} {label[:34]:<34} {count:>6} {human_bytes(size):>9}  "
                         f"{_ago(now - used)}")
    if current is not None:
        mine = [i for i in items if i.kind == "entry" and i.key in current]
        lines.append(f"  the graph's current cook: {len(mine)} of its {len(current)} entries "
                     f"cached, {human_bytes(sum(i.size for i in mine))}")
    return lines


def prune_lines(removed: list[Item], busy: list[Item], dry_run: bool) -> list[str]:
    """``hairgraph cache prune``'s report."""
    verb = "would remove" if dry_run else "removed"
    lines = [f"{verb} {sum(i.kind == 'entry' for i in removed)} entries and "
             f"{sum(i.kind == 'piece' for i in removed)} memo pieces, "
             f"{human_bytes(sum(i.size for i in removed))}"]
    lines += [f"  {kind:<6} {label[:34]:<34} {count:>6} {human_bytes(size):>9}"
              for kind, label, count, size, _ in summarise(removed)]
    if busy:
        lines.append(f"kept {len(busy)} items a running cook holds")
    return lines


def _ago(seconds: float) -> str:
    days = seconds / 86400.0
    return f"{days:.0f} days ago" if days >= 2 else (
        f"{seconds / 3600:.0f} h ago" if seconds >= 3600 else "within the hour")
