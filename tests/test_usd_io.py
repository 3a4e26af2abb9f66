"""USD strand/mesh layer I/O: round trips, DESIGN §6 conventions, overrides, foreign files."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, Vt

import hairgraph
from hairgraph.palette import HAIR_COLOR, PALETTE, UNLABELLED, label_colors
from hairgraph.strands import Strands
from hairgraph.usd_io import (
    LayerError,
    default_widths,
    layer_dependencies,
    read_mesh,
    read_provenance,
    read_strands,
    write_mesh,
    write_strands,
)

COUNTS = np.array([2, 5, 3, 4, 6, 2], dtype=np.int32)


def make_strands(with_guides: bool = True, seed: int = 0) -> Strands:
    rng = np.random.default_rng(seed)
    s, p = COUNTS.size, int(COUNTS.sum())
    guides = None
    if with_guides:
        guides = Strands(
            points=rng.normal(size=(7, 3)).astype(np.float32),
            counts=[3, 4],
            widths=np.full(7, 0.05, np.float32),
            primvars={"clusterId": np.array([0, 1], np.int32)},
        )
    return Strands(
        points=rng.normal(scale=50.0, size=(p, 3)).astype(np.float32),
        counts=COUNTS,
        widths=rng.uniform(0.01, 0.1, p).astype(np.float32),
        primvars={
            "exampleId": np.array([0, 1, 1, 2, 0, 7], np.int32),
            "rootIndex": np.array([10, 11, 12, 13, 14, 15], np.int32),
            "clusterId": np.array([3, 3, 1, 0, 2, 2], np.int32),
            "displayColor": rng.random((s, 3)).astype(np.float32),
            "curl": rng.random(s).astype(np.float32),
            "pair": rng.integers(0, 9, (s, 2)).astype(np.int32),
        },
        metadata={
            "style": "bob",
            "seed": 42,
            "length_mm": 120.5,
            "fringe": True,
            "parts": [0.1, -0.2],
            "tags": ["short", "straight"],
            "none": None,
            "empty": [],
            "mixed": [1, "a", 2.5],
            "nested": {"ids": [1, 2, 3], "deep": {"x": "json:looks-like-a-marker"}},
        },
        guides=guides,
    )


def assert_same_strands(a: Strands, b: Strands) -> None:
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.counts, b.counts)
    np.testing.assert_array_equal(a.widths, b.widths)
    assert sorted(a.primvars) == sorted(b.primvars)
    for name in a.primvars:
        assert a.primvars[name].dtype == b.primvars[name].dtype, name
        np.testing.assert_array_equal(a.primvars[name], b.primvars[name], err_msg=name)


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_round_trip_is_exact(tmp_path, ext):
    hair = make_strands()
    path = tmp_path / f"hair{ext}"
    write_strands(hair, path)
    back = read_strands(path)
    assert_same_strands(hair, back)
    assert back.metadata == hair.metadata
    assert back.guides is not None
    assert_same_strands(
        Strands(
            hair.guides.points,
            hair.guides.counts,
            hair.guides.widths,
            {**hair.guides.primvars, "displayColor": np.tile(HAIR_COLOR, (2, 1))},
        ),
        back.guides,
    )
    assert back.guides.guides is None
    assert back.purpose is None and back.guides.purpose == "guide"


def test_a_layer_of_guide_curves_keeps_its_purpose(tmp_path):
    hair = make_strands()
    hair.guides, hair.purpose = None, "guide"
    path = tmp_path / "guides.usda"
    write_strands(hair, path)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath("/Hair/Strands")
    assert UsdGeom.Imageable(prim).GetPurposeAttr().Get() == UsdGeom.Tokens.guide
    back = read_strands(path)
    assert back.purpose == "guide"
    assert_same_strands(hair, back)
    assert back.subset([0]).purpose == "guide"


@pytest.mark.parametrize("ext", [".usdc", ".usda"])
def test_file_format_follows_extension(tmp_path, ext):
    path = tmp_path / f"hair{ext}"
    write_strands(make_strands(), path)
    head = path.read_bytes()[:8]
    assert head.startswith(b"#usda") == (ext == ".usda")
    assert head.startswith(b"PXR-USDC") == (ext == ".usdc")


def test_stage_metadata_and_attribute_types(tmp_path):
    path = tmp_path / "hair.usdc"
    write_strands(make_strands(), path)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001)
    assert stage.HasAuthoredMetadata("metersPerUnit")
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Hair")
    hair = stage.GetPrimAtPath("/Hair")
    assert hair.GetTypeName() == "Xform"
    assert Usd.ModelAPI(hair).GetKind() == "component"

    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Hair/Strands"))
    assert curves
    assert curves.GetTypeAttr().HasAuthoredValue()
    assert curves.GetTypeAttr().Get() == "linear"
    assert curves.GetWrapAttr().Get() == "nonperiodic"
    assert curves.GetPointsAttr().GetTypeName() == Sdf.ValueTypeNames.Point3fArray
    assert curves.GetWidthsInterpolation() == "vertex"
    assert curves.GetWidthsAttr().GetMetadata("interpolation") == "vertex"
    assert list(curves.GetCurveVertexCountsAttr().Get()) == COUNTS.tolist()
    extent = np.asarray(curves.GetExtentAttr().Get())
    pts = np.asarray(curves.GetPointsAttr().Get())
    assert np.all(extent[0] <= pts.min(0)) and np.all(extent[1] >= pts.max(0))

    pvs = UsdGeom.PrimvarsAPI(curves)
    expect = {
        "hairgraph:exampleId": Sdf.ValueTypeNames.IntArray,
        "hairgraph:rootIndex": Sdf.ValueTypeNames.IntArray,
        "hairgraph:clusterId": Sdf.ValueTypeNames.IntArray,
        "hairgraph:curl": Sdf.ValueTypeNames.FloatArray,
        "hairgraph:pair": Sdf.ValueTypeNames.Int2Array,
        "displayColor": Sdf.ValueTypeNames.Color3fArray,
    }
    for name, type_name in expect.items():
        pv = pvs.GetPrimvar(name)
        assert pv, name
        assert pv.GetInterpolation() == "uniform", name
        assert pv.GetTypeName() == type_name, name
        assert len(pv.Get()) == COUNTS.size

    guides = UsdGeom.BasisCurves(stage.GetPrimAtPath("/Hair/Guides"))
    assert guides and guides.GetPurposeAttr().Get() == "guide"
    assert guides.GetTypeAttr().Get() == "linear"


def test_default_widths_taper_per_strand(tmp_path):
    hair = make_strands(with_guides=False)
    hair.widths = None
    write_strands(hair, tmp_path / "h.usdc")
    widths = read_strands(tmp_path / "h.usdc").widths
    starts = np.cumsum(COUNTS) - COUNTS
    np.testing.assert_allclose(widths[starts], 0.08, rtol=1e-6)
    np.testing.assert_allclose(widths[starts + COUNTS - 1], 0.02, rtol=1e-6)
    # strand with 5 points: linear in vertex index
    np.testing.assert_allclose(widths[2:7], np.linspace(0.08, 0.02, 5), rtol=1e-6)
    np.testing.assert_allclose(default_widths([3]), [0.08, 0.05, 0.02], rtol=1e-6)


def test_display_color_from_example_labels_or_hair_colour(tmp_path):
    hair = make_strands(with_guides=False)
    del hair.primvars["displayColor"]
    write_strands(hair, tmp_path / "a.usdc")
    colors = read_strands(tmp_path / "a.usdc").primvars["displayColor"]
    np.testing.assert_allclose(colors, label_colors(hair.primvars["exampleId"]))
    assert np.allclose(colors[1], colors[2]) and not np.allclose(colors[0], colors[1])

    plain = Strands(points=hair.points, counts=hair.counts)
    write_strands(plain, tmp_path / "b.usdc")
    colors = read_strands(tmp_path / "b.usdc").primvars["displayColor"]
    np.testing.assert_allclose(colors, np.tile(HAIR_COLOR, (COUNTS.size, 1)))


def test_provenance_in_custom_layer_data(tmp_path):
    prov = {
        "node": "deform",
        "type": "Deform2D",
        "version": 3,
        "params": {"iterations": 100, "alpha_orientation": 10.0},
        "inputs": {"hair": "ab12"},
        "cache_key": "f00d",
    }
    hair = make_strands(with_guides=False)
    write_strands(hair, tmp_path / "h.usda", prov)
    got = read_provenance(tmp_path / "h.usda")
    assert got == {**prov, "hairgraphVersion": hairgraph.__version__}
    raw = Sdf.Layer.OpenAsAnonymous(str(tmp_path / "h.usda")).customLayerData["hairgraph"]
    assert raw["node"] == "deform" and raw["params"]["iterations"] == 100
    assert raw["metadata"]["style"] == "bob"
    write_strands(hair, tmp_path / "v.usda", {"hairgraphVersion": "9.9"})
    assert read_provenance(tmp_path / "v.usda")["hairgraphVersion"] == "9.9"


def test_rewrite_is_seen_and_leaves_no_temp_files(tmp_path):
    path = tmp_path / "h.usdc"
    write_strands(make_strands(seed=1), path)
    first = read_strands(path)
    second_hair = make_strands(seed=2)
    write_strands(second_hair, path)
    second = read_strands(path)
    np.testing.assert_array_equal(second.points, second_hair.points)
    assert not np.array_equal(first.points, second.points)
    assert [p.name for p in tmp_path.iterdir()] == ["h.usdc"]


def test_write_rejects_bad_strands_and_extensions(tmp_path):
    bad = Strands(points=np.zeros((5, 3)), counts=[2, 2])
    with pytest.raises(ValueError, match="sum to 4"):
        write_strands(bad, tmp_path / "bad.usdc")
    with pytest.raises(ValueError, match="extension"):
        write_strands(make_strands(), tmp_path / "bad.abc")
    wrong = make_strands()
    wrong.primvars["curl"] = np.zeros(3, np.float32)
    with pytest.raises(ValueError, match="curl"):
        write_strands(wrong, tmp_path / "bad.usdc")
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------------------
# overrides


def _points_override(path, points, counts=None):
    """An artist's override layer: ``over "Hair" { over "Strands" { points = ... } }``."""
    layer = Sdf.Layer.CreateNew(str(path))
    strands = Sdf.CreatePrimInLayer(layer, "/Hair/Strands")
    assert strands.specifier == Sdf.SpecifierOver
    attr = Sdf.AttributeSpec(strands, "points", Sdf.ValueTypeNames.Point3fArray)
    attr.default = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(points, np.float32))
    if counts is not None:
        c = Sdf.AttributeSpec(strands, "curveVertexCounts", Sdf.ValueTypeNames.IntArray)
        c.default = Vt.IntArray.FromNumpy(np.asarray(counts, np.int32))
    layer.Save()
    return path


def test_override_points_are_composed_and_base_untouched(tmp_path):
    hair = make_strands()
    base = tmp_path / "deform.usdc"
    write_strands(hair, base)
    before = base.read_bytes()
    moved = hair.points + np.float32(5.0)
    over = _points_override(tmp_path / "over.usda", moved)
    got = read_strands(base, overrides=[over])
    np.testing.assert_array_equal(got.points, moved)
    np.testing.assert_array_equal(got.widths, hair.widths)
    np.testing.assert_array_equal(got.primvars["rootIndex"], hair.primvars["rootIndex"])
    assert got.metadata == hair.metadata
    assert base.read_bytes() == before
    np.testing.assert_array_equal(read_strands(base).points, hair.points)


def test_first_override_wins(tmp_path):
    hair = make_strands()
    base = tmp_path / "n.usdc"
    write_strands(hair, base)
    a = _points_override(tmp_path / "a.usda", hair.points + 1)
    b = _points_override(tmp_path / "b.usda", hair.points + 2)
    np.testing.assert_array_equal(read_strands(base, [a, b]).points, hair.points + 1)
    np.testing.assert_array_equal(read_strands(base, [b, a]).points, hair.points + 2)


def test_override_of_widths_text_layer(tmp_path):
    hair = make_strands(with_guides=False)
    base = tmp_path / "n.usdc"
    write_strands(hair, base)
    p = int(COUNTS.sum())
    text = (
        '#usda 1.0\nover "Hair" {\n over "Strands" {\n'
        f"  float[] widths = [{', '.join(['0.5'] * p)}]\n }}\n}}\n"
    )
    (tmp_path / "w.usda").write_text(text)
    np.testing.assert_allclose(read_strands(base, [tmp_path / "w.usda"]).widths, 0.5)


def test_override_with_new_counts_and_points(tmp_path):
    hair = make_strands(with_guides=False)
    base = tmp_path / "n.usdc"
    write_strands(hair, base)
    keep = hair.subset(np.arange(COUNTS.size))  # same number of curves, fewer points
    counts = np.full(COUNTS.size, 2, np.int32)
    points = np.arange(COUNTS.size * 2 * 3, dtype=np.float32).reshape(-1, 3)
    over = _points_override(tmp_path / "o.usda", points, counts)
    with pytest.warns(UserWarning, match="widths"):
        got = read_strands(base, [over])
    np.testing.assert_array_equal(got.counts, counts)
    np.testing.assert_array_equal(got.points, points)
    assert got.widths is None  # the stale per-vertex widths no longer fit
    np.testing.assert_array_equal(got.primvars["exampleId"], keep.primvars["exampleId"])


def test_missing_override_is_an_error(tmp_path):
    write_strands(make_strands(), tmp_path / "n.usdc")
    with pytest.raises(LayerError, match="nope.usda.*override layer file not found"):
        read_strands(tmp_path / "n.usdc", [tmp_path / "nope.usda"])


# ------------------------------------------------------------------------------------------
# foreign files and errors


def test_foreign_centimetre_z_up_file_is_converted(tmp_path):
    path = tmp_path / "foreign.usda"
    path.write_text(
        """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 0.01
    upAxis = "Z"
)
def Xform "World" {
    def Scope "groom" {
        def BasisCurves "guides" (
        ) {
            uniform token purpose = "guide"
            uniform token type = "linear"
            int[] curveVertexCounts = [2]
            point3f[] points = [(9, 9, 9), (9, 9, 8)]
        }
        def BasisCurves "curves" {
            uniform token type = "linear"
            int[] curveVertexCounts = [2, 3]
            point3f[] points = [(1, 2, 3), (1, 2, 4), (0, 0, 0), (0, 1, 0), (0, 1, 1)]
            float[] widths = [0.1] (interpolation = "constant")
            color3f[] primvars:displayColor = [(1, 0, 0), (0, 1, 0)] (interpolation = "uniform")
        }
    }
}
"""
    )
    got = read_strands(path)
    # cm -> mm (x10) and Z-up -> Y-up: (x, y, z) -> (x, z, -y)
    expect = np.array([(1, 3, -2), (1, 4, -2), (0, 0, 0), (0, 0, -1), (0, 1, -1)]) * 10.0
    np.testing.assert_allclose(got.points, expect, atol=1e-5)
    np.testing.assert_array_equal(got.counts, [2, 3])
    np.testing.assert_allclose(got.widths, np.full(5, 1.0), rtol=1e-6)
    np.testing.assert_array_equal(got.primvars["displayColor"], [(1, 0, 0), (0, 1, 0)])
    assert got.metadata == {}


def test_foreign_curves_anywhere_with_transform(tmp_path):
    path = tmp_path / "loose.usda"
    path.write_text(
        """#usda 1.0
(
    metersPerUnit = 0.001
)
def Xform "A" {
    double3 xformOp:translate = (10, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    def BasisCurves "c" {
        uniform token type = "linear"
        int[] curveVertexCounts = [2]
        point3f[] points = [(0, 0, 0), (0, 5, 0)]
    }
}
"""
    )
    got = read_strands(path)
    np.testing.assert_allclose(got.points, [(10, 0, 0), (10, 5, 0)])
    assert got.widths is None


def _curves_layer(tmp_path, name, counts, points):
    text = (
        '#usda 1.0\n(\n defaultPrim = "Hair"\n metersPerUnit = 0.001\n upAxis = "Y"\n)\n'
        'def Xform "Hair" {\n def BasisCurves "Strands" {\n'
        '  uniform token type = "linear"\n'
        f"  int[] curveVertexCounts = {counts}\n  point3f[] points = {points}\n }}\n}}\n"
    )
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("counts", "points", "match"),
    [
        ("[2, 2]", "[(0,0,0), (1,1,1), (2,2,2)]", "sum to 4 but there are 3 points"),
        ("[2]", "[(0,0,0), (nan,1,1)]", "NaN"),
        ("[1, 2]", "[(0,0,0), (1,1,1), (2,2,2)]", "fewer than 2 points"),
    ],
)
def test_corrupt_curves_raise(tmp_path, counts, points, match):
    path = _curves_layer(tmp_path, "bad.usda", counts, points)
    with pytest.raises(LayerError, match=match) as info:
        read_strands(path)
    assert "bad.usda" in str(info.value)


def test_file_errors_name_the_file(tmp_path):
    with pytest.raises(LayerError, match=r"missing\.usdc: layer file not found"):
        read_strands(tmp_path / "missing.usdc")
    (tmp_path / "hair.abc").write_bytes(b"Ogawa\x00\x01")
    with pytest.raises(LayerError, match=r"hair\.abc: not a USD file.*Alembic"):
        read_strands(tmp_path / "hair.abc")
    (tmp_path / "junk.usda").write_text("this is not usd {")
    with pytest.raises(LayerError, match=r"junk\.usda: not a readable USD layer"):
        read_strands(tmp_path / "junk.usda")
    (tmp_path / "junk.usdc").write_bytes(b"\x00" * 10)
    with pytest.raises(LayerError, match=r"junk\.usdc"):
        read_strands(tmp_path / "junk.usdc")
    (tmp_path / "empty.usda").write_text('#usda 1.0\ndef Xform "Hair" {}\n')
    with pytest.raises(LayerError, match=r"empty\.usda: no BasisCurves"):
        read_strands(tmp_path / "empty.usda")
    assert issubclass(LayerError, ValueError)


# ------------------------------------------------------------------------------------------
# dependencies


def test_layer_dependencies_finds_sublayers_and_references(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    write_strands(make_strands(), sub / "base.usdc")
    (sub / "inner.usda").write_text("#usda 1.0\n")
    (tmp_path / "mid.usda").write_text('#usda 1.0\n(\n subLayers = [@./sub/inner.usda@]\n)\n')
    (tmp_path / "over.usda").write_text(
        "#usda 1.0\n(\n subLayers = [@./mid.usda@]\n)\n"
        'over "Hair" (references = @./sub/base.usdc@</Hair>) {}\n'
    )
    deps = layer_dependencies(tmp_path / "over.usda")
    assert deps[0] == (tmp_path / "over.usda").resolve()
    assert set(deps[1:]) == {
        (tmp_path / "mid.usda").resolve(),
        (sub / "inner.usda").resolve(),
        (sub / "base.usdc").resolve(),
    }
    assert all(p.is_absolute() for p in deps)
    assert layer_dependencies(sub / "inner.usda") == [(sub / "inner.usda").resolve()]


def test_layer_dependencies_missing(tmp_path):
    (tmp_path / "o.usda").write_text('#usda 1.0\n(\n subLayers = [@./gone.usda@]\n)\n')
    with pytest.raises(LayerError, match="gone.usda"):
        layer_dependencies(tmp_path / "o.usda")
    with pytest.raises(LayerError, match="not found"):
        layer_dependencies(tmp_path / "absent.usda")


# ------------------------------------------------------------------------------------------
# meshes


def _quad_grid():
    """A 3x2-quad grid in the x-y plane: 12 vertices, 6 quads."""
    ys, xs = np.mgrid[0:3, 0:4]
    points = np.stack([xs.ravel(), ys.ravel(), np.zeros(12)], 1).astype(np.float32) * 10
    quads = []
    for j in range(2):
        for i in range(3):
            a = j * 4 + i
            quads.append([a, a + 1, a + 5, a + 4])
    return points, np.array(quads, np.int32)


def test_mesh_round_trip_triangles(tmp_path):
    rng = np.random.default_rng(3)
    points = rng.normal(size=(6, 3)).astype(np.float32)
    faces = np.array([[0, 1, 2], [0, 2, 3], [3, 4, 5], [1, 4, 5]], np.int32)
    uv = rng.random((6, 2)).astype(np.float32)
    region = np.array([1.0, 2.0, 3.0, 4.0], np.float32)
    path = tmp_path / "head.usdc"
    write_mesh(
        path,
        points,
        faces,
        primvars={"st": uv, "region": region},
        face_sets={"scalp": np.array([0, 2])},
        provenance={"node": "head"},
    )
    got = read_mesh(path)
    np.testing.assert_array_equal(got["points"], points)
    np.testing.assert_array_equal(got["faces"], faces)
    assert got["faces"].dtype == np.int32 and got["points"].dtype == np.float32
    np.testing.assert_array_equal(got["uvs"], uv)
    assert got["uv_interpolation"] == "vertex"
    np.testing.assert_array_equal(got["face_sets"]["scalp"], [0, 2])
    np.testing.assert_array_equal(got["primvars"]["region"], region)
    assert got["metadata"]["node"] == "head"

    stage = Usd.Stage.Open(str(path))
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Head")
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.001)
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Mesh"))
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
    assert UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").GetTypeName() == "texCoord2f[]"
    assert UsdGeom.PrimvarsAPI(mesh).GetPrimvar("region").GetInterpolation() == "uniform"
    subset = UsdGeom.Subset(stage.GetPrimAtPath("/Head/Mesh/scalp"))
    assert subset.GetElementTypeAttr().Get() == "face"


def test_mesh_quads_are_fan_triangulated(tmp_path):
    points, quads = _quad_grid()
    write_mesh(tmp_path / "cards.usda", points, quads, prim_name="Cards",
               face_sets={"left": np.array([0, 3])})
    got = read_mesh(tmp_path / "cards.usda")
    assert got["faces"].shape == (12, 3)
    np.testing.assert_array_equal(got["faces"][0], quads[0, [0, 1, 2]])
    np.testing.assert_array_equal(got["faces"][1], quads[0, [0, 2, 3]])
    # triangles of quads 0 and 3
    np.testing.assert_array_equal(got["face_sets"]["left"], [0, 1, 6, 7])
    stage = Usd.Stage.Open(str(tmp_path / "cards.usda"))
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Cards")


def test_mesh_face_varying_uvs_and_z_up(tmp_path):
    path = tmp_path / "m.usda"
    path.write_text(
        """#usda 1.0
(
    metersPerUnit = 0.01
    upAxis = "Z"
)
def Mesh "quad" {
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "faceVarying")
}
"""
    )
    got = read_mesh(path)
    np.testing.assert_allclose(got["points"][2], [10, 0, -10])
    assert got["uv_interpolation"] == "faceVarying"
    np.testing.assert_array_equal(got["uv_faces"], [[0, 1, 2], [0, 2, 3]])
    np.testing.assert_allclose(got["uvs"][got["uv_faces"][1, 2]], [0, 1])


def test_mesh_errors(tmp_path):
    with pytest.raises(ValueError, match="outside"):
        write_mesh(tmp_path / "m.usdc", np.zeros((3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(LayerError, match="no Mesh"):
        write_strands(make_strands(), tmp_path / "h.usdc")
        read_mesh(tmp_path / "h.usdc")


# ------------------------------------------------------------------------------------------
# palette


def test_label_colors_deterministic_and_distinct():
    labels = np.arange(60)
    colors = label_colors(labels)
    assert colors.shape == (60, 3) and colors.dtype == np.float32
    np.testing.assert_array_equal(colors, label_colors(labels))
    np.testing.assert_array_equal(colors[:20], PALETTE)
    assert np.all((colors >= 0) & (colors <= 1))
    d = np.linalg.norm(colors[:, None] - colors[None], axis=-1)
    np.fill_diagonal(d, 1.0)
    assert d[:20, :20].min() > 0.1
    assert d.min() > 0.01
    np.testing.assert_array_equal(label_colors([-1, 3, 3]), [UNLABELLED, PALETTE[3], PALETTE[3]])
