"""Parameter declarations: type, default, unit, range and doc, declared once per node type.

A :class:`Param` is the single source for validating values from graph files and ``-p``
overrides, for the ``hairgraph nodes`` documentation and for the JSON Schema of a node's params.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .errors import ParamError

REQUIRED = object()  # sentinel: a param with no default must be given in the graph

PARAM_TYPES = ("int", "float", "bool", "string", "path", "enum", "floats", "ints",
               "strings")
PATH_KINDS = ("file", "dir", "glob", "any")


@dataclass(frozen=True)
class Param:
    """One declared parameter of a node type.

    Attributes
    ----------
    name : the key in the graph file's ``params`` mapping.
    type : one of ``int, float, bool, string, path, enum, floats, ints, strings``.
    default : the value when the graph omits it; ``REQUIRED`` makes it mandatory.
    doc : one sentence for ``hairgraph nodes``.
    unit : the unit of the value (``mm``, ``px``, ``deg``, ...), or "".
    minimum, maximum : inclusive bounds for numbers (and for each element of lists).
    choices : allowed values for ``enum``.
    length : exact number of elements for ``floats``/``ints``.
    path_kind : for ``path``: ``file`` (must exist), ``dir``, ``glob`` (one or more matches)
        or ``any`` (not checked). Files named by path params are digested into cache keys.
    optional : the value may be null (``None``), e.g. an optional mask file.
    references : the file is a JSON object whose string values may name other files
        (relative to it); those files' contents enter the cache key too.
    suffixes : for ``dir``/``glob`` paths, the file suffixes the node reads (lower case,
        with the dot); the cache key covers exactly those files. Empty: every file.
    affects_result : False for params that only schedule work (worker processes, chunk
        sizes): they stay out of the cache key, so changing them re-cooks nothing.
    """

    name: str
    type: str
    default: Any = REQUIRED
    doc: str = ""
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple = ()
    length: int | None = None
    path_kind: str = "file"
    optional: bool = False
    references: bool = False
    suffixes: tuple[str, ...] = ()
    affects_result: bool = True

    def __post_init__(self) -> None:
        if self.type not in PARAM_TYPES:
            raise ValueError(f"param {self.name}: unknown type {self.type!r}")
        if self.type == "enum" and not self.choices:
            raise ValueError(f"param {self.name}: enum needs choices")
        if self.type == "path" and self.path_kind not in PATH_KINDS:
            raise ValueError(f"param {self.name}: unknown path_kind {self.path_kind!r}")

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def json_schema(self) -> dict:
        """The JSON Schema of this param's value (as written in a graph file)."""
        if self.type in ("int", "float"):
            schema: dict = {"type": "integer" if self.type == "int" else "number",
                            **self._bounds()}
        elif self.type == "bool":
            schema = {"type": "boolean"}
        elif self.type in ("string", "path"):
            schema = {"type": "string", "minLength": 1}
        elif self.type == "enum":
            schema = {"enum": list(self.choices)}
        else:
            schema = self._list_schema()
        if self.optional:
            schema = {"anyOf": [schema, {"type": "null"}]}
        schema["description"] = self.doc + (f" [{self.unit}]" if self.unit else "")
        if not self.required:
            schema["default"] = self.default
        return schema

    def _bounds(self) -> dict:
        bounds = {}
        if self.minimum is not None:
            bounds["minimum"] = self.minimum
        if self.maximum is not None:
            bounds["maximum"] = self.maximum
        return bounds

    def _list_schema(self) -> dict:
        if self.type == "strings":
            item = {"type": "string", "minLength": 1}
        else:
            item = {"type": "integer" if self.type == "ints" else "number", **self._bounds()}
        schema = {"type": "array", "items": item}
        if self.length is not None:
            schema["minItems"] = schema["maxItems"] = self.length
        return schema

    def describe(self) -> str:
        """One line for ``hairgraph nodes``: type, default, range, unit."""
        bits = [self.type]
        if self.type == "enum":
            bits = ["|".join(map(str, self.choices))]
        if self.type == "path":
            bits.append(self.path_kind)
        if self.minimum is not None or self.maximum is not None:
            lo = "-inf" if self.minimum is None else _fmt(self.minimum)
            hi = "inf" if self.maximum is None else _fmt(self.maximum)
            bits.append(f"range [{lo}, {hi}]")
        if self.length is not None:
            bits.append(f"length {self.length}")
        if self.unit:
            bits.append(f"unit {self.unit}")
        bits.append("required" if self.required else f"default {self.default!r}")
        return ", ".join(bits)

    def coerce(self, value: Any) -> Any:
        """Check ``value`` (from YAML or a ``-p`` string) and return it in canonical form.

        Raises :class:`ParamError` naming the param when the value is of the wrong type or
        out of range. Strings are accepted for numbers and bools only when they come from
        the command line (see :func:`parse_cli_value`).
        """
        if value is None:
            if self.optional:
                return None
            raise ParamError("a value is required (got null)", field=self.name)
        kind = self.type
        if kind in ("int", "float"):
            value = (_as_int if kind == "int" else _as_float)(value, self.name)
            self._check_range(value)
        elif kind == "bool":
            if not isinstance(value, bool):
                raise ParamError(f"expected true or false, got {value!r}", field=self.name)
        elif kind in ("string", "path"):
            self._check_string(value)
        elif kind == "enum":
            if value not in self.choices:
                raise ParamError(
                    f"expected one of {', '.join(map(str, self.choices))}, got {value!r}",
                    field=self.name,
                )
        else:
            value = self._coerce_list(value)
        return value

    def _check_string(self, value: Any) -> None:
        if not isinstance(value, str) or not value:
            raise ParamError(f"expected a non-empty string, got {value!r}", field=self.name)
        if "\0" in value:
            raise ParamError("a string cannot contain a NUL byte", field=self.name)

    def _coerce_list(self, value: Any) -> list:
        what = "strings" if self.type == "strings" else "numbers"
        if not isinstance(value, list | tuple):
            raise ParamError(f"expected a list of {what}, got {value!r}", field=self.name)
        if self.type == "strings":
            for v in value:
                self._check_string(v)
            return [str(v) for v in value]
        conv = _as_int if self.type == "ints" else _as_float
        value = [conv(v, self.name) for v in value]
        if self.length is not None and len(value) != self.length:
            raise ParamError(f"expected {self.length} numbers, got {len(value)}",
                             field=self.name)
        for v in value:
            self._check_range(v)
        return value

    def _check_range(self, value: float) -> None:
        if self.minimum is not None and value < self.minimum:
            raise ParamError(f"{value!r} is below the minimum {_fmt(self.minimum)}",
                             field=self.name)
        if self.maximum is not None and value > self.maximum:
            raise ParamError(f"{value!r} is above the maximum {_fmt(self.maximum)}",
                             field=self.name)


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else repr(x)


def _as_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(f"expected an integer, got {value!r}", field=name)
    if isinstance(value, float) and not value.is_integer():
        raise ParamError(f"expected an integer, got {value!r}", field=name)
    return int(value)


def _as_float(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(f"expected a number, got {value!r}", field=name)
    value = float(value)
    if not math.isfinite(value):
        raise ParamError(f"expected a finite number, got {value!r}", field=name)
    return value


def parse_cli_value(kind: str, text: str, name: str) -> Any:
    """Turn the text of ``-p name=text`` into a value of graph-parameter type ``kind``."""
    try:
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
        if kind == "bool":
            lowered = text.strip().lower()
            if lowered in ("1", "true", "yes", "on"):
                return True
            if lowered in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
    except ValueError:
        raise ParamError(f"expected a value of type {kind}, got {text!r}",
                         field=f"-p {name}") from None
    return text


def params_schema(params: list[Param]) -> dict:
    """The JSON Schema of a node type's ``params`` mapping, generated from its declarations."""
    return {
        "type": "object",
        "properties": {p.name: p.json_schema() for p in params},
        "required": [p.name for p in params if p.required],
        "additionalProperties": False,
    }
