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
import tempfile
from collections.abc import Callable
from pathlib import Path


def _run(fn: Callable[..., None], folder: str, args: tuple) -> str:
    fn(Path(folder), *args)
    return folder


def memo_map(ctx, pieces: list[tuple[dict, tuple]], fn: Callable[..., None], workers: int = 2,
             label: str = "") -> list[Path]:
    """See :meth:`hairgraph.node.Context.memo_map`."""
    store = ctx.memo_store
    finals: list[Path] = []
    todo: list[int] = []
    for i, (parts, _) in enumerate(pieces):
        final = ctx.memo_folder(parts)
        finals.append(final)
        if not (final / "entry.json").exists():
            todo.append(i)
    done = len(pieces) - len(todo)
    if todo:
        scratch_root = (store.root / "tmp") if store is not None else ctx.workdir / ".memo"
        scratch_root.mkdir(parents=True, exist_ok=True)
        workers = max(1, min(workers, len(todo)))
        folders = {i: Path(tempfile.mkdtemp(prefix="memo-", dir=scratch_root)) for i in todo}
        try:
            if workers == 1:
                results = ((i, _run(fn, str(folders[i]), pieces[i][1])) for i in todo)
                for i, _ in results:
                    done = _commit(ctx, store, folders[i], finals[i], pieces[i][0], done,
                                   len(pieces), label)
            else:
                context = multiprocessing.get_context("spawn")
                with cf.ProcessPoolExecutor(workers, mp_context=context) as pool:
                    futures = {pool.submit(_run, fn, str(folders[i]), pieces[i][1]): i
                               for i in todo}
                    for future in cf.as_completed(futures):
                        i = futures[future]
                        future.result()
                        done = _commit(ctx, store, folders[i], finals[i], pieces[i][0], done,
                                       len(pieces), label)
        finally:
            for folder in folders.values():
                shutil.rmtree(folder, ignore_errors=True)
    return finals


def _commit(ctx, store, folder: Path, final: Path, parts: dict, done: int, total: int,
            label: str) -> int:
    import json

    if not (final / "entry.json").exists():
        (folder / "entry.json").write_text(json.dumps({"memo": parts}, default=str))
        final.parent.mkdir(parents=True, exist_ok=True)
        try:
            folder.rename(final)
        except OSError:  # another cook committed the same piece meanwhile: keep theirs
            pass
    done += 1
    ctx.progress(done / total, f"{label} {done}/{total}".strip())
    return done
