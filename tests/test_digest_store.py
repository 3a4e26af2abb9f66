"""The persistent file-digest memo (``<cache>/digests``): a later process does not read an
unchanged file again, a changed file is hashed again, a bad entry is ignored, concurrent
writers leave only complete entries."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from hairgraph import cache
from hairgraph.cache import DigestStore, digest_file, using_digest_store

from helpers import REPO, write


@pytest.fixture(autouse=True)
def fresh_memo(monkeypatch):
    """Every test starts as a new process would: nothing memoised. Files written by a test
    are seconds old at most, so the racy window is off (tests that need it set it)."""
    monkeypatch.setattr(cache, "_DIGESTS", {})
    monkeypatch.setattr(cache, "RACY_WINDOW_NS", -1)


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def hashes(monkeypatch) -> list[Path]:
    """A list that records every file :func:`digest_file` reads."""
    read: list[Path] = []
    real = cache._hash_file

    def counting(path, st):
        read.append(Path(path))
        return real(path, st)

    monkeypatch.setattr(cache, "_hash_file", counting)
    return read


def forget() -> None:
    """What a new process starts with: no per-process memo."""
    cache._DIGESTS.clear()


def test_a_stored_digest_is_used_instead_of_reading_the_file(tmp_path, monkeypatch):
    data = write(tmp_path / "photo.bin", "pixels" * 1000)
    store = DigestStore(tmp_path / "digests")
    read = hashes(monkeypatch)
    with using_digest_store(store):
        first = digest_file(data)
        forget()
        again = digest_file(data)
    assert first == again == sha(data)
    assert read == [data]
    assert len(list((tmp_path / "digests").rglob("*.json"))) == 1


def test_a_second_process_does_not_open_the_file(tmp_path):
    """The first process stores the digest; the second, a fresh interpreter, gets the same
    digest without opening the file (an audit hook sees every open)."""
    data = write(tmp_path / "db" / "field.npz", "x" * 100_000)
    with using_digest_store(DigestStore(tmp_path / "digests")):
        digest = digest_file(data)
    script = textwrap.dedent(f"""
        import sys
        from pathlib import Path
        opened = []
        sys.addaudithook(lambda event, args: opened.append(str(args[0]))
                         if event == "open" and isinstance(args[0], str) else None)
        from hairgraph.cache import DigestStore, digest_file, using_digest_store

        with using_digest_store(DigestStore({str(tmp_path / "digests")!r})):
            print(digest_file({str(data)!r}))
        print(sum(Path(p).name == "field.npz" for p in opened))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=REPO)
    assert done.returncode == 0, done.stderr
    printed, opens = done.stdout.split()
    assert printed == digest and opens == "0"


def test_without_a_store_nothing_persists(tmp_path, monkeypatch):
    data = write(tmp_path / "a.txt", "a")
    read = hashes(monkeypatch)
    digest_file(data)
    forget()
    digest_file(data)
    assert len(read) == 2


def test_an_edited_file_gets_a_new_digest(tmp_path, monkeypatch):
    data = write(tmp_path / "strokes.svg", "<svg>one</svg>")
    with using_digest_store(DigestStore(tmp_path / "digests")):
        before = digest_file(data)
        data.write_text("<svg>three</svg>")
        forget()
        after = digest_file(data)
    assert before != after == sha(data)


def test_a_rewrite_that_restores_size_and_mtime_is_caught_by_the_ctime(tmp_path):
    """Same size, same mtime (``cp -p``, ``touch -d``): the inode's ctime, which no program
    can set back, still changes, so the file is hashed again (git's core.trustctime)."""
    data = write(tmp_path / "mask.png", "AAAA")
    st = data.stat()
    with using_digest_store(DigestStore(tmp_path / "digests")):
        before = digest_file(data)
        with open(data, "r+b") as f:  # in place: same inode
            f.write(b"BBBB")
        os.utime(data, ns=(st.st_atime_ns, st.st_mtime_ns))
        while data.stat().st_ctime_ns == st.st_ctime_ns:  # within one clock tick: wait it out
            os.utime(data, ns=(st.st_atime_ns, st.st_mtime_ns))
        now = data.stat()
        assert (now.st_size, now.st_mtime_ns, now.st_ino) == (st.st_size, st.st_mtime_ns,
                                                             st.st_ino)
        forget()
        after = digest_file(data)
    assert before != after == sha(data)


@pytest.mark.parametrize("bad", [
    b"", b"{", b"\x00" * 40, b"[]", b'{"version": 1}',
    b'{"version": 1, "key": "nope", "sha256": "' + b"0" * 64 + b'"}',
    b'{"version": 99, "key": KEY, "sha256": "' + b"0" * 64 + b'"}',
    b'{"version": 1, "key": KEY, "sha256": "not hex"}',
    b'{"version": 1, "key": KEY, "sha256": "' + b"G" * 64 + b'"}',
    b'{"version": 1, "key": KEY, "sha256": 7}',
], ids=["empty", "truncated", "zeros", "list", "no key", "other key", "other version",
        "short digest", "not hex", "not a string"])
def test_a_corrupt_or_partial_entry_is_ignored_and_replaced(tmp_path, monkeypatch, bad):
    data = write(tmp_path / "head.usdc", "mesh")
    store = DigestStore(tmp_path / "digests")
    with using_digest_store(store):
        digest_file(data)
    entry = next((tmp_path / "digests").rglob("*.json"))
    key = json.loads(entry.read_text())["key"]
    entry.write_bytes(bad.replace(b"KEY", json.dumps(key).encode()))
    read = hashes(monkeypatch)
    forget()
    with using_digest_store(store):
        assert digest_file(data) == sha(data)
    assert read == [data]
    assert json.loads(entry.read_text())["sha256"] == sha(data)  # replaced by a good one


def test_a_wrong_digest_under_the_right_key_is_trusted_so_entries_must_be_complete(tmp_path):
    """The store trusts a well-formed entry (that is the point of it): which is why entries
    are written whole and renamed into place, never edited."""
    data = write(tmp_path / "x.bin", "x")
    store = DigestStore(tmp_path / "digests")
    with using_digest_store(store):
        digest_file(data)
    entry = next((tmp_path / "digests").rglob("*.json"))
    doc = json.loads(entry.read_text())
    entry.write_text(json.dumps({**doc, "sha256": "f" * 64}))
    forget()
    with using_digest_store(store):
        assert digest_file(data) == "f" * 64


def test_a_recently_changed_file_is_not_stored(tmp_path, monkeypatch):
    """Within the racy window a second write in the same timestamp tick could leave the stat
    unchanged: such a file is hashed (and memoised in this process) but not stored."""
    monkeypatch.setattr(cache, "RACY_WINDOW_NS", 3600 * 10**9)
    data = write(tmp_path / "fresh.txt", "just written")
    with using_digest_store(DigestStore(tmp_path / "digests")):
        assert digest_file(data) == sha(data)
    assert not (tmp_path / "digests").exists()


def test_a_read_only_store_reads_but_never_writes(tmp_path, monkeypatch):
    data = write(tmp_path / "a.txt", "a")
    with using_digest_store(DigestStore(tmp_path / "digests", writable=False)):
        digest_file(data)
    assert not (tmp_path / "digests").exists()
    forget()
    with using_digest_store(DigestStore(tmp_path / "digests")):
        digest_file(data)
    forget()
    read = hashes(monkeypatch)
    with using_digest_store(DigestStore(tmp_path / "digests", writable=False)):
        assert digest_file(data) == sha(data)
    assert read == []


def test_a_store_that_cannot_be_written_only_costs_time(tmp_path):
    (tmp_path / "digests").write_text("a file where the folder should be")
    data = write(tmp_path / "a.txt", "a")
    with using_digest_store(DigestStore(tmp_path / "digests")):
        assert digest_file(data) == sha(data)


WRITER = """
import sys
from pathlib import Path
from hairgraph import cache
from hairgraph.cache import DigestStore, digest_file, using_digest_store

cache.RACY_WINDOW_NS = -1
folder, files = Path(sys.argv[1]), [Path(p) for p in sys.argv[2:]]
store = DigestStore(folder)
with using_digest_store(store):
    for _ in range(40):
        cache._DIGESTS.clear()
        for f in files:
            st = f.stat()
            memo = cache._memo_key(str(f.resolve()), st)
            store.put(memo, cache._hash_file(f, st)[0])  # always write, never only read
            digest_file(f)
"""


def test_two_processes_writing_at_once_leave_only_complete_entries(tmp_path):
    files = [write(tmp_path / "data" / f"f{i}.bin", f"content {i}" * (i + 1)) for i in range(8)]
    cmd = [sys.executable, "-c", WRITER, str(tmp_path / "digests"), *map(str, files)]
    procs = [subprocess.Popen(cmd, cwd=REPO, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    for p in procs:
        assert p.wait() == 0, p.stderr.read()
    entries = sorted((tmp_path / "digests").rglob("*"))
    assert [e for e in entries if e.is_file() and e.suffix != ".json"] == []  # no temp files
    assert len([e for e in entries if e.is_file()]) == len(files)
    store = DigestStore(tmp_path / "digests")
    for f in files:
        memo = cache._memo_key(str(f.resolve()), f.stat())
        assert store.get(memo) == sha(f)


GRAPH = """
    hairgraph: 1
    nodes:
      strokes: {type: Strokes, params: {path: s.json}}
"""
STROKES = '{"image": {"width": 64, "height": 64}, "strokes": [{"points": [[1, 1], [9, 9]]}]}'


@pytest.mark.parametrize("mode, stored", [("auto", True), ("write", True), ("read", False),
                                          ("off", False)])
def test_the_cook_engine_keeps_digests_in_the_cache(tmp_path, monkeypatch, mode, stored):
    """Keys are computed with ``<cache>/digests`` in use (read-only in mode read, not at
    all in mode off), and a later cooker's keys reuse it."""
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph

    write(tmp_path / "s.json", STROKES)
    graph = load_graph(write(tmp_path / "g.yaml", GRAPH))
    key = Cooker(graph, cache_dir=tmp_path / "cache", mode=mode).key("strokes")
    assert (tmp_path / "cache" / "digests").exists() == stored
    if stored:
        read = hashes(monkeypatch)
        forget()
        assert Cooker(graph, cache_dir=tmp_path / "cache", mode=mode).key("strokes") == key
        assert read == []
