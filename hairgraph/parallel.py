"""Building many memoised pieces of a cook in parallel worker processes.

Workers are started with the ``spawn`` method (USD and OpenMP runtimes do not survive a
``fork`` of a threaded parent) and each builds one piece into its own temporary folder; the
parent commits finished folders into the cache, so a killed cook keeps every piece that had
finished and the next cook builds only the rest.

A cook whose context selects pieces (``ctx.pieces``, a farm task's share of a fan-out node)
builds only those and stops with :class:`PiecesBuilt`.

Workers end with the process that started them (:func:`process_pool`): a cook killed on the
farm or by hand (SIGTERM, SIGKILL) leaves no worker building on for nobody.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import shutil
import threading
import time
from collections.abc import Callable
from pathlib import Path

#: How often a worker checks that the process that started it is still there, s.
PARENT_CHECK_S = 0.5


class PiecesBuilt(Exception):  # noqa: N818 - a signal, not an error
    """Raised by :func:`memo_map` for a cook that selected pieces: they are stored, and the
    node stops there (it is cooked later, from every stored piece).

    Attributes: ``selected`` (indices asked for, in range), ``built`` (of those, built
    now), ``stored`` (already stored before), ``total`` (pieces of the node), ``skipped``
    (indices asked for past the last piece: a fan-out count is an upper bound).
    """

    def __init__(self, selected: list[int], built: int, total: int, skipped: int) -> None:
        super().__init__(f"{built} of {len(selected)} selected pieces built "
                         f"({len(selected) - built} stored already) of {total}")
        self.selected, self.built, self.total, self.skipped = selected, built, total, skipped
        self.stored = len(selected) - built


def process_pool(workers: int) -> cf.ProcessPoolExecutor:
    """``workers`` spawned worker processes that end within :data:`PARENT_CHECK_S` of the
    process that started them, however it ends (a killed parent cannot stop its pool:
    without this its workers would cook on, re-parented, until their task list ran out)."""
    return cf.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                  initializer=_end_with_parent, initargs=(os.getpid(),))


def _end_with_parent(parent: int) -> None:
    """Worker initializer: a daemon thread that ends the worker once its parent is gone
    (its parent process id is then another's)."""

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_CHECK_S)
        os._exit(1)

    threading.Thread(target=watch, name="hairgraph-parent-watch", daemon=True).start()


def _run(fn: Callable[..., None], folder: str, args: tuple) -> str:
    fn(Path(folder), *args)
    return folder


def memo_map(ctx, pieces: list[tuple[dict, tuple]], fn: Callable[..., None], workers: int = 2,
             label: str = "") -> list[Path]:
    """See :meth:`hairgraph.node.Context.memo_map`. Pieces commit through the same
    :meth:`~hairgraph.memo.MemoStore.commit` as :meth:`~hairgraph.node.Context.memo`."""
    store = ctx.memo_store
    names = [ctx.memo_parts(parts) for parts, _ in pieces]
    finals = [store.folder(name) for name in names]
    todo = [i for i, name in enumerate(names) if not store.is_complete(name)]
    selected = None if ctx.pieces is None else sorted(i for i in ctx.pieces if i < len(pieces))
    if selected is not None:
        todo = [i for i in todo if i in ctx.pieces]
    shown = len(pieces) if selected is None else len(selected)
    progress = _Progress(ctx, shown - len(todo), shown, label)
    _build_all(store, fn, pieces, names, todo, workers, progress)
    if selected is not None:
        raise PiecesBuilt(selected, len(todo), len(pieces), len(ctx.pieces) - len(selected))
    return finals


def _build_all(store, fn, pieces, names, todo: list[int], workers: int, progress) -> None:
    """Build the pieces ``todo`` and commit each into ``store`` as it finishes."""
    if not todo:
        return
    folders = {i: store.scratch() for i in todo}
    try:
        for i in _built(fn, folders, pieces, todo, workers):
            if not store.is_complete(names[i]):
                store.commit(folders[i], names[i])
            progress.step()
    finally:
        for folder in folders.values():
            shutil.rmtree(folder, ignore_errors=True)


def _built(fn, folders: dict[int, Path], pieces, todo: list[int], workers: int):
    """Build the pieces ``todo``; yield each index as its folder is complete."""
    workers = max(1, min(workers, len(todo)))
    if workers == 1:
        for i in todo:
            _run(fn, str(folders[i]), pieces[i][1])
            yield i
        return
    with process_pool(workers) as pool:
        futures = {pool.submit(_run, fn, str(folders[i]), pieces[i][1]): i for i in todo}
        for future in cf.as_completed(futures):
            future.result()
            yield futures[future]


class _Progress:
    def __init__(self, ctx, done: int, total: int, label: str) -> None:
        self.ctx, self.done, self.total, self.label = ctx, done, total, label

    def step(self) -> None:
        self.done += 1
        self.ctx.progress(self.done / self.total,
                          f"{self.label} {self.done}/{self.total}".strip())
