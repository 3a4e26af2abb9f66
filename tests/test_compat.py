"""Interpreter work-arounds (hairgraph._compat): the shared AST recursion depth of CPython
3.11.0-3.11.7, which numpy's .npy header parsing meets on the editor's threads."""

import ast
import gc
import threading
import time

import hairgraph  # noqa: F401  (installs the work-arounds)
from hairgraph import _compat

HEADER = "{'descr': '<f4', 'fortran_order': False, 'shape': (164, 2500, 26, 2), }"


def test_the_affected_versions():
    assert _compat.has_ast_race((3, 11, 7)) and _compat.has_ast_race((3, 11, 0))
    assert not _compat.has_ast_race((3, 11, 8)) and not _compat.has_ast_race((3, 12, 1))
    assert not _compat.has_ast_race((3, 10, 13))


def test_parse_is_serialised_where_needed_and_still_parses():
    assert getattr(ast.parse, "__hairgraph_serialised__", False) == _compat.has_ast_race()
    _compat.serialise_ast_parse()
    _compat.serialise_ast_parse()  # idempotent: one wrapper, not two
    assert ast.parse.__wrapped__.__name__ == "parse"
    assert not getattr(ast.parse.__wrapped__, "__hairgraph_serialised__", False)
    assert ast.literal_eval(HEADER)["shape"] == (164, 2500, 26, 2)


class _Cycle:
    """Garbage whose finaliser runs Python code, so the collector may switch threads."""

    def __init__(self):
        self.me = self

    def __del__(self):
        time.sleep(0)


def test_header_parsing_on_four_threads_with_the_collector_busy():
    """What failed in CI (numpy's header parse beside another thread's): 4 threads each parse
    a .npy header 5,000 times while the collector runs finalisers. Without the lock, 3.11.7
    raises SystemError here within a few thousand parses."""
    _compat.serialise_ast_parse()
    errors = []

    def work():
        for _ in range(5000):
            _Cycle()
            try:
                ast.literal_eval(HEADER)
            except SystemError as exc:
                errors.append(exc)
                return

    old = gc.get_threshold()
    gc.set_threshold(50, 1, 1)
    try:
        threads = [threading.Thread(target=work) for _ in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        gc.set_threshold(*old)
    assert errors == []
