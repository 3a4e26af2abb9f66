"""validate_layer: stock UsdValidation validators plus hairgraph's registered curve checks."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, UsdValidation, Vt

from hairgraph.strands import Strands
from hairgraph.usd_io import write_mesh, write_strands
from hairgraph.validation import (
    HAIRGRAPH_VALIDATORS,
    Problem,
    register_validators,
    validate_layer,
)


def good_strands() -> Strands:
    rng = np.random.default_rng(0)
    counts = np.array([3, 4, 2], np.int32)
    guides = Strands(points=rng.normal(size=(4, 3)), counts=[4])
    return Strands(
        points=rng.normal(size=(9, 3)).astype(np.float32),
        counts=counts,
        primvars={"exampleId": np.array([0, 1, 1], np.int32)},
        metadata={"style": "x"},
        guides=guides,
    )


def checks(problems: list[Problem]) -> set[str]:
    return {p.check for p in problems}


def edit(path, prim="/Hair/Strands", **attrs):
    """Change attribute defaults of a written layer in place (a hand-broken layer)."""
    layer = Sdf.Layer.FindOrOpen(str(path))
    for name, value in attrs.items():
        spec = layer.GetAttributeAtPath(f"{prim}.{name}")
        spec.default = value
    layer.Save()


@pytest.fixture
def good_layer(tmp_path):
    path = tmp_path / "hair.usda"
    write_strands(good_strands(), path)
    return path


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_written_strand_layer_has_no_problems(tmp_path, ext):
    path = tmp_path / f"hair{ext}"
    write_strands(good_strands(), path)
    assert validate_layer(path) == []


def test_written_mesh_layer_has_no_problems(tmp_path):
    points = np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)], np.float32)
    faces = np.array([[0, 1, 2], [1, 3, 2]])
    path = tmp_path / "head.usdc"
    write_mesh(path, points, faces, primvars={"st": points[:, :2]}, face_sets={"scalp": [1]})
    assert validate_layer(path) == []


def test_our_validators_are_registered():
    register_validators()
    register_validators()  # idempotent
    registry = UsdValidation.ValidationRegistry()
    for name in HAIRGRAPH_VALIDATORS:
        assert registry.HasValidator(name)
        meta = registry.GetOrLoadValidatorByName(name).GetMetadata()
        assert "hairgraph" in meta.GetKeywords()
    names = {v.GetMetadata().name for v in registry.GetOrLoadAllValidators()}
    assert set(HAIRGRAPH_VALIDATORS) <= names
    assert "usdGeomValidators:StageMetadataChecker" in names


def test_wrong_counts(good_layer):
    edit(good_layer, curveVertexCounts=Vt.IntArray([3, 4, 3]))
    problems = validate_layer(good_layer)
    assert "hairgraph:CurveVertexCounts.CountsMismatch" in checks(problems)
    p = next(p for p in problems if p.check.endswith("CountsMismatch"))
    assert p.prim == "/Hair/Strands" and "sum to 10" in p.message and "9 points" in p.message


def test_bad_widths_size(good_layer):
    edit(good_layer, widths=Vt.FloatArray([0.1] * 5))
    problems = validate_layer(good_layer)
    assert "hairgraph:CurveWidthsSize.WidthsSizeMismatch" in checks(problems)
    p = next(p for p in problems if p.check.endswith("WidthsSizeMismatch"))
    assert "5 values" in p.message and "vertex" in p.message


def test_uniform_widths_size_is_fine(good_layer):
    layer = Sdf.Layer.FindOrOpen(str(good_layer))
    spec = layer.GetAttributeAtPath("/Hair/Strands.widths")
    spec.default = Vt.FloatArray([0.1, 0.2, 0.3])
    spec.SetInfo("interpolation", "uniform")
    layer.Save()
    assert validate_layer(good_layer) == []


def test_nan_points(good_layer):
    pts = good_strands().points.copy()
    pts[4, 1] = np.nan
    edit(good_layer, points=Vt.Vec3fArray.FromNumpy(pts))
    problems = validate_layer(good_layer)
    assert "hairgraph:CurveFiniteValues.NonFiniteValues" in checks(problems)
    assert any("points has 1 NaN" in p.message for p in problems)


def test_one_point_curve(good_layer):
    edit(good_layer, curveVertexCounts=Vt.IntArray([1, 4, 4]))
    problems = validate_layer(good_layer)
    assert "hairgraph:CurveVertexCounts.CurveTooShort" in checks(problems)
    assert "hairgraph:CurveVertexCounts.CountsMismatch" not in checks(problems)


def test_type_not_authored(good_layer):
    layer = Sdf.Layer.FindOrOpen(str(good_layer))
    prim = layer.GetPrimAtPath("/Hair/Strands")
    prim.RemoveProperty(prim.properties["type"])
    layer.Save()
    problems = validate_layer(good_layer)
    assert "hairgraph:CurveTypeAuthored.TypeNotAuthored" in checks(problems)
    # falling back to cubic bezier, 3/4/2 vertices are not 3n+1 either
    assert "hairgraph:CurveVertexCounts.CubicVertexCounts" in checks(problems)


def test_missing_metadata(tmp_path):
    path = tmp_path / "bare.usda"
    path.write_text(
        '#usda 1.0\ndef BasisCurves "c" {\n uniform token type = "linear"\n'
        " int[] curveVertexCounts = [2]\n point3f[] points = [(0,0,0), (1,1,1)]\n}\n"
    )
    found = checks(validate_layer(path))
    assert "usdGeomValidators:StageMetadataChecker.MissingMetersPerUnitMetadata" in found
    assert "usdGeomValidators:StageMetadataChecker.MissingUpAxisMetadata" in found
    assert "usdValidation:StageMetadataChecker.MissingDefaultPrim" in found
    assert not any(c.startswith("hairgraph:") for c in found)


def test_wrong_units_and_up_axis(good_layer):
    layer = Sdf.Layer.FindOrOpen(str(good_layer))
    layer.pseudoRoot.SetInfo("metersPerUnit", 0.01)
    layer.pseudoRoot.SetInfo("upAxis", "Z")
    layer.Save()
    problems = validate_layer(good_layer)
    assert {"hairgraph:StageUnits.NotMillimetres", "hairgraph:StageUnits.NotYUp"} <= checks(
        problems
    )


def test_unreadable_files_give_one_problem(tmp_path):
    problems = validate_layer(tmp_path / "none.usdc")
    assert [p.check for p in problems] == ["hairgraph:LayerOpen"]
    assert "not found" in problems[0].message
    (tmp_path / "x.abc").write_text("abc")
    assert [p.check for p in validate_layer(tmp_path / "x.abc")] == ["hairgraph:LayerOpen"]


def test_problem_is_one_line():
    p = Problem("a.usdc", "/Hair/Strands", "hairgraph:X.Y", "bad thing")
    assert str(p) == "a.usdc: /Hair/Strands: hairgraph:X.Y: bad thing"
    w = Problem("a.usdc", "/", "c", "m", severity="warning")
    assert str(w) == "a.usdc: /: c: warning: m"
