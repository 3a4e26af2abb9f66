"""The review stage hair.usda: one variant per node, overrides composed, head and camera."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt

from hairgraph.review import write_review_stage
from hairgraph.strands import Strands
from hairgraph.usd_io import LayerError, read_strands, write_mesh, write_strands
from hairgraph.validation import validate_layer


def strands(seed: int, n_strands: int = 4) -> Strands:
    rng = np.random.default_rng(seed)
    return Strands.from_fixed(
        rng.normal(scale=30, size=(n_strands, 5, 3)).astype(np.float32),
        primvars={"exampleId": np.full(n_strands, seed, np.int32)},
    )


def composed_points(stage: Usd.Stage) -> np.ndarray:
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Hair/Strands"))
    return np.asarray(curves.GetPointsAttr().Get())


def override(path, points) -> None:
    layer = Sdf.Layer.CreateNew(str(path))
    spec = Sdf.CreatePrimInLayer(layer, "/Hair/Strands")
    attr = Sdf.AttributeSpec(spec, "points", Sdf.ValueTypeNames.Point3fArray)
    attr.default = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, np.float32))
    layer.Save()


@pytest.fixture
def pipeline(tmp_path):
    """Three node layers in out/, an override for 'deform', a head mesh and a camera."""
    out = tmp_path / "out"
    nodes = {name: strands(i + 1) for i, name in enumerate(["combine", "grow", "deform"])}
    for name, hair in nodes.items():
        write_strands(hair, out / f"{name}.hair.usdc")
    over = tmp_path / "overrides" / "deform.usda"
    over.parent.mkdir()
    moved = nodes["deform"].points + 7.0
    override(over, moved)
    head = out / "head.usdc"
    write_mesh(head, np.eye(3, dtype=np.float32) * 50, np.array([[0, 1, 2]]))
    camera = out / "camera.usda"
    cam_stage = Usd.Stage.CreateNew(str(camera))
    cam = UsdGeom.Camera.Define(cam_stage, "/Camera")
    cam.CreateFocalLengthAttr(50.0)
    cam_stage.SetDefaultPrim(cam.GetPrim())
    UsdGeom.SetStageMetersPerUnit(cam_stage, 0.001)
    UsdGeom.SetStageUpAxis(cam_stage, "Y")
    cam_stage.Save()
    variants = [
        ("combine", out / "combine.hair.usdc", []),
        ("grow", out / "grow.hair.usdc", []),
        ("deform", out / "deform.hair.usdc", [over]),
    ]
    return {"out": out, "nodes": nodes, "moved": moved, "variants": variants,
            "head": head, "camera": camera, "over": over}


def test_each_variant_composes_its_node_layer(pipeline):
    review = pipeline["out"] / "hair.usda"
    write_review_stage(review, pipeline["variants"], "deform", slots={"head": pipeline["head"],
                       "camera": pipeline["camera"]})
    stage = Usd.Stage.Open(str(review))
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001)
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Hair")
    vset = stage.GetPrimAtPath("/Hair").GetVariantSets().GetVariantSet("stage")
    assert vset.GetVariantNames() == ["combine", "deform", "grow"]
    assert vset.GetVariantSelection() == "deform"
    np.testing.assert_array_equal(composed_points(stage), pipeline["moved"])
    for name in ("combine", "grow"):
        vset.SetVariantSelection(name)
        np.testing.assert_array_equal(composed_points(stage), pipeline["nodes"][name].points)
    vset.SetVariantSelection("deform")
    np.testing.assert_array_equal(composed_points(stage), pipeline["moved"])
    # head and camera references
    assert stage.GetPrimAtPath("/Head/Mesh").IsA(UsdGeom.Mesh)
    assert stage.GetPrimAtPath("/Camera").IsA(UsdGeom.Camera)


def test_override_is_stronger_than_node_layer_and_the_rest_comes_through(pipeline):
    review = pipeline["out"] / "hair.usda"
    write_review_stage(review, pipeline["variants"], "deform")
    got = read_strands(review)  # the review stage composes like any strand layer
    np.testing.assert_array_equal(got.points, pipeline["moved"])
    np.testing.assert_array_equal(got.primvars["exampleId"], np.full(4, 3))


def test_two_overrides_first_wins(pipeline, tmp_path):
    second = tmp_path / "second.usda"
    override(second, pipeline["nodes"]["deform"].points - 1.0)
    review = pipeline["out"] / "hair.usda"
    node = pipeline["out"] / "deform.hair.usdc"
    write_review_stage(review, [("deform", node, [second, pipeline["over"]])], "deform")
    np.testing.assert_array_equal(
        read_strands(review).points, pipeline["nodes"]["deform"].points - 1.0
    )


def test_paths_relative_inside_folder_absolute_outside(pipeline):
    review = pipeline["out"] / "hair.usda"
    write_review_stage(review, pipeline["variants"], "grow", slots={"head": pipeline["head"]})
    text = review.read_text()
    assert "@./deform.hair.usdc@</Hair>" in text
    assert "@./head.usdc@</Head>" in text
    assert f"@{pipeline['over'].resolve().as_posix()}@</Hair>" in text
    assert [p.name for p in review.parent.iterdir() if p.name.startswith(".tmp")] == []


def test_review_stage_validates(pipeline):
    review = pipeline["out"] / "hair.usda"
    write_review_stage(review, pipeline["variants"], "deform", slots={"head": pipeline["head"],
                       "camera": pipeline["camera"]})
    assert validate_layer(review) == []


def test_override_without_hair_prim_is_skipped(pipeline, tmp_path):
    empty = tmp_path / "empty.usda"
    empty.write_text("#usda 1.0\n")
    review = pipeline["out"] / "hair.usda"
    node = pipeline["out"] / "grow.hair.usdc"
    write_review_stage(review, [("grow", node, [empty])], "grow")
    np.testing.assert_array_equal(read_strands(review).points, pipeline["nodes"]["grow"].points)
    assert "empty.usda" not in review.read_text()


def test_bad_arguments(pipeline, tmp_path):
    review = pipeline["out"] / "hair.usda"
    with pytest.raises(ValueError, match="selected variant 'nope'"):
        write_review_stage(review, pipeline["variants"], "nope")
    with pytest.raises(ValueError, match="duplicate"):
        write_review_stage(review, pipeline["variants"] * 2, "grow")
    with pytest.raises(ValueError, match="at least one"):
        write_review_stage(review, [], "grow")
    with pytest.raises(LayerError, match="missing.usdc"):
        write_review_stage(review, [("x", tmp_path / "missing.usdc", [])], "x")
    assert not review.exists()
