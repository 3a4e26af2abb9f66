"""The Deform2D node in a real graph: 334 straight strands (16 samples) from every 30th
standard root, a turned weak-perspective camera and a map of one constant angle; roots behind
the standard head must not move. The strands, Deform2D and the test read one stored copy of
the standard geometry (building it is most of the fixture's time)."""

import json
from pathlib import Path
from textwrap import dedent
from types import SimpleNamespace

import numpy as np
import pytest

from hairgraph import cli
from hairgraph.artifacts import artifact_type
from hairgraph.cache import Cache
from hairgraph.errors import DataError
from hairgraph.hair.camera import head_depth_buffer, visible_points
from hairgraph.hair.orientation2d import OrientationMap
from hairgraph.node import Context
from hairgraph.standard import load_standard, standard_geometry
from hairgraph.testing import check_node_type
from hairgraph.usd_io import read_strands
from hairgraph.validation import validate_layer

from helpers import cook_graph, cook_more

SIZE, ANGLE = 256, 45.0  # image size (px), the map's angle (deg from +u toward +v)

FIXTURE_NODES = '''
import numpy as np

from hairgraph.hair.orientation2d import OrientationMap
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


class DfScalpStrands(Node):
    """Straight strands from every `every`-th standard root, out and down (test data)."""

    outputs = [Output("hair", "Strands", "the strands")]
    params = [Param("every", "int", default=30, doc="root stride"),
              Param("samples", "int", default=16, doc="points per strand")]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.standard import load_standard, standard_geometry
        from hairgraph.strands import Strands

        _, roots, _ = load_standard(standard_geometry(ctx))
        index = np.arange(0, len(roots.positions), ctx.params["every"])
        d = roots.normals[index] + np.array([0.0, -1.5, 0.0])
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t = np.arange(ctx.params["samples"])[None, :, None] * 3.0
        points = roots.positions[index][:, None] + t * d[:, None]
        return {"hair": Strands.from_fixed(points, primvars={
            "rootIndex": index.astype(np.int32), "exampleId": (index % 3).astype(np.int32)},
            widths=np.full(points.shape[:2], 0.08))}


class DfConstantMap(Node):
    """An orientation map of one angle over the camera's image (test data)."""

    inputs = [Input("camera", "Camera", "the camera whose image size the map has")]
    outputs = [Output("map", "OrientationMap", "the map")]
    params = [Param("angle", "float", default=0.0, unit="deg", doc="the map's angle")]

    def compute(self, ctx: Context) -> dict:
        cam = ctx.inputs["camera"]
        shape = (cam.height, cam.width)
        theta = np.full(shape, np.radians(ctx.params["angle"]) % np.pi, np.float32)
        return {"map": OrientationMap(theta=theta, confidence=np.ones(shape, np.float32),
                                      mask=np.ones(shape, bool))}
'''

GRAPH = f"""
hairgraph: 1
name: deform
nodes:
  hair: {{type: DfScalpStrands}}
  camera: {{type: ManualCamera, params: {{width: {SIZE}, height: {SIZE}, yaw: 60.0}}}}
  map: {{type: DfConstantMap, inputs: {{camera: camera}}, params: {{angle: {ANGLE}}}}}
  deform: {{type: Deform2D, inputs: {{hair: hair, map: map, camera: camera}}}}
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("deform2d")
    cooked = cook_graph(tmp, GRAPH, FIXTURE_NODES)
    out, files, graph = cooked.out, cooked.files, cooked.graph
    cache = Cache(tmp / "cache")
    camera = artifact_type("Camera").read(files["camera"]["camera"], [])
    ctx = Context(node="test", inputs={}, params={}, workdir=tmp, memo_store=cache.memo_store())
    head, _, _ = load_standard(standard_geometry(ctx))
    return SimpleNamespace(
        tmp=tmp, out=out, files=files, graph=graph, camera=camera, cache=cache,
        before=read_strands(files["hair"]["hair"]), after=read_strands(files["deform"]["hair"]),
        report=json.loads((out / "deform.report.json").read_text()),
        zbuf=head_depth_buffer(camera, head.vertices, head.faces))


def deform_type(run):
    return run.graph.nodes["deform"].type


def compute(run, inputs, **params):
    """Cook Deform2D directly with the defaults plus ``params``."""
    node_type = deform_type(run)
    values = {p.name: p.default for p in node_type.params}
    values.update(params)
    work = run.tmp / f"direct-{len(list(run.tmp.glob('direct-*')))}"
    work.mkdir()
    ctx = Context(node="direct", inputs=inputs, params=values, workdir=work,
                  memo_store=run.cache.memo_store())
    return node_type().compute(ctx)


def map_of(shape, angle=ANGLE):
    theta = np.full(shape, np.radians(angle), np.float32)
    return OrientationMap(theta=theta, confidence=np.ones(shape, np.float32),
                          mask=np.ones(shape, bool))


def angle_errors(camera, points):
    """(S,) mean angle (deg) of each strand's projected segments to the map's angle."""
    uv = camera.project(points.astype(np.float64))[0]
    o = np.diff(uv, axis=1)
    d = np.mod(np.arctan2(o[..., 1], o[..., 0]) - np.radians(ANGLE), np.pi)
    return np.degrees(np.minimum(d, np.pi - d)).mean(axis=1)


def test_strands_with_visible_roots_are_deformed_and_flagged(run):
    flag = run.after.primvars["deformed"]
    assert flag.dtype == bool and flag.shape == (run.after.num_strands,)
    roots = run.before.fixed_points()[:, 0]
    np.testing.assert_array_equal(flag, visible_points(run.camera, roots, run.zbuf, 2.0))
    assert 0.2 < flag.mean() < 0.9  # the turned head hides part of the scalp
    assert run.report["deformed"] == run.report["visible_roots"] == flag.sum()
    assert run.report["strands"] == run.before.num_strands == 334
    assert run.report["samples"] == 16


def test_hidden_strands_keep_their_points_and_visible_ones_follow_the_map(run):
    flag = run.after.primvars["deformed"]
    before, after = run.before.fixed_points(), run.after.fixed_points()
    np.testing.assert_array_equal(after[~flag], before[~flag])
    np.testing.assert_array_equal(after[:, 0], before[:, 0])  # no root moves
    err0, err1 = angle_errors(run.camera, before[flag]), angle_errors(run.camera, after[flag])
    assert err0.mean() > 40.0 and err1.mean() < 0.25 * err0.mean()
    # The strands are straight: those that start within 70° of the map align with it, those
    # more than 75° across it (max_angle) are ignored and, straight, stay exactly as they are.
    near, across = err0 < 70.0, err0 > 75.5
    assert near.sum() >= 20 and across.sum() >= 20
    assert err1[near].max() < 1.0
    np.testing.assert_allclose(after[flag][across], before[flag][across], atol=1e-3)
    assert run.report["error_after_deg"] == pytest.approx(err1.mean(), abs=0.5)
    assert run.report["error_before_deg"] == pytest.approx(err0.mean(), abs=0.5)


def test_every_sample_keeps_its_depth(run):
    depth0 = run.camera.project(run.before.fixed_points().astype(np.float64))[1]
    depth1 = run.camera.project(run.after.fixed_points().astype(np.float64))[1]
    np.testing.assert_allclose(depth1, depth0, atol=2e-3)


def test_primvars_and_widths_are_kept(run):
    for name, values in run.before.primvars.items():
        np.testing.assert_array_equal(run.after.primvars[name], values)
    np.testing.assert_array_equal(run.after.counts, run.before.counts)
    np.testing.assert_allclose(run.after.widths, run.before.widths)


def test_the_layer_validates(run):
    assert validate_layer(run.files["deform"]["hair"]) == []


def test_a_map_of_another_size_is_a_data_error(run):
    inputs = {"hair": run.before, "camera": run.camera, "map": map_of((SIZE, SIZE + 8))}
    with pytest.raises(DataError) as exc:
        compute(run, inputs)
    assert exc.value.field == "inputs.map" and "264x256" in str(exc.value)


def test_strands_of_different_lengths_are_a_data_error(run):
    ragged = run.before.subset(np.arange(2))
    ragged.counts = np.array([15, 17], np.int32)
    with pytest.raises(DataError) as exc:
        compute(run, {"hair": ragged, "camera": run.camera, "map": map_of((SIZE, SIZE))})
    assert exc.value.field == "inputs.hair"


def test_no_strands_cook_to_no_strands(run):
    from hairgraph.strands import Strands

    empty = Strands(points=np.zeros((0, 3)), counts=np.zeros(0))
    out = compute(run, {"hair": empty, "camera": run.camera, "map": map_of((SIZE, SIZE))})
    assert out["hair"].num_strands == 0 and out["hair"].primvars["deformed"].shape == (0,)
    report = json.loads((run.tmp / f"direct-{len(list(run.tmp.glob('direct-*'))) - 1}"
                         / "report.json").read_text())
    assert report["deformed"] == 0 and report["error_after_deg"] is None


def test_a_direct_cook_matches_the_graph_and_the_anchor_changes_it(run):
    inputs = {"hair": run.before, "camera": run.camera, "map": map_of((SIZE, SIZE))}
    again = compute(run, inputs)["hair"]
    np.testing.assert_allclose(again.points, run.after.points, atol=1e-4)
    anchored = compute(run, inputs, anchor="initial")["hair"]
    np.testing.assert_array_equal(anchored.primvars["deformed"], run.after.primvars["deformed"])
    assert np.abs(anchored.points - run.after.points).max() > 1.0


def head_only_database(folder: Path, vertices, faces, built_on: str | None) -> Path:
    """A database folder holding only what Deform2D reads of one: the manifest (built on
    ``built_on``, a head description, or the standard head) and the head mesh."""
    from hairgraph.database import FORMAT, MANIFEST
    from hairgraph.usd_io import write_mesh

    folder.mkdir()
    write_mesh(folder / "head.usdc", vertices, faces, prim_name="Head")
    (folder / MANIFEST).write_text(json.dumps({
        "hairgraph_database": FORMAT, "build": {"head": built_on, "mirror": False},
        "head": "head.usdc", "examples": []}))
    return folder


@pytest.fixture(scope="module")
def databases(run):
    """The standard head's database, and one built on a custom head 10 % larger."""
    ctx = Context(node="test", inputs={}, params={}, workdir=run.tmp,
                  memo_store=run.cache.memo_store())
    head, _, _ = load_standard(standard_geometry(ctx))
    return SimpleNamespace(
        standard=head_only_database(run.tmp / "standard.database", head.vertices, head.faces,
                                    None),
        studio=head_only_database(run.tmp / "studio.database", head.vertices * 1.1,
                                  head.faces, "studio/head.json"))


def test_the_database_input_gives_the_head_and_every_field_is_kept(run, databases):
    """With the standard head's database the strands see the same head as without one;
    guides, the USD purpose and the metadata of the input survive."""
    from dataclasses import replace

    from hairgraph.database import Database

    hair = replace(run.before, purpose="guide", guides=run.before.subset(np.arange(3)),
                   metadata={**run.before.metadata, "artist": "test"})
    inputs = {"hair": hair, "camera": run.camera, "map": map_of((SIZE, SIZE)),
              "database": Database(databases.standard)}
    out = compute(run, inputs)["hair"]
    np.testing.assert_array_equal(out.primvars["deformed"], run.after.primvars["deformed"])
    np.testing.assert_allclose(out.points, run.after.points, atol=1e-4)
    assert out.purpose == "guide" and out.guides is hair.guides
    assert out.metadata == hair.metadata and out.metadata is not hair.metadata


def test_a_camera_posed_on_another_head_than_the_databases_is_refused(run, databases):
    """The camera on the standard head, the database on a custom one: one line naming the
    node, inputs.camera and both heads."""
    from hairgraph.database import Database

    with pytest.raises(DataError) as exc:
        cook_more(run.tmp, GRAPH, (
            f"  db: {{type: OpenDatabase, params: {{path: {databases.studio}}}}}\n"
            "  deform_db: {type: Deform2D, inputs: {hair: hair, map: map, camera: camera, "
            "database: db}}\n"), "deform_db", "other_head")
    message, digest = str(exc.value), Database(databases.studio).head_id().digest
    assert "\n" not in message and exc.value.field == "inputs.camera"
    graph = run.tmp / "other_head.yaml"
    lines = graph.read_text().splitlines()
    line = lines.index(next(x for x in lines if x.startswith("  deform_db:"))) + 1
    assert message.startswith(f"{graph}:{line}: node 'deform_db': inputs.camera: the camera "
                              "was posed on head "
                              "'standard' but the database was built on head "
                              f"'studio/head.json ({digest})'"), message


def test_validate_rejects_a_head_and_a_database(run):
    with pytest.raises(DataError) as exc:
        deform_type(run).validate({"head": "h.json"}, {"database": "Database"})
    assert exc.value.field == "params.head"
    deform_type(run).validate({"head": None}, {"database": "Database"})


@pytest.mark.parametrize("param,value", [("iterations", 0), ("alpha_orientation", -1.0),
                                         ("max_angle", 120.0), ("anchor", "tip")])
def test_check_rejects_bad_params_in_one_line(run, tmp_path, capsys, param, value):
    graph = tmp_path / "g.yaml"
    graph.write_text(dedent(f"""
        hairgraph: 1
        nodes:
          hair: {{type: GenerateStyle, params: {{style: bob_chin, roots: 300}}}}
          camera: {{type: ManualCamera}}
          orient: {{type: OrientationMap, inputs: {{image: photo.image}}}}
          photo: {{type: RenderPhoto, inputs: {{hair: hair, camera: camera}}}}
          deform:
            type: Deform2D
            inputs: {{hair: hair, map: orient.map, camera: camera}}
            params: {{{param}: {json.dumps(value)}}}
    """).lstrip())
    assert cli.main(["check", str(graph)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"node 'deform': params.{param}" in err[0], err


def test_node_contract(run):
    assert check_node_type(deform_type(run)) == []
    assert Path(run.files["deform"]["hair"]).suffix == ".usdc"
