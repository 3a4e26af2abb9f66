"""Graph files: load, validate and resolve a YAML graph (format version 1, DESIGN §3).

Everything is checked here, before anything cooks: YAML safety and duplicate keys, the file
schema (``schemas/graph.schema.json``), node types, params against their declarations, inputs
and their types, cycles, ``${...}`` substitutions and the files that path params name.
"""

from __future__ import annotations

import glob as globlib
import json
import os
import re
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .artifacts import artifact_type
from .errors import DataError, GraphError, ParamError
from .node import Node
from .params import parse_cli_value
from .registry import Registry, default_registry
from .yaml_lines import LineMap, YamlError, load_yaml

FORMAT_VERSION = 1
_SUBST = re.compile(r"\$\{([^}]*)\}")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+:")  # builtin:procedural, not C:\


@dataclass
class NodeSpec:
    """One node instance of a graph, fully resolved."""

    name: str
    type: type[Node]
    params: dict[str, Any]
    inputs: dict[str, tuple[str, str]]  # port -> (upstream node, output)
    #: curve output -> the artist's override layer composed over it
    overrides: dict[str, Path] = field(default_factory=dict)
    line: int | None = None
    param_lines: dict[str, int] = field(default_factory=dict)

    def override_of(self, output: str) -> Path | None:
        """The override layer composed over ``output``, or None."""
        return self.overrides.get(output)

    def line_of(self, field: str | None) -> int | None:
        """The graph file's line for ``field`` (``params.<name>``: that param's line, if it
        is written in the file), else the node's own line."""
        return self.param_lines.get((field or "").removeprefix("params.")) or self.line

    def place_error(self, exc: DataError, graph_file) -> DataError:
        """``exc``, raised while this node cooked, placed in the graph file: ``graph:line:
        node 'n': field: message``. A file the error names (a bad image, an SVG and its line)
        moves into the message. An error without a field that names the file of one of the
        node's path params (as its file or in its message) gets that param as its field, and
        the param's line."""
        if exc.field is None:
            exc.field = self._path_param_named(exc)
        if exc.file is not None and Path(exc.file) != Path(graph_file):
            where = f"{exc.file}:{exc.line}" if exc.line else str(exc.file)
            exc.message, exc.file, exc.line = f"{where}: {exc.message}", None, None
        return exc.with_context(file=str(graph_file), line=self.line_of(exc.field),
                                node=self.name)

    def _path_param_named(self, exc: DataError) -> str | None:
        """``params.<name>`` of the path param whose file ``exc`` names, or None."""
        for decl in self.type.params:
            value = self.params.get(decl.name)
            if decl.type != "path" or not isinstance(value, str) or not value:
                continue
            named = (value in exc.message  # the path, or a message led by its file name
                     or exc.message.startswith(f"{Path(value).name}:"))
            if named or (exc.file is not None and _same_file(value, exc.file)):
                return f"params.{decl.name}"
        return None


@dataclass
class Graph:
    """A validated graph: nodes in file order, ``order`` topological."""

    path: Path
    name: str
    params: dict[str, Any]
    nodes: dict[str, NodeSpec]
    outputs: dict[str, tuple[str, str]]
    order: list[str]

    def needed_for(self, target: str) -> list[str]:
        """``target`` and every node it depends on, in cook order."""
        need: set[str] = set()
        stack = [target]
        while stack:
            name = stack.pop()
            if name in need:
                continue
            need.add(name)
            stack.extend(up for up, _ in self.nodes[name].inputs.values())
        return [n for n in self.order if n in need]

    def downstream_of(self, name: str) -> set[str]:
        """Nodes that read ``name`` directly or indirectly."""
        out: set[str] = set()
        for n in self.order:
            if any(up == name or up in out for up, _ in self.nodes[n].inputs.values()):
                out.add(n)
        return out


@cache
def graph_schema() -> dict:
    """The JSON Schema of graph files, shipped as ``schemas/graph.schema.json``."""
    text = resources.files("hairgraph_schemas").joinpath("graph.schema.json").read_text()
    return json.loads(text)


def load_graph(
    path: str | os.PathLike,
    overrides: dict[str, str] | None = None,
    registry: Registry | None = None,
    env: dict[str, str] | None = None,
) -> Graph:
    """Read and fully validate the graph file at ``path``.

    ``overrides`` are ``-p name=value`` strings (paths relative to the current folder);
    relative paths inside the file resolve against the file's folder. Raises
    :class:`~hairgraph.errors.DataError` (with file, line, node and field) on any problem.
    """
    path = Path(path)
    fname = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise GraphError("graph file not found", file=fname) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise GraphError(f"cannot read graph file: {exc}", file=fname) from None
    if not text.strip():
        raise GraphError("graph file is empty", file=fname)
    try:
        doc = load_yaml(text)
    except YamlError as exc:
        raise GraphError(exc.message, file=fname, line=exc.line) from None
    try:
        return _build(doc, path.resolve(), overrides or {}, registry or default_registry(),
                      os.environ if env is None else env)
    except DataError as exc:
        raise exc.with_context(file=fname) from None


def _build(doc, path: Path, cli: dict[str, str], registry: Registry, env) -> Graph:
    if not isinstance(doc, dict):
        raise GraphError("a graph file must be a mapping with keys hairgraph, nodes, ...")
    version = doc.get("hairgraph")
    if version is None:
        raise GraphError("missing 'hairgraph: 1' (the file format version)", line=1)
    if version != FORMAT_VERSION:
        raise GraphError(
            f"unsupported graph format version {version!r} (this hairgraph reads version "
            f"{FORMAT_VERSION})", line=_line(doc, "hairgraph"), field="hairgraph")
    _check_schema(doc)
    base = path.parent
    gparams = _graph_params(doc.get("params") or LineMap(), cli, base)
    nodes: dict[str, NodeSpec] = {}
    raw_nodes: LineMap = doc["nodes"]
    for name, raw in raw_nodes.items():
        nodes[name] = _node(name, raw, registry, gparams, env, base, _line(raw_nodes, name))
    for spec in nodes.values():
        _check_inputs(spec, nodes, raw_nodes[spec.name])
        for port in spec.type.unused_inputs(dict(spec.params)):
            spec.inputs.pop(port, None)  # not read with these params: not a dependency
    order = _topological(nodes)
    for name in order:
        _validate(nodes[name], nodes)
    outputs = {}
    raw_out = doc.get("outputs") or LineMap()
    for key, ref in raw_out.items():
        try:
            outputs[key] = _resolve_ref(ref, nodes, None)
        except GraphError as exc:
            raise exc.with_context(line=_line(raw_out, key), field=f"outputs.{key}") from None
    return Graph(path=path, name=str(doc.get("name") or path.stem), params=gparams,
                 nodes=nodes, outputs=outputs, order=order)


def _line(mapping, key) -> int | None:
    return mapping.line_of(key) if isinstance(mapping, LineMap) else None


def _check_schema(doc) -> None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(graph_schema())
    errors = sorted(validator.iter_errors(doc), key=lambda e: list(e.absolute_path))
    if not errors:
        return
    err = errors[0]
    where = list(err.absolute_path)
    line, obj = None, doc
    for part in where:
        line = _line(obj, part) or line
        obj = obj[part] if isinstance(obj, dict | list) else None
    node = where[1] if len(where) >= 2 and where[0] == "nodes" else None
    fieldname = ".".join(map(str, where[2:] if node else where)) or None
    message = _schema_message(err)
    raise GraphError(message, line=line or _line(doc, where[0]) if where else line,
                     node=node, field=fieldname)


def _schema_message(err) -> str:
    if err.validator == "additionalProperties":
        extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        allowed = ", ".join(sorted(err.schema.get("properties", {})))
        return f"unknown key {', '.join(map(repr, extra))}" + (
            f" (allowed: {allowed})" if allowed else "")
    if err.validator == "required":
        return err.message.replace("is a required property", "is required")
    if err.validator == "pattern" and err.validator_value.startswith("^[A-Za-z_]"):
        return f"{err.instance!r} is not a valid name or 'node.output' reference"
    if err.validator == "propertyNames":
        return f"{err.instance!r} has a name that is not a valid identifier"
    if err.validator == "minProperties":
        return "needs at least one node"
    return err.message


def _graph_params(raw: LineMap, cli: dict[str, str], base: Path) -> dict[str, Any]:
    values: dict[str, Any] = {}
    for key in cli:
        if key not in raw:
            known = ", ".join(sorted(raw)) or "none"
            raise ParamError(f"unknown graph parameter (graph parameters: {known})",
                             field=f"-p {key}")
    for name, decl in raw.items():
        kind = decl["type"]
        if name in cli:
            value = parse_cli_value(kind, cli[name], name)
            if kind == "path":
                value = _absolute(value, Path.cwd())
        elif "default" in decl:
            value = decl["default"]
            if not _type_ok(kind, value):
                raise ParamError(f"default {value!r} is not of type {kind}",
                                 line=_line(decl, "default"), field=f"params.{name}.default")
            if kind == "path":
                value = _absolute(value, base)
        else:
            raise ParamError("graph parameter has no default; give it with -p "
                             f"{name}=VALUE", line=_line(raw, name), field=f"params.{name}")
        values[name] = value
    return values


def _type_ok(kind: str, value) -> bool:
    if kind == "int":
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == "float":
        return isinstance(value, int | float) and not isinstance(value, bool)
    if kind == "bool":
        return isinstance(value, bool)
    return isinstance(value, str)


def _absolute(value: str, base: Path) -> str:
    if _SCHEME.match(value):
        return value
    return str((base / os.path.expanduser(value)).resolve())


def substitute(value, gparams: dict[str, Any], env, where: str):
    """Replace ``${name}`` (graph parameter) and ``${env:NAME}`` in strings inside ``value``.

    A string that is exactly one ``${name}`` takes the parameter's typed value; ``$$`` is a
    literal ``$``. Nothing is ever evaluated.
    """
    if isinstance(value, list):
        return [substitute(v, gparams, env, where) for v in value]
    if isinstance(value, dict):
        return {k: substitute(v, gparams, env, where) for k, v in value.items()}
    if not isinstance(value, str) or "$" not in value:
        return value

    def lookup(token: str):
        token = token.strip()
        if token.startswith("env:"):
            var = token[4:]
            if var not in env:
                raise GraphError(f"environment variable {var} is not set (used as ${{{token}}})",
                                 field=where)
            return env[var]
        if token not in gparams:
            known = ", ".join(sorted(gparams)) or "none"
            raise GraphError(f"undefined parameter ${{{token}}} (graph parameters: {known})",
                             field=where)
        return gparams[token]

    whole = _SUBST.fullmatch(value)
    if whole:
        return lookup(whole.group(1))
    pieces = value.split("$$")
    return "$".join(_SUBST.sub(lambda m: str(lookup(m.group(1))), p) for p in pieces)


def _node(name, raw, registry: Registry, gparams, env, base: Path, line) -> NodeSpec:
    cls = registry.get(raw["type"])
    if cls is None:
        raise GraphError(f"unknown node type '{raw['type']}' (known: "
                         f"{', '.join(registry.names())})", node=name, field="type",
                         line=_line(raw, "type"))
    raw_params = raw.get("params") or LineMap()
    for key in raw_params:
        if cls.param(key) is None:
            known = ", ".join(p.name for p in cls.params) or "none"
            raise ParamError(f"unknown param of {cls.name} (params: {known})",
                             node=name, field=f"params.{key}", line=_line(raw_params, key))
    params = {decl.name: _param_value(decl, raw_params, gparams, env, base,
                                      where=dict(node=name, line=_line(raw_params, decl.name)
                                                 or line))
              for decl in cls.params}
    overrides = _overrides(cls, name, raw, gparams, env, base)
    return NodeSpec(name=name, type=cls, params=params, inputs={}, overrides=overrides,
                    line=line, param_lines=dict(getattr(raw_params, "key_lines", {})))


def _param_value(decl, raw_params, gparams, env, base: Path, where: dict):
    """One param's checked value: from the graph (substituted) or its default."""
    try:
        if decl.name in raw_params:
            value = substitute(raw_params[decl.name], gparams, env, f"params.{decl.name}")
        elif decl.required:
            raise ParamError("this param is required", field=decl.name)
        else:
            value = decl.default
        value = decl.coerce(value)
        if decl.type == "path" and value is not None:
            value = _absolute(value, base)
            _check_path(decl, value)
    except DataError as exc:
        if exc.field and not exc.field.startswith("params."):
            exc.field = f"params.{exc.field}"
        raise exc.with_context(**where) from None
    return value


def _overrides(cls, name: str, raw, gparams, env, base: Path) -> dict[str, Path]:
    """The node's artist override layers, curve output -> layer (each checked to exist):
    ``override: FILE`` for a node with one curve output, ``override: {output: FILE, ...}``
    for any."""
    value = raw.get("override")
    if not value:
        return {}
    where = dict(node=name, field="override", line=_line(raw, "override"))
    curves = [o.name for o in cls.outputs if artifact_type(o.type).composable]
    if not curves:
        raise GraphError(f"{cls.name} has no curve output for an override layer to "
                         "compose over", **where)
    if not isinstance(value, dict):
        if len(curves) > 1:
            raise GraphError(f"{cls.name} has {len(curves)} curve outputs "
                             f"({', '.join(curves)}): name the one the layer is for, e.g. "
                             f"override: {{{curves[-1]}: {value}}}", **where)
        value = {curves[0]: value}
    layers = {}
    for port, text in value.items():
        if port not in curves:
            raise GraphError(f"{cls.name} has no curve output '{port}' (curve outputs: "
                             f"{', '.join(curves)})", **where)
        layer = Path(_absolute(str(substitute(text, gparams, env, "override")), base))
        if not layer.is_file():
            raise GraphError(f"override layer not found: {layer}", **where)
        layers[str(port)] = layer
    return layers


def _validate(spec: NodeSpec, nodes: dict[str, NodeSpec]) -> None:
    """The node type's own checks across params and inputs (``Node.validate``)."""
    connected = {decl.name: None for decl in spec.type.inputs}
    for port, (up, out) in spec.inputs.items():
        connected[port] = nodes[up].type.output(out).type
    try:
        spec.type.validate(dict(spec.params), connected)
    except DataError as exc:
        raise exc.with_context(node=spec.name, line=spec.line_of(exc.field)) from None


def _same_file(a: str, b) -> bool:
    """Whether the paths ``a`` and ``b`` name the same file (False for non-paths)."""
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, ValueError):
        return False


def _check_path(decl, value: str) -> None:
    if _SCHEME.match(value) or decl.path_kind == "any":
        return
    p = Path(value)
    if decl.path_kind == "file" and not p.is_file():
        raise ParamError(f"file not found: {value}" if not p.exists()
                         else f"not a file: {value}", field=decl.name)
    if decl.path_kind == "dir" and not p.is_dir():
        raise ParamError(f"folder not found: {value}", field=decl.name)
    if decl.path_kind == "glob" and not (p.exists() or globlib.glob(value, recursive=True)):
        raise ParamError(f"no file matches {value}", field=decl.name)


def _resolve_ref(ref: str, nodes: dict[str, NodeSpec], port_type: str | None):
    up_name, _, out_name = ref.partition(".")
    up = nodes.get(up_name)
    if up is None:
        raise GraphError(f"'{ref}' names a node that does not exist (nodes: "
                         f"{', '.join(nodes)})")
    if not out_name:
        if len(up.type.outputs) != 1:
            names = ", ".join(o.name for o in up.type.outputs)
            raise GraphError(f"'{ref}': node {up_name} has outputs {names}; "
                             f"name one as {up_name}.<output>")
        out_name = up.type.outputs[0].name
    out = up.type.output(out_name)
    if out is None:
        names = ", ".join(o.name for o in up.type.outputs) or "none"
        raise GraphError(f"'{ref}': {up.type.name} has no output '{out_name}' (outputs: "
                         f"{names})")
    if port_type is not None and port_type not in (out.type, "Any"):
        raise GraphError(f"'{ref}' is {out.type} but this input takes {port_type}")
    return up_name, out_name


def _check_inputs(spec: NodeSpec, nodes: dict[str, NodeSpec], raw) -> None:
    raw_inputs = raw.get("inputs") or LineMap()
    for port, ref in raw_inputs.items():
        decl = spec.type.input(port)
        where = dict(node=spec.name, field=f"inputs.{port}", line=_line(raw_inputs, port))
        if decl is None:
            known = ", ".join(i.name for i in spec.type.inputs) or "none"
            raise GraphError(f"{spec.type.name} has no input '{port}' (inputs: {known})",
                             **where)
        try:
            spec.inputs[port] = _resolve_ref(ref, nodes, decl.type)
        except GraphError as exc:
            raise exc.with_context(**where) from None
    for decl in spec.type.inputs:
        if decl.name not in spec.inputs and not decl.optional:
            raise GraphError(f"input '{decl.name}' ({decl.type}) is not connected",
                             node=spec.name, field=f"inputs.{decl.name}", line=spec.line)


def _topological(nodes: dict[str, NodeSpec]) -> list[str]:
    """Kahn's algorithm, stable in file order; a cycle is an error naming its nodes."""
    pending = {n: {up for up, _ in s.inputs.values()} for n, s in nodes.items()}
    order: list[str] = []
    while pending:
        ready = [n for n, ups in pending.items() if not ups]
        if not ready:
            cycle = _find_cycle(pending)
            raise GraphError(f"the graph has a cycle: {' -> '.join(cycle)}", node=cycle[0],
                             line=nodes[cycle[0]].line, field="inputs")
        for n in ready:
            order.append(n)
            del pending[n]
        for ups in pending.values():
            ups.difference_update(ready)
    return order


def _find_cycle(pending: dict[str, set[str]]) -> list[str]:
    start = next(iter(pending))
    path, seen = [start], {start: 0}
    while True:
        nxt = sorted(pending[path[-1]])[0]
        if nxt in seen:
            return path[seen[nxt]:] + [nxt]
        seen[nxt] = len(path)
        path.append(nxt)
