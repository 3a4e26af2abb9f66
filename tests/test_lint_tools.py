"""The redefinition lint (tools/check_redefinitions.py) catches what ruff's F811 misses."""

import importlib.util

from helpers import REPO

spec = importlib.util.spec_from_file_location("check_redefinitions",
                                              REPO / "tools" / "check_redefinitions.py")
lint = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lint)

TWICE = '''
class Context:
    def __post_init__(self):
        self.memo = self._uncached_memo

    def _uncached_memo(self, parts):
        return 1

    def _uncached_memo(self, parts):
        return 2
'''

SETTER = '''
class A:
    @property
    def x(self):
        return 1

    @x.setter
    def x(self, value):
        pass
'''


def test_a_method_defined_twice_is_found():
    (finding,) = lint.redefinitions(TWICE, "node.py")
    assert finding == "node.py:9: _uncached_memo defined again (first at line 6)"


def test_property_setters_are_allowed():
    assert list(lint.redefinitions(SETTER)) == []


def test_the_project_has_none():
    assert lint.main([str(REPO / d) for d in ("hairgraph", "nodes", "benchmarks", "tools")]) == 0
