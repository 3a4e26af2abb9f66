"""Building many memoised pieces of a cook in parallel worker processes.

Workers are started with the ``spawn`` method (USD and OpenMP runtimes do not survive a
``fork`` of a threaded parent) and each builds one piece into its own temporary folder; the
parent commits finished folders into the cache, so a killed cook keeps every piece that had
finished and the next cook builds only the rest.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import shutil
from collections.abc import Callable
from pathlib import Path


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
    progress = _Progress(ctx, len(pieces) - len(todo), len(pieces), label)
    if not todo:
        return finals
    folders = {i: store.scratch() for i in todo}
    try:
        for i in _built(fn, folders, pieces, todo, workers):
            if not store.is_complete(names[i]):
                store.commit(folders[i], names[i])
            progress.step()
    finally:
        for folder in folders.values():
            shutil.rmtree(folder, ignore_errors=True)
    return finals


def _built(fn, folders: dict[int, Path], pieces, todo: list[int], workers: int):
    """Build the pieces ``todo``; yield each index as its folder is complete."""
    workers = max(1, min(workers, len(todo)))
    if workers == 1:
        for i in todo:
            _run(fn, str(folders[i]), pieces[i][1])
            yield i
        return
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(workers, mp_context=context) as pool:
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
