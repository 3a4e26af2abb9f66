"""Lint: a name defined twice in one module or class body (the second silently wins).

ruff's F811 misses a method redefined after a use through ``self.`` (it happened: Context
defined ``_uncached_memo`` twice, with two key schemes); pylint's E0102 would catch it, but
pylint is GPL, so this is the same check in a few lines of ``ast``. Property setters and
other decorated re-definitions (``@x.setter``, ``@overload``) are allowed.

Usage: ``python tools/check_redefinitions.py [PATH ...]`` (folders are searched for .py
files); prints ``file:line: name defined again (first at line N)`` and exits 1 on findings.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

DEFINITIONS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)


def _allowed(node: ast.AST) -> bool:
    for dec in getattr(node, "decorator_list", []):
        if isinstance(dec, ast.Attribute):  # @name.setter, @name.deleter, @f.register
            return True
        if isinstance(dec, ast.Name) and dec.id == "overload":
            return True
    return False


def redefinitions(source: str, filename: str = "<string>") -> Iterator[str]:
    """Findings in one module's source, as ``file:line: message`` strings."""
    tree = ast.parse(source, filename)
    scopes = [tree] + [n for n in ast.walk(tree) if isinstance(n, ast.ClassDef)]
    for scope in scopes:
        seen: dict[str, int] = {}
        for node in scope.body:
            if not isinstance(node, DEFINITIONS) or _allowed(node):
                continue
            if node.name in seen:
                yield (f"{filename}:{node.lineno}: {node.name} defined again "
                       f"(first at line {seen[node.name]})")
            seen.setdefault(node.name, node.lineno)


def _files(paths: list[str]) -> Iterator[Path]:
    for p in map(Path, paths):
        if p.is_dir():
            yield from sorted(f for f in p.rglob("*.py") if ".venv" not in f.parts)
        else:
            yield p


def main(argv: list[str]) -> int:
    findings = [f for path in _files(argv or ["."])
                for f in redefinitions(path.read_text(), str(path))]
    print("\n".join(findings) if findings else "no redefinitions")
    return 1 if findings else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
