"""Safe YAML loading that rejects duplicate keys and remembers line numbers.

Mappings load as :class:`LineMap`, a dict that also knows the 1-based line of itself and of
each of its keys, so that errors can point at the line a user has to fix.
"""

from __future__ import annotations

import yaml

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


class _Loader(yaml.SafeLoader):
    pass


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
