"""ctx.memo_map: pieces built in worker processes, stored, reused after a failure."""

import os

import pytest

from hairgraph.cache import Cache
from hairgraph.node import Context

from helpers import square_piece


def make_ctx(tmp_path, store=True):
    ctx = Context(node="n", inputs={}, params={}, workdir=tmp_path / "work",
                  memo_store=Cache(tmp_path / "cache").memo_store() if store else None)
    ctx.workdir.mkdir()
    ctx.memo_prefix = {"type": "T", "version": 1}
    return ctx


@pytest.mark.parametrize("workers", [1, 2])
def test_pieces_are_built_once_and_in_order(tmp_path, workers):
    ctx = make_ctx(tmp_path)
    pieces = [({"i": i}, (i,)) for i in range(5)]
    folders = ctx.memo_map(pieces, square_piece, workers=workers)
    assert [int((f / "value.txt").read_text()) for f in folders] == [0, 1, 4, 9, 16]
    pids = {(f / "pid.txt").read_text() for f in folders}
    assert (str(os.getpid()) in pids) == (workers == 1)  # workers > 1: other processes
    stamps = [(f / "value.txt").stat().st_mtime_ns for f in folders]
    again = ctx.memo_map(pieces, square_piece, workers=workers)
    assert again == folders and [(f / "value.txt").stat().st_mtime_ns for f in again] == stamps
    assert not list((tmp_path / "cache" / "tmp").iterdir())


def test_a_failing_piece_keeps_the_finished_ones(tmp_path):
    ctx = make_ctx(tmp_path)
    pieces = [({"i": i}, (i,)) for i in range(3)] + [({"i": "bad"}, ("x",))]
    with pytest.raises(TypeError):
        ctx.memo_map(pieces, square_piece, workers=1)
    finished = ctx.memo_map(pieces[:3], square_piece, workers=1)
    assert all((f / "entry.json").exists() for f in finished)


def test_without_a_cache_pieces_live_in_the_workdir(tmp_path):
    ctx = make_ctx(tmp_path, store=False)
    folders = ctx.memo_map([({"i": 2}, (2,))], square_piece, workers=1)
    assert folders[0].is_relative_to(ctx.workdir) and (folders[0] / "value.txt").read_text() == "4"


@pytest.mark.parametrize("store", [True, False])
def test_memo_and_memo_map_share_one_store(tmp_path, store):
    """The same parts name the same piece whether built by memo or by memo_map: one key
    scheme, one completion marker, one commit."""
    ctx = make_ctx(tmp_path, store=store)
    built = []

    def build(folder):
        built.append(folder)
        square_piece(folder, 3)

    by_memo = ctx.memo({"i": 3}, build)
    (by_map,) = ctx.memo_map([({"i": 3}, (3,))], square_piece, workers=1)
    assert by_map == by_memo and len(built) == 1  # memo_map found memo's piece
    (other,) = ctx.memo_map([({"i": 4}, (4,))], square_piece, workers=1)
    assert ctx.memo({"i": 4}, build) == other and len(built) == 1  # and the reverse
    assert (other / "entry.json").is_file() and (other / "value.txt").read_text() == "16"


def test_a_killed_build_leaves_no_piece(tmp_path):
    ctx = make_ctx(tmp_path)

    def dies(folder):
        (folder / "half.txt").write_text("x")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        ctx.memo({"i": 9}, dies)
    assert not ctx.memo_folder({"i": 9}).exists()
    assert not list((tmp_path / "cache" / "tmp").iterdir())


def test_a_shared_piece_is_one_copy_for_every_node_type(tmp_path):
    """The standard head is built once, whichever node type asks first."""
    store = Cache(tmp_path / "cache").memo_store()
    built = []
    folders = []
    for node_type in ("BuildDatabase", "Combine"):
        ctx = Context(node="n", inputs={}, params={}, workdir=tmp_path, memo_store=store,
                      memo_prefix={"type": node_type, "version": 1})
        folders.append(ctx.memo({"piece": "head", "version": 2}, built.append, shared=True))
        assert ctx.memo_folder({"piece": "head", "version": 2}) != folders[-1]  # not shared
    assert folders[0] == folders[1] and len(built) == 1


PARENT = """
import time

from hairgraph.parallel import process_pool

if __name__ == "__main__":
    pool = process_pool(2)
    for _ in range(4):
        pool.submit(time.sleep, 120)  # a long cook's pieces
    time.sleep(1.0)  # both workers started
    print("ready", flush=True)
    time.sleep(120)
"""


def _ended(proc) -> bool:
    import psutil

    try:
        return proc.status() == psutil.STATUS_ZOMBIE  # ended, not reaped yet
    except psutil.NoSuchProcess:
        return True


def test_workers_end_with_the_process_that_started_them(tmp_path):
    """A cook killed outright (SIGKILL: none of its code runs) leaves no worker building on:
    each ends within a few of its parent checks."""
    import subprocess
    import sys
    import time

    import psutil

    from hairgraph.parallel import PARENT_CHECK_S

    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    workers = []
    try:
        assert parent.stdout.readline().strip() == "ready"
        workers = [p for p in psutil.Process(parent.pid).children(recursive=True)
                   if "spawn_main" in " ".join(p.cmdline())]
        assert len(workers) == 2 and not any(_ended(w) for w in workers)
        parent.kill()
        parent.wait()
        deadline = time.monotonic() + 20 * PARENT_CHECK_S + 5.0
        while time.monotonic() < deadline and not all(_ended(w) for w in workers):
            time.sleep(0.1)
        assert all(_ended(w) for w in workers)
    finally:
        parent.kill()
        for w in workers:
            if not _ended(w):
                w.kill()
