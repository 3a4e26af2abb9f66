"""`hairgraph cache info|prune`: which items a cache holds, what a prune removes (by last use,
keeping a graph's current cook), that reuse marks an item used, and that a held item stays."""

import os
import time

import pytest

from hairgraph.cache import Cache
from hairgraph.cache_admin import GRACE_S, current_keys, info_lines, prune, scan
from hairgraph.cli import main
from hairgraph.cook import Cooker
from hairgraph.graph import load_graph

from helpers import CHAIN, FIXTURE_NODES, fixture_registry, write

DAY = 86400.0


@pytest.fixture(scope="module")
def registry():
    return fixture_registry()


def _cook(graph_file, registry, cache, start: float):
    graph = load_graph(graph_file, overrides={"start": str(start)}, registry=registry)
    Cooker(graph, cache_dir=cache).run(None)
    return graph


def _age(path, days: float) -> None:
    t = time.time() - days * DAY
    os.utime(path / "entry.json", (t, t))


@pytest.fixture()
def two_cooks(tmp_path, registry):
    """CHAIN cooked with start 0 and start 1 into one cache: two sets of 3 entries."""
    g = write(tmp_path / "g.yaml", CHAIN)
    cache = tmp_path / "cache"
    old = _cook(g, registry, cache, 0.0)
    new = _cook(g, registry, cache, 1.0)
    return cache, old, new


def test_prune_keeps_the_graphs_current_cook_and_removes_the_rest(two_cooks):
    cache, old, new = two_cooks
    old_keys, new_keys = current_keys(old, cache), current_keys(new, cache)
    assert len(old_keys) == len(new_keys) == 3 and not old_keys & new_keys
    later = time.time() + GRACE_S + 1
    removed, busy = prune(cache, 0.0, new_keys, now=later)
    assert {i.key for i in removed} == old_keys and not busy
    assert {i.key for i in scan(cache) if i.kind == "entry"} == new_keys
    assert all(Cooker(new, cache_dir=cache).is_cached(n) for n in new.order)
    assert not any(Cooker(old, cache_dir=cache).is_cached(n) for n in old.order)


def test_items_used_within_the_grace_period_are_never_removed(two_cooks):
    cache, _, _ = two_cooks
    removed, _ = prune(cache, 0.0)  # everything was used seconds ago
    assert removed == [] and len(scan(cache)) == 6


def test_a_cook_that_reuses_an_entry_marks_it_used(two_cooks, registry):
    """Every entry 40 days old, then the start-1 graph cooked again (all cached): a prune of
    what was unused for 30 days removes the start-0 entries only."""
    cache, old, new = two_cooks
    for item in scan(cache):
        _age(item.path, 40)
    assert Cooker(new, cache_dir=cache).run(None)[0].status == "cached"
    removed, _ = prune(cache, 30 * DAY)
    assert {i.key for i in removed} == current_keys(old, cache)


def test_read_mode_does_not_mark_entries_used(two_cooks):
    cache, _, new = two_cooks
    for item in scan(cache):
        _age(item.path, 40)
    Cooker(new, cache_dir=cache, mode="read").run(None)
    removed, _ = prune(cache, 30 * DAY)
    assert len(removed) == 6


def test_memo_pieces_go_by_their_last_use(tmp_path):
    cache = tmp_path / "cache"
    store = Cache(cache).memo_store()
    parts = [{"type": "T", "version": 1, "piece": name} for name in ("a", "b")]
    for p in parts:
        store.get(p, lambda f: (f / "x.bin").write_bytes(b"0" * 1000))
        _age(store.folder(p), 40)
    store.get(parts[0], lambda f: pytest.fail("stored: not built again"))  # reused: used now
    removed, _ = prune(cache, 30 * DAY)
    assert [(i.kind, i.label) for i in removed] == [("piece", "T b")]
    assert removed[0].size >= 1000
    assert store.is_complete(parts[0]) and not store.is_complete(parts[1])


def test_an_item_a_cook_holds_is_kept(two_cooks):
    cache, _, new = two_cooks
    key = sorted(current_keys(new, cache))[0]
    for item in scan(cache):
        _age(item.path, 40)
    with Cache(cache).lock(key):
        removed, busy = prune(cache, 30 * DAY)
    assert [i.key for i in busy] == [key]
    assert key not in {i.key for i in removed} and len(removed) == 5
    assert (Cache(cache).entry_dir(key) / "entry.json").is_file()


def test_dry_run_removes_nothing(two_cooks):
    cache, _, _ = two_cooks
    for item in scan(cache):
        _age(item.path, 40)
    removed, _ = prune(cache, 30 * DAY, dry_run=True)
    assert len(removed) == 6 and len(scan(cache)) == 6


def test_info_counts_the_graphs_entries(two_cooks):
    cache, _, new = two_cooks
    text = "\n".join(info_lines(cache, current_keys(new, cache)))
    assert "entries" in text and "MakeStrands" in text and "Offset" in text
    assert "the graph's current cook: 3 of its 3 entries cached" in text


def test_cli_prune_needs_an_age_or_a_graph(tmp_path, capsys):
    (tmp_path / "cache").mkdir()
    assert main(["cache", "prune", "--cache", str(tmp_path / "cache")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--unused-days" in err[0]
    assert main(["cache", "info", "--cache", str(tmp_path / "nothing")]) == 2
    assert "no cache there" in capsys.readouterr().err


def test_cli_prune_with_a_graph(two_cooks, capsys, monkeypatch):
    """``hairgraph cache prune GRAPH --cache DIR`` keeps the graph's current entries (here the
    default params: start 0) and says what it removed."""
    cache, old, _ = two_cooks
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", str(FIXTURE_NODES))
    for item in scan(cache):
        _age(item.path, 1)
    code = main(["cache", "prune", str(old.path), "--cache", str(cache)])
    out = capsys.readouterr().out
    assert code == 0, out
    assert out.startswith("removed 3 entries and 0 memo pieces")
    assert {i.key for i in scan(cache)} == current_keys(old, cache)
