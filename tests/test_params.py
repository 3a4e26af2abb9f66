"""Param declarations: coercion, range checks and the generated JSON Schema agree."""

import jsonschema
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hairgraph.errors import ParamError
from hairgraph.params import Param, params_schema, parse_cli_value

DECLS = [
    Param("n", "int", default=3, minimum=1, maximum=10, doc="count"),
    Param("x", "float", default=0.5, minimum=0.0, doc="size", unit="mm"),
    Param("flag", "bool", default=False, doc="a flag"),
    Param("mode", "enum", default="a", choices=("a", "b"), doc="mode"),
    Param("v", "floats", default=[0.0, 0.0, 0.0], length=3, doc="vector"),
    Param("mask", "path", default=None, optional=True, doc="optional file"),
]


def test_coerce_accepts_and_canonicalises():
    n, x = DECLS[0], DECLS[1]
    assert n.coerce(4) == 4 and n.coerce(4.0) == 4 and isinstance(n.coerce(4.0), int)
    assert x.coerce(2) == 2.0 and isinstance(x.coerce(2), float)
    assert DECLS[4].coerce([1, 2, 3]) == [1.0, 2.0, 3.0]
    assert DECLS[5].coerce(None) is None


@pytest.mark.parametrize("decl,value,needle", [
    (DECLS[0], 0, "below the minimum 1"),
    (DECLS[0], 11, "above the maximum 10"),
    (DECLS[0], 2.5, "expected an integer"),
    (DECLS[0], True, "expected an integer"),
    (DECLS[1], "big", "expected a number"),
    (DECLS[1], float("nan"), "finite"),
    (DECLS[2], "yes", "expected true or false"),
    (DECLS[3], "c", "expected one of a, b"),
    (DECLS[4], [1, 2], "expected 3 numbers"),
    (DECLS[0], None, "a value is required"),
])
def test_coerce_rejects(decl, value, needle):
    with pytest.raises(ParamError, match=needle) as info:
        decl.coerce(value)
    assert info.value.field == decl.name


def schema_accepts(value, decl) -> bool:
    try:
        jsonschema.validate({decl.name: value}, params_schema([decl]))
        return True
    except jsonschema.ValidationError:
        return False


def coerce_accepts(value, decl) -> bool:
    try:
        decl.coerce(value)
        return True
    except ParamError:
        return False


values = (st.none() | st.booleans() | st.integers(-20, 20)
          | st.floats(-20, 20, allow_nan=False) | st.sampled_from(["a", "b", "c", ""])
          | st.lists(st.floats(-5, 5, allow_nan=False), max_size=4))


@given(values)
def test_generated_schema_agrees_with_validation(value):
    for decl in DECLS:
        if decl.type == "int" and isinstance(value, float) and value.is_integer():
            continue  # YAML's 3.0 for an int param is accepted and made 3; JSON Schema says no
        assert schema_accepts(value, decl) == coerce_accepts(value, decl), (decl.name, value)


def test_cli_values():
    assert parse_cli_value("int", "5", "n") == 5
    assert parse_cli_value("bool", "off", "b") is False
    assert parse_cli_value("path", "a/b.png", "p") == "a/b.png"
    with pytest.raises(ParamError, match="-p n"):
        parse_cli_value("int", "five", "n")


def test_schema_has_docs_units_and_defaults():
    schema = params_schema(DECLS)
    assert schema["additionalProperties"] is False
    assert schema["properties"]["x"]["description"] == "size [mm]"
    assert schema["properties"]["n"]["default"] == 3 and schema["required"] == []
