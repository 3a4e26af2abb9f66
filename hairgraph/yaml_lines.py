"""Safe YAML loading that rejects duplicate keys and remembers line numbers.

Mappings load as :class:`LineMap`, a dict that also knows the 1-based line of itself and of
each of its keys, so that errors can point at the line a user has to fix.

Aliases have a budget. An alias (``*name``) stands for a copy of its anchored node, so a few
lines of nested aliases can describe billions of values (the "billion laughs" bomb): loading
shares the objects and is cheap, but everything after it (param checks, cache keys, JSON)
walks the expanded tree. While composing, the loader therefore adds up the size of what
every alias stands for, counted in YAML nodes (each scalar, sequence and mapping is one node,
a mapping entry two: its key and its value, nested aliases expanded), and refuses the document
with a :class:`YamlError` on the line of the alias that takes the total past
:data:`ALIAS_BUDGET` nodes. Nodes written out in the text are not counted (their number is
bounded by the file's size). An alias to a node that is still open (a recursive structure) is
refused too. Small anchors, aliases and ``<<`` merge keys work as usual.
"""

from __future__ import annotations

import yaml
from yaml.events import AliasEvent
from yaml.nodes import MappingNode, SequenceNode

from .errors import DataError


class LineMap(dict):
    """A dict from YAML with ``line`` (of the mapping) and ``key_lines`` (of each key)."""

    line: int | None = None
    key_lines: dict

    def line_of(self, key) -> int | None:
        return getattr(self, "key_lines", {}).get(key, self.line)


class YamlError(DataError):
    """A YAML syntax or safety problem, with the 1-based line where known."""

    def __init__(self, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.line = line


#: How many YAML nodes all the aliases of one document may stand for together.
ALIAS_BUDGET = 100_000


class _Loader(yaml.SafeLoader):
    """A SafeLoader that counts what aliases expand to while composing (see module doc)."""

    def __init__(self, stream) -> None:
        super().__init__(stream)
        self._sizes: dict[int, int] = {}  # id(node) -> expanded size, once it is complete
        self._aliased = 0  # expanded nodes that aliases stand for so far

    def compose_node(self, parent, index):
        if not self.check_event(AliasEvent):
            node = super().compose_node(parent, index)
            self._sizes[id(node)] = self._size_of(node)
            return node
        event = self.peek_event()
        line = event.start_mark.line + 1
        target = self.anchors.get(event.anchor)
        if target is not None:  # (an undefined alias is reported by the composer)
            size = self._sizes.get(id(target))
            if size is None:
                raise YamlError(f"alias *{event.anchor} refers to a node that contains it "
                                "(recursive structures are not allowed)", line)
            self._aliased += size
            if self._aliased > ALIAS_BUDGET:
                raise YamlError(
                    f"alias *{event.anchor} takes the document past {ALIAS_BUDGET:,} "
                    f"aliased YAML nodes (it stands for {size:,}): nested aliases expand "
                    "too far", line)
        return super().compose_node(parent, index)

    def _size_of(self, node) -> int:
        """Expanded size of a just-composed node; its children are complete already."""
        sizes = self._sizes
        if isinstance(node, SequenceNode):
            return 1 + sum(sizes[id(child)] for child in node.value)
        if isinstance(node, MappingNode):
            return 1 + sum(sizes[id(k)] + sizes[id(v)] for k, v in node.value)
        return 1


def _construct_mapping(loader: _Loader, node: yaml.MappingNode) -> LineMap:
    loader.flatten_mapping(node)
    out = LineMap()
    out.line = node.start_mark.line + 1
    out.key_lines = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=True)
        try:
            hash(key)
        except TypeError:
            raise YamlError("a mapping key must be a plain value",
                            key_node.start_mark.line + 1) from None
        if key in out:
            raise YamlError(
                f"duplicate key '{key}' (first on line {out.key_lines[key]})",
                key_node.start_mark.line + 1,
            )
        out[key] = loader.construct_object(value_node, deep=True)
        out.key_lines[key] = key_node.start_mark.line + 1
    return out


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(text: str):
    """Parse YAML ``text`` safely; raise :class:`YamlError` with a line on any problem."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader derives from SafeLoader
    except YamlError:
        raise
    except yaml.constructor.ConstructorError as exc:
        mark = exc.problem_mark
        tag = str(exc.problem).split("tag ")[-1] if exc.problem else "?"
        raise YamlError(f"unsafe or unknown YAML tag {tag}: hairgraph loads plain data only",
                        mark.line + 1 if mark else None) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        problem = getattr(exc, "problem", None) or str(exc)
        context = getattr(exc, "context_mark", None)
        if context is not None and mark is not None and context.line != mark.line:
            problem += f" ({getattr(exc, 'context', '') or 'started'} on line {context.line + 1})"
        raise YamlError(f"invalid YAML: {problem}", mark.line + 1 if mark else None) from None
