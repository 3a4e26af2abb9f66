"""A compliance check any node type can be run through (built-in or a studio's plug-in).

``check_node_type(cls)`` returns the list of ways ``cls`` breaks the node contract of
DESIGN §2; an empty list means it complies. Plug-in authors call it from their own tests::

    from hairgraph.testing import check_node_type
    def test_my_node():
        assert check_node_type(MyNode) == []
"""

from __future__ import annotations

import inspect
import re

import jsonschema

from .artifacts import artifact_types
from .node import Node
from .params import REQUIRED

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def check_node_type(cls: type[Node]) -> list[str]:
    """Problems with ``cls`` as a hairgraph node type (empty when it complies)."""
    if not (inspect.isclass(cls) and issubclass(cls, Node)):
        return [f"{cls!r} is not a subclass of hairgraph.node.Node"]
    return (_declaration_problems(cls) + _port_problems(cls) + _param_problems(cls)
            + _schema_problems(cls) + _hook_problems(cls))


def _declaration_problems(cls: type[Node]) -> list[str]:
    name, problems = cls.name, []
    if not _NAME.match(name or ""):
        problems.append(f"type name {name!r} is not an identifier")
    if not isinstance(cls.version, int) or isinstance(cls.version, bool) or cls.version < 1:
        problems.append(f"{name}: version must be an int >= 1, got {cls.version!r}")
    if not cls.summary():
        problems.append(f"{name}: needs a docstring whose first line says what it does")
    if cls.compute is Node.compute:
        problems.append(f"{name}: does not implement compute(ctx)")
    elif list(inspect.signature(cls.compute).parameters) != ["self", "ctx"]:
        problems.append(f"{name}: compute must take exactly (self, ctx)")
    if not cls.outputs:
        problems.append(f"{name}: declares no outputs")
    return problems


def _port_problems(cls: type[Node]) -> list[str]:
    name, problems, known = cls.name, [], artifact_types()
    for group, ports in (("input", cls.inputs), ("output", cls.outputs)):
        seen = set()
        for port in ports:
            if port.name in seen:
                problems.append(f"{name}: {group} '{port.name}' declared twice")
            seen.add(port.name)
            if not _NAME.match(port.name):
                problems.append(f"{name}: {group} name {port.name!r} is not an identifier")
            if port.type not in known and not (group == "input" and port.type == "Any"):
                problems.append(f"{name}: {group} '{port.name}' has unknown artifact type "
                                f"{port.type!r}")
            if not port.doc:
                problems.append(f"{name}: {group} '{port.name}' has no doc")
    return problems


def _param_problems(cls: type[Node]) -> list[str]:
    name, problems, seen = cls.name, [], set()
    for param in cls.params:
        if param.name in seen:
            problems.append(f"{name}: param '{param.name}' declared twice")
        seen.add(param.name)
        if not _NAME.match(param.name):
            problems.append(f"{name}: param name {param.name!r} is not an identifier")
        if not param.doc:
            problems.append(f"{name}: param '{param.name}' has no doc")
        if param.default is not REQUIRED:
            try:
                param.coerce(param.default)
            except Exception as exc:
                problems.append(f"{name}: default of '{param.name}' is invalid: {exc}")
    return problems


def _schema_problems(cls: type[Node]) -> list[str]:
    try:
        schema = cls.params_schema()
        jsonschema.Draft202012Validator.check_schema(schema)
        defaults = {p.name: p.default for p in cls.params if p.default is not REQUIRED}
        if not any(p.default is REQUIRED for p in cls.params):
            jsonschema.validate(defaults, schema)
    except Exception as exc:
        return [f"{cls.name}: generated params schema is broken: {exc}"]
    return []


def _hook_problems(cls: type[Node]) -> list[str]:
    """``validate`` and ``data_files`` must stay classmethods with the contract's signature."""
    problems = []
    for hook, params in (("validate", ["params", "inputs"]), ("data_files", ["params"])):
        method = inspect.getattr_static(cls, hook)
        if not isinstance(method, classmethod):
            problems.append(f"{cls.name}: {hook} must be a classmethod")
        elif list(inspect.signature(getattr(cls, hook)).parameters) != params:
            problems.append(f"{cls.name}: {hook} must take ({', '.join(params)})")
    return problems
