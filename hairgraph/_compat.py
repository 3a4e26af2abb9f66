"""Work-arounds for interpreter bugs hairgraph meets, installed when ``hairgraph`` is imported.

CPython 3.11.0-3.11.7 keeps the recursion depth of ``ast`` construction in one state shared
by every thread (gh-106905, fixed in 3.11.8 by gh-113035). When the garbage collector runs
Python code in the middle of one thread's ``ast.parse``, and another thread parses
meanwhile, the first one fails with ``SystemError: AST constructor recursion depth
mismatch``. numpy parses every ``.npy`` header with ``ast.literal_eval``, and the stroke
editor reads arrays on several threads at once: its warm-up opens every example's stored
projection while a preview reads the combined field. A CI run hit it there. On those
versions :func:`serialise_ast_parse` makes ``ast.parse``, which ``literal_eval`` calls, take
one process-wide lock. Parsing a header takes microseconds, so the lock costs nothing
measurable.
"""

from __future__ import annotations

import ast
import functools
import sys
import threading

#: Interpreters with the shared AST recursion depth (first affected, first fixed).
AST_RACE_VERSIONS = ((3, 11, 0), (3, 11, 8))
#: The lock :func:`serialise_ast_parse` installs around ``ast.parse`` (re-entrant: a
#: finaliser the collector runs inside a parse may parse too).
AST_LOCK = threading.RLock()


def has_ast_race(version: tuple = tuple(sys.version_info[:3])) -> bool:
    """Whether ``version`` (major, minor, micro) shares one AST recursion depth between
    threads."""
    first, fixed = AST_RACE_VERSIONS
    return first <= tuple(version) < fixed


def serialise_ast_parse() -> None:
    """Make ``ast.parse`` (and so ``ast.literal_eval``) hold :data:`AST_LOCK`; idempotent."""
    if getattr(ast.parse, "__hairgraph_serialised__", False):
        return
    parse = ast.parse

    @functools.wraps(parse)
    def serialised(*args, **kwargs):
        with AST_LOCK:
            return parse(*args, **kwargs)

    serialised.__hairgraph_serialised__ = True
    ast.parse = serialised


def install() -> None:
    """The work-arounds this interpreter needs."""
    if has_ast_race():
        serialise_ast_parse()
