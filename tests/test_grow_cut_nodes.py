"""The Grow and Cut nodes in a real graph: a tiny database (one style, 400 roots, 16 samples,
4 mm fields), Grow through one example's own field, with and without labels, and Cut to a
mask covering the upper part of the projection, with length variation."""

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hairgraph.artifacts import artifact_type
from hairgraph.cache import Cache
from hairgraph.database import Database
from hairgraph.errors import DataError
from hairgraph.hair.camera import head_depth_buffer, visible_points
from hairgraph.hair.grow import mean_closest_point_distance
from hairgraph.hair.head import head_sdf_grid
from hairgraph.hair.resample import arc_lengths, fixed_strand_lengths
from hairgraph.node import Context
from hairgraph.palette import HAIR_COLOR, label_colors
from hairgraph.testing import check_node_type
from hairgraph.usd_io import read_strands
from hairgraph.validation import validate_layer

from helpers import cook_graph, cook_more

ROOTS, SAMPLES = 400, 16
SIZE, EDGE_Y = 256, -40.0  # image size (px); the mask keeps the hair above y = -40 mm

#: Test-only node types, loaded from a temporary folder (keeps the shared fixtures untouched).
FIXTURE_NODES = '''
import numpy as np

from hairgraph.artifacts.labels import Label, Labels
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


class GcExampleField(Node):
    """One database example's own field, as a Field3D (test data)."""

    inputs = [Input("database", "Database", "the database")]
    outputs = [Output("field", "Field3D", "example `index`'s field")]
    params = [Param("index", "int", default=0, minimum=0, doc="the example")]

    def compute(self, ctx: Context) -> dict:
        return {"field": ctx.inputs["database"].field(ctx.params["index"])}


class GcSplitLabels(Node):
    """Two labels on the field's grid: example 0 for x < 0, example 3 for x > 0 (test data)."""

    inputs = [Input("field", "Field3D", "the field whose grid the labels use")]
    outputs = [Output("labels", "Labels", "the labels")]

    def compute(self, ctx: Context) -> dict:
        grid = ctx.inputs["field"].grid
        x = grid.axis_coords(0)[:, None, None]
        volume = np.broadcast_to(np.where(x < 0, 0, 1), grid.shape).astype(np.int16).copy()
        volume[:, :, : grid.shape[2] // 4] = -1  # some voxels are not sites
        table = [Label("a", 0, 10, 0), Label("b", 3, 20, 1)]
        return {"labels": Labels(grid=grid, volume=volume, table=table)}


class GcUpperMask(Node):
    """A mask of the image rows above frame-H height `y` (test data)."""

    inputs = [Input("camera", "Camera", "the camera")]
    outputs = [Output("mask", "Mask", "the mask")]
    params = [Param("y", "float", default=0.0, doc="height of the edge, mm")]

    def compute(self, ctx: Context) -> dict:
        cam = ctx.inputs["camera"]
        v_edge = cam.project(np.array([[0.0, ctx.params["y"], 0.0]]))[0][0, 1]
        mask = np.zeros((cam.height, cam.width), bool)
        mask[: int(np.floor(v_edge)) + 1] = True
        return {"mask": mask}
'''

GRAPH = f"""
hairgraph: 1
name: grow_cut
nodes:
  styles:
    type: GenerateExamples
    params: {{styles: bob_chin, roots: {ROOTS}, samples: {SAMPLES}, workers: 1}}
  database:
    type: BuildDatabase
    inputs: {{examples: styles}}
    params: {{grid: 4.0, roots: {ROOTS}, samples: {SAMPLES}, mirror: false, regrow: always,
              workers: 1, contact_sheet: false}}
  field: {{type: GcExampleField, inputs: {{database: database}}}}
  labels: {{type: GcSplitLabels, inputs: {{field: field}}}}
  grow: {{type: Grow, inputs: {{field: field, database: database}}, params: {{samples: {SAMPLES}}}}}
  grow_labelled:  # the labels' example 3 is not in the database: no example lengths
    type: Grow
    inputs: {{field: field, database: database, labels: labels}}
    params: {{samples: {SAMPLES}, length_limit: fixed, own_strands: regrow}}
  camera: {{type: ManualCamera, params: {{width: {SIZE}, height: {SIZE}}}}}
  mask: {{type: GcUpperMask, inputs: {{camera: camera}}, params: {{y: {EDGE_Y}}}}}
  cut:
    type: Cut
    inputs: {{hair: grow_labelled, camera: camera, mask: mask, database: database}}
  vary:
    type: Cut
    inputs: {{hair: grow, camera: camera}}
    params: {{length_variation: 0.1, seed: 7}}
"""


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("grow_cut")
    cooked = cook_graph(tmp, GRAPH, FIXTURE_NODES)
    out, files = cooked.out, cooked.files
    db = Database(files["database"]["database"])
    mesh = db.head_mesh()
    sdf = head_sdf_grid(SimpleNamespace(vertices=mesh["points"], faces=mesh["faces"]), 2.0)
    return SimpleNamespace(tmp=tmp, out=out, files=files, db=db, sdf=sdf, graph=cooked.graph,
                           cooker=cooked.cooker, cache=Cache(tmp / "cache"))


def read(run, node):
    return read_strands(run.files[node]["hair"])


def report(run, node):
    return json.loads((run.out / f"{node}.report.json").read_text())


def compute(run, node_type, inputs, like=None, **params):
    """Cook ``node_type`` directly (outside the graph) with the defaults plus ``params``;
    ``like`` names a graph node whose input keys to reuse (its memo pieces are found)."""
    values = {p.name: p.default for p in node_type.params}
    values.update(params)
    work = run.tmp / f"direct-{node_type.name}-{len(list(run.tmp.glob('direct-*')))}"
    work.mkdir()
    keys = run.cooker.input_keys(run.graph.nodes[like]) if like else {}
    ctx = Context(node="direct", inputs=inputs, params=values, workdir=work, input_keys=keys,
                  memo_store=run.cache.memo_store(),
                  memo_prefix={"type": node_type.name, "version": node_type.version})
    out = node_type().compute(ctx)
    return out, json.loads((work / "report.json").read_text())


def head_depth(run, cam):
    mesh = run.db.head_mesh()
    return head_depth_buffer(cam, mesh["points"], mesh["faces"])


def camera(run):
    from hairgraph.artifacts import artifact_type

    return artifact_type("Camera").read(run.files["camera"]["camera"], [])


def node_types(run):
    return run.graph.nodes["grow"].type, run.graph.nodes["cut"].type


# --------------------------------------------------------------------------------------------
# Grow
# --------------------------------------------------------------------------------------------


def test_grow_reproduces_the_examples_regrowth(run):
    hair = read(run, "grow")
    x, valid = hair.to_fixed(ROOTS)
    x0, valid0 = run.db.strands(0)
    assert hair.counts.tolist() == [SAMPLES] * hair.num_strands
    assert np.mean(valid == valid0) > 0.97
    d = mean_closest_point_distance(x[valid], x0[valid0], symmetric=True)
    assert d < 0.25, d  # mm (measured 0.07): the field went through one more int8 round trip
    rep = report(run, "grow")
    assert rep["strands_grown"] == ROOTS and rep["valid"] == hair.num_strands
    # The report gives the grown polylines' lengths: 16 samples cut corners a little.
    assert rep["mean_length_mm"] == pytest.approx(arc_lengths(x[valid])[:, -1].mean(), rel=0.02)
    assert rep["seconds"] > 0 and not rep["labelled"]


def test_grown_strands_stay_outside_the_head(run):
    for node in ("grow", "grow_labelled", "cut", "vary"):
        d, _ = run.sdf.sample(read(run, node).points)
        assert d.min() >= -1.0, (node, d.min())


def test_grow_primvars_without_and_with_labels(run):
    plain = read(run, "grow")
    assert (plain.primvars["exampleId"] == -1).all()
    np.testing.assert_allclose(plain.primvars["displayColor"], np.broadcast_to(
        HAIR_COLOR, (plain.num_strands, 3)), atol=1e-6)
    labelled = read(run, "grow_labelled")
    np.testing.assert_array_equal(labelled.primvars["rootIndex"], plain.primvars["rootIndex"])
    roots = run.db.roots().positions[labelled.primvars["rootIndex"]]
    example = labelled.primvars["exampleId"]
    side = np.abs(roots[:, 0]) > 4.0  # clear of the x = 0 voxel boundary
    np.testing.assert_array_equal(example[side], np.where(roots[side, 0] < 0, 0, 3))
    np.testing.assert_array_equal(labelled.primvars["labelId"][side], (roots[side, 0] > 0))
    np.testing.assert_allclose(labelled.primvars["displayColor"], label_colors(example),
                               atol=1e-6)
    assert report(run, "grow_labelled")["labelled"]


def test_grow_preview_takes_every_fifth_root(run):
    grow, _ = node_types(run)
    # The field as the graph's grow node read it: Field3D is written lossily (int8).
    field = artifact_type("Field3D").read(run.files["field"]["field"], [])
    out, rep = compute(run, grow, {"field": field, "database": run.db}, like="grow",
                       samples=SAMPLES, preview=True)
    assert rep["strands_grown"] == ROOTS // 5
    index = out["hair"].primvars["rootIndex"]
    assert (index % 5 == 0).all() and out["hair"].num_strands == rep["valid"]
    full = read(run, "grow")
    x, valid = full.to_fixed(ROOTS)
    np.testing.assert_allclose(out["hair"].fixed_points(), x[index], atol=1e-4)


def test_example_length_limits_known_answer():
    from hairgraph_nodes.grow import example_length_limits

    lengths = {0: np.array([10.0, 0.0, 30.0]), 1: np.array([5.0, 6.0, 0.0])}
    limit = example_length_limits(lengths.__getitem__, np.array([0, 0, 1, 1, -1]),
                                  np.array([0, 1, 1, 2, 0]), 25.0)
    # own strand x 1.05; bald root: the example's longest x 1.05 (capped); no label: the cap
    np.testing.assert_allclose(limit, [10.5, 25.0, 6.3, 6.3, 25.0])


def test_labelled_strands_grow_no_longer_than_their_examples(run):
    """length_limit examples (the default): a strand grows at most 5 % longer than its
    label's example's strand at the same root. In a hair volume wider than the example's (as
    a combined field's is), fixed lets them grow on."""
    from scipy.ndimage import binary_dilation

    from hairgraph.artifacts.labels import Label, Labels
    from hairgraph.hair.field import OrientationField

    grow, _ = node_types(run)
    f = artifact_type("Field3D").read(run.files["field"]["field"], [])
    wide = binary_dilation(f.occupancy, iterations=3) & (np.linalg.norm(f.direction, axis=-1)
                                                         > 0.5)
    field = OrientationField(f.grid, f.direction, wide, f.known, f.coherence)
    labels = Labels(grid=f.grid, volume=np.zeros(f.grid.shape, np.int16),
                    table=[Label("a", 0, 10, 0)])
    inputs = {"field": field, "database": run.db, "labels": labels}
    limited, _ = compute(run, grow, inputs, like="grow_labelled", samples=SAMPLES,
                         length_limit="examples", own_strands="regrow")
    fixed, _ = compute(run, grow, inputs, like="grow_labelled", samples=SAMPLES,
                       length_limit="fixed", own_strands="regrow")
    own = fixed_strand_lengths(*run.db.strands(0))
    root = limited["hair"].primvars["rootIndex"]
    assert (limited["hair"].primvars["exampleId"] == 0).all() and (own[root] > 0).all()
    grown = arc_lengths(limited["hair"].fixed_points())[:, -1]
    assert np.all(grown <= 1.05 * own[root] + 1e-3)
    x, valid = fixed["hair"].to_fixed(ROOTS)
    free = arc_lengths(x)[:, -1]
    assert np.mean(free[valid] > 1.05 * own[valid] + 1.0) > 0.2  # the limit bites


def test_strands_in_their_own_examples_labels_are_that_examples_strands(run):
    """own_strands (prefixes, the default, as examples): where the label volume holds the
    example along the example's whole strand, the strand is the example's own; regrow grows
    every strand through the field. A strand crossing into another example's label (here:
    example 3's, for x > 0) is not its own."""
    from hairgraph.artifacts.labels import Label, Labels
    from hairgraph.hair.own_strands import runs_in_own_label

    grow, _ = node_types(run)
    f = artifact_type("Field3D").read(run.files["field"]["field"], [])
    x_mm = f.grid.axis_coords(0)[:, None, None]
    volume = np.broadcast_to(np.where(x_mm < 0, 0, 1), f.grid.shape).astype(np.int16).copy()
    table = [Label("a", 0, 10, 0), Label("b", 0, 10, 0)]
    labels = Labels(grid=f.grid, volume=volume, table=table)
    inputs = {"field": f, "database": run.db, "labels": labels}
    kept, rep = compute(run, grow, inputs, like="grow_labelled", samples=SAMPLES)
    grown, rep0 = compute(run, grow, inputs, like="grow_labelled", samples=SAMPLES,
                          own_strands="regrow")
    # Both labels are example 0: every strand is its own.
    x0, valid0 = run.db.strands(0)
    assert rep["own_strands_kept"] == valid0.sum() and rep0["own_strands_kept"] == 0
    x, valid = kept["hair"].to_fixed(ROOTS)
    np.testing.assert_array_equal(valid, valid0)
    np.testing.assert_allclose(x[valid], x0[valid], atol=1e-4)
    xg, valid_g = grown["hair"].to_fixed(ROOTS)
    assert np.abs(xg[valid & valid_g] - x0[valid & valid_g]).max() > 0.05  # regrowth differs
    # Label b taken to be another example (3, as its table says; the database has only
    # example 0, so the strands are checked directly): the strands crossing x = 0 are not own.
    own = runs_in_own_label(x0, valid0, np.zeros(ROOTS, int), volume, f.grid, np.array([0, 3]))
    column = np.rint(f.grid.world_to_index(x0)[..., 0]).astype(int)
    in_b = (f.grid.axis_coords(0)[column] >= 0).any(axis=1)  # a sample in label b's voxels
    assert 0.2 < in_b[valid0].mean() < 0.8
    np.testing.assert_array_equal(own[valid0], ~in_b[valid0])


def test_runs_in_own_label_known_answer():
    from hairgraph.hair.grid import Grid
    from hairgraph.hair.own_strands import runs_in_own_label

    grid = Grid(origin=np.zeros(3), spacing=2.0, dims=(10, 4, 4))
    volume = np.full(grid.shape, -1, np.int16)
    volume[:4] = 0  # x < 7 mm: label 0 (example 5)
    volume[4:8] = 1  # 7 <= x < 15 mm: label 1 (example 7)
    line = np.linspace(0.0, 1.0, 5)[:, None] * [1.0, 0.0, 0.0]
    strands = np.stack([
        [0.0, 2.0, 2.0] + 6.0 * line,   # inside label 0 all the way
        [0.0, 2.0, 2.0] + 12.0 * line,  # crosses into label 1
        [8.0, 2.0, 2.0] + 6.0 * line,   # inside label 1, but its example is 5
        [8.0, 2.0, 2.0] + 14.0 * line,  # leaves the grid (x >= 19 mm)
        [0.0, 2.0, -4.0] + 6.0 * line,  # off the grid
        [0.0, 2.0, 2.0] + 6.0 * line,   # invalid
        [0.0, 2.0, 2.0] + 6.0 * line,   # no example
    ])
    example = np.array([5, 5, 5, 7, 5, 5, -1])
    valid = np.array([True] * 5 + [False, True])
    out = runs_in_own_label(strands, valid, example, volume, grid, np.array([5, 7]))
    np.testing.assert_array_equal(out, [True, False, False, False, False, False, False])
    example[2] = 7
    assert runs_in_own_label(strands, valid, example, volume, grid, np.array([5, 7]))[2]
    # Off the sites decides nothing (a root's voxel inside the head); none on the sites: no.
    volume[0] = -1
    example[2] = 5
    out = runs_in_own_label(strands, valid, example, volume, grid, np.array([5, 7]))
    assert out[0]
    volume[:4] = -1
    assert not runs_in_own_label(strands, valid, example, volume, grid, np.array([5, 7]))[0]


def test_own_label_prefix_known_answer():
    """The prefix ends at the first sample on another example's site, or off the grid; samples
    off the sites decide nothing; invalid strands and strands without an example have none."""
    from hairgraph.hair.grid import Grid
    from hairgraph.hair.own_strands import own_label_prefix

    grid = Grid(origin=np.zeros(3), spacing=2.0, dims=(10, 4, 4))
    volume = np.full(grid.shape, -1, np.int16)
    volume[1:4] = 0  # 1 <= x < 7 mm: label 0 (example 5); x < 1 mm: off the sites
    volume[4:8] = 1  # 7 <= x < 15 mm: label 1 (example 7)
    line = np.arange(7.0)[:, None] * [2.0, 0.0, 0.0]  # samples at x = x0, x0 + 2, .. x0 + 12
    strands = np.stack([[0.0, 2.0, 2.0] + line] * 5 + [[8.0, 2.0, 2.0] + line])
    example = np.array([5, 7, 5, 5, -1, 7])
    valid = np.array([True, True, True, False, True, True])
    prefix, on_site = own_label_prefix(strands, valid, example, volume, grid,
                                       np.array([5, 7]))
    # x = 0, 2, 4, 6 are off the sites or label 0; x = 8 is label 1's. Example 7's strand
    # from x = 0: x = 0 is off the sites, x = 2 is label 0's. From x = 8 it leaves the grid
    # at x = 20 (its 7th sample: 8 + 12).
    np.testing.assert_array_equal(prefix, [4, 1, 4, 0, 0, 6])
    np.testing.assert_array_equal(on_site, [True, False, True, False, False, True])


def test_strands_leaving_their_label_keep_their_own_prefix_and_grow_on(run):
    """own_strands prefixes (the default): a strand whose example's own strand leaves that
    example's labels is the own strand up to there, then grown on through the field from its
    last sample along its last segment; strands in their label all the way are their own, as
    with ``examples``, and the others are as ``examples`` grows them."""
    from hairgraph.artifacts.labels import Label, Labels
    from hairgraph.hair.own_strands import own_label_prefix
    from hairgraph.hair.resample import arc_lengths

    grow, _ = node_types(run)
    f = artifact_type("Field3D").read(run.files["field"]["field"], [])
    x_mm = f.grid.axis_coords(0)[:, None, None]
    volume = np.broadcast_to(np.where(x_mm < 0, 0, 1), f.grid.shape).astype(np.int16).copy()
    table = [Label("a", 0, 10, 0), Label("b", 0, 10, 0)]  # the database has example 0 only
    labels = Labels(grid=f.grid, volume=volume, table=table)
    inputs = {"field": f, "database": run.db, "labels": labels}
    kept, rep = compute(run, grow, inputs, like="grow_labelled", samples=SAMPLES)
    assert rep["own_prefixes_grown_on"] == 0  # every strand runs in example 0's labels
    # Through the node's own grow_keeping_own_strands: example 0's labels above the strands'
    # median height, and example 3's below (the database lacks it; its strands are never
    # read), so that strands falling from the crown leave their label half way.
    from hairgraph.hair.grow import grow_strands
    from hairgraph_nodes.grow import grow_hair, grow_keeping_own_strands

    roots = run.db.roots()
    x0, valid0 = run.db.strands(0)
    y_mm = f.grid.axis_coords(1)[None, :, None]
    cut_y = float(np.median(x0[valid0][..., 1]))
    volume = np.broadcast_to(np.where(y_mm > cut_y, 0, 1), f.grid.shape).astype(np.int16).copy()
    limit = np.full(ROOTS, 1000.0)
    before = grow_strands(f, roots.positions, roots.normals, samples=SAMPLES, sdf=run.sdf.sample,
                          max_length_mm=limit)
    asked = []

    def grow(rows, tails):  # grow_keeping_own_strands' growth: the rows and the tails at once
        asked.append((rows, tails))
        rest = grow_strands(f, roots.positions[rows], roots.normals[rows], samples=SAMPLES,
                            sdf=run.sdf.sample, max_length_mm=limit[rows])
        tail = None if tails is None else grow_strands(
            f, tails[0], tails[1], samples=SAMPLES, sdf=run.sdf.sample, max_length_mm=tails[2],
            min_length_mm=0.0, start="along")
        return rest, tail

    example, index = np.zeros(ROOTS, int), np.arange(ROOTS)
    args = (SAMPLES, volume, f.grid, np.array([0, 3]), run.db.strands, example, index, True,
            limit)
    grown, own_n, spliced = grow_keeping_own_strands(grow, *args)
    # grow_hair grows the rows and the tails in one working set: the same to float32 rounding
    from hairgraph_nodes.grow import LabelledRoots

    owners = LabelledRoots(volume, f.grid, np.array([0, 3]), run.db.strands, example, index)
    together, *counts = grow_hair(f, roots.positions, roots.normals, limit, samples=SAMPLES,
                                  sdf=run.sdf.sample, own_strands="prefixes", owners=owners)
    assert counts == [own_n, spliced]
    np.testing.assert_array_equal(together.valid, grown.valid)
    np.testing.assert_array_equal(together.stop_reason, grown.stop_reason)
    np.testing.assert_allclose(together.points, grown.points, rtol=0, atol=1e-4)
    prefix, on_site = own_label_prefix(x0, valid0, example, volume, f.grid, np.array([0, 3]))
    whole = (prefix == x0.shape[1]) & on_site
    part = ~whole & (prefix >= 2)
    assert own_n == whole.sum() and spliced == part.sum() and 10 < spliced < ROOTS - 10
    np.testing.assert_allclose(grown.points[whole], x0[whole], atol=1e-4)
    # Only the strands that are neither their own nor an own prefix are grown from the root,
    # each as it grows among all the roots (to float32 rounding).
    assert len(asked) == 1
    np.testing.assert_array_equal(asked[0][0], np.flatnonzero(~whole & ~part))
    assert len(asked[0][1][0]) == part.sum()
    rest = ~whole & ~part
    np.testing.assert_allclose(grown.points[rest], before.points[rest], rtol=0, atol=1e-4)
    np.testing.assert_array_equal(grown.valid[rest], before.valid[rest])
    np.testing.assert_array_equal(grown.stop_reason[rest], before.stop_reason[rest])
    for i in np.flatnonzero(part)[:20]:
        k = prefix[i]
        own_len = arc_lengths(x0[i:i + 1])[0, k - 1]
        new = grown.points[i].astype(np.float64)
        s = arc_lengths(new[None])[0]
        assert grown.length_mm[i] >= own_len - 1e-3
        # Up to the end of the prefix the strand lies on its own polyline (the samples are
        # uniform in arc length along prefix and tail).
        at = np.linspace(0.0, grown.length_mm[i], SAMPLES)
        on = new[at <= own_len - 1e-2]
        seg_a, seg_b = x0[i, :k - 1], x0[i, 1:k]
        t = np.clip(np.einsum("pkc,kc->pk", on[:, None] - seg_a[None], seg_b - seg_a)
                    / np.einsum("kc,kc->k", seg_b - seg_a, seg_b - seg_a), 0, 1)
        gap = np.linalg.norm(on[:, None] - (seg_a + t[..., None] * (seg_b - seg_a)), axis=2)
        assert gap.min(axis=1).max() < 1e-3
        assert np.linalg.norm(new[0] - x0[i, 0]) < 1e-4 and np.isfinite(new).all()
        # No jump where the tail starts: the strand is no longer than its prefix and tail
        # (resampling to 16 samples cuts corners: a little shorter).
        assert 0.9 * grown.length_mm[i] < s[-1] <= grown.length_mm[i] + 1e-3


def test_labels_naming_an_example_the_database_lacks_are_a_node_failure(run):
    from hairgraph.errors import NodeFailure

    grow, _ = node_types(run)
    field = artifact_type("Field3D").read(run.files["field"]["field"], [])
    labels = artifact_type("Labels").read(run.files["labels"]["labels"], [])
    with pytest.raises(NodeFailure, match="example 3") as info:
        compute(run, grow, {"field": field, "database": run.db, "labels": labels},
                like="grow_labelled", samples=SAMPLES)
    assert info.value.field == "inputs.labels"


def test_grow_without_any_strand_is_a_data_error(run):
    from hairgraph.hair.field import OrientationField

    grow, _ = node_types(run)
    f = run.db.field(0)
    bald = OrientationField(grid=f.grid, direction=f.direction, occupancy=np.zeros_like(
        f.occupancy), known=f.known, coherence=f.coherence)
    with pytest.raises(DataError) as exc:
        compute(run, grow, {"field": bald, "database": run.db}, like="grow", samples=SAMPLES)
    assert exc.value.field == "inputs.field" and "no strand grew" in str(exc.value)


# --------------------------------------------------------------------------------------------
# Cut
# --------------------------------------------------------------------------------------------


def _v_edge(cam):
    return cam.project(np.array([[0.0, EDGE_Y, 0.0]]))[0][0, 1]


def test_cut_trims_at_the_mask_and_primvars_follow(run):
    src, cut = read(run, "grow_labelled"), read(run, "cut")
    rep = report(run, "cut")
    assert rep["masked"] and rep["strands_in"] == src.num_strands
    assert rep["cut"] > 0.2 * src.num_strands  # a bob below the chin line is cut
    assert rep["strands_out"] == cut.num_strands == src.num_strands - rep["dropped"]
    assert rep["mean_length_out_mm"] < rep["mean_length_before_mm"]
    assert cut.counts.tolist() == [SAMPLES] * cut.num_strands
    # Primvars follow the kept strands; roots never move.
    order = np.searchsorted(src.primvars["rootIndex"], cut.primvars["rootIndex"])
    for name in ("exampleId", "labelId", "displayColor"):
        np.testing.assert_array_equal(cut.primvars[name], src.primvars[name][order])
    np.testing.assert_array_equal(cut.fixed_points()[:, 0], src.fixed_points()[order, 0])
    # Visible samples beyond the dilated edge are rare (2 samples running trigger a cut; the
    # resampled strand may bulge a little); hidden ones are kept whatever the mask says.
    cam = camera(run)
    points = cut.fixed_points()
    visible = visible_points(cam, points, head_depth(run, cam))
    beyond = cam.project(points)[0][..., 1] > _v_edge(cam) + 3.0 + 1.0
    assert (beyond & visible)[:, 1:].sum() <= 0.01 * visible.sum()
    assert (beyond & ~visible).any()  # strands behind the head pass the mask edge


def test_cut_hidden_puts_every_cut_tip_on_the_dilated_edge(run):
    _, cut_type = node_types(run)
    src = read(run, "grow")
    cam = camera(run)
    mask = np.zeros((SIZE, SIZE), bool)
    mask[: int(np.floor(_v_edge(cam))) + 1] = True
    out, rep = compute(run, cut_type, {"hair": src, "camera": cam, "mask": mask},
                       cut_hidden=True, tolerance=2.0, min_length_mm=0.0)
    hair = out["hair"]
    assert rep["cut"] > 0 and rep["dropped"] == 0 and hair.num_strands == src.num_strands
    before = arc_lengths(src.fixed_points())[:, -1]
    after = arc_lengths(hair.fixed_points())[:, -1]
    was_cut = after < before - 1e-3
    assert was_cut.sum() == rep["cut"]
    edge = np.floor(_v_edge(cam)) + 0.5 + 2.0  # the pixel edge, dilated by the tolerance
    was_cut &= cam.project(src.fixed_points()[:, 0])[0][:, 1] < edge  # roots inside the mask
    tip_v = cam.project(hair.fixed_points()[was_cut, -1])[0][:, 1]
    np.testing.assert_allclose(tip_v, edge, atol=0.6)


def test_cut_drops_visible_roots_outside_the_mask(run):
    _, cut_type = node_types(run)
    src, cam = read(run, "grow"), camera(run)
    roots = src.fixed_points()[:, 0]
    uv = np.rint(cam.project(roots)[0]).astype(int)
    mask = np.ones((SIZE, SIZE), bool)
    mask[uv[:, 1], uv[:, 0]] = False  # a hole at every root's pixel: the rest of it is hair
    out, rep = compute(run, cut_type, {"hair": src, "camera": cam, "mask": mask,
                                       "database": run.db},
                       remove_outside_roots=True, tolerance=0.0)
    visible = visible_points(cam, roots, head_depth(run, cam))
    assert rep["dropped_root"] == rep["dropped"] == visible.sum() > 0
    kept = np.isin(src.primvars["rootIndex"], out["hair"].primvars["rootIndex"])
    np.testing.assert_array_equal(kept, ~visible)  # hidden roots stay


def test_length_variation_is_seeded(run):
    _, cut_type = node_types(run)
    src, vary, cam = read(run, "grow"), read(run, "vary"), camera(run)
    rep = report(run, "vary")
    assert not rep["masked"] and rep["dropped"] == 0 and vary.num_strands == src.num_strands
    again, _ = compute(run, cut_type, {"hair": src, "camera": cam}, length_variation=0.1,
                       seed=7)
    np.testing.assert_array_equal(again["hair"].points, vary.points)
    other, _ = compute(run, cut_type, {"hair": src, "camera": cam}, length_variation=0.1,
                       seed=8)
    assert not np.array_equal(other["hair"].points, vary.points)
    before = arc_lengths(src.fixed_points())[:, -1]
    after = arc_lengths(vary.fixed_points())[:, -1]
    ratio = after / before
    assert ratio.min() >= 0.88 and ratio.max() <= 1.0 + 1e-5 and ratio.mean() < 0.97
    np.testing.assert_array_equal(vary.fixed_points()[:, 0], src.fixed_points()[:, 0])
    plain, _ = compute(run, cut_type, {"hair": src, "camera": cam})
    np.testing.assert_array_equal(plain["hair"].points, src.points)  # nothing to do


def test_mask_of_another_size_is_a_data_error(run):
    _, cut_type = node_types(run)
    with pytest.raises(DataError) as exc:
        compute(run, cut_type, {"hair": read(run, "grow"), "camera": camera(run),
                                "mask": np.ones((SIZE, SIZE + 8), bool)})
    assert exc.value.field == "inputs.mask" and "264x256" in str(exc.value)


def test_validate_hooks(run):
    _, cut_type = node_types(run)
    with pytest.raises(DataError) as exc:
        cut_type.validate({"remove_outside_roots": True, "head": None},
                          {"hair": "Strands", "camera": "Camera", "mask": None})
    assert exc.value.field == "params.remove_outside_roots"
    with pytest.raises(DataError) as exc:
        cut_type.validate({"remove_outside_roots": False, "head": "h.json"},
                          {"database": "Database", "mask": None})
    assert exc.value.field == "params.head"


def test_node_contract(run):
    for node_type in node_types(run):
        assert check_node_type(node_type) == []


def test_every_written_layer_validates(run):
    layers = [f for outs in run.files.values() for f in outs.values()
              if Path(f).suffix == ".usdc"]
    assert len(layers) >= 4
    for layer in layers:
        assert validate_layer(layer) == [], layer


def test_cut_keeps_every_field_of_the_strands(run):
    """Guides, the USD purpose and the metadata of the input survive the cut."""
    from dataclasses import replace

    _, cut_type = node_types(run)
    src, cam = read(run, "grow_labelled"), camera(run)
    hair = replace(src, purpose="guide", guides=src.subset(np.arange(3)),
                   metadata={**src.metadata, "artist": "test"})
    mask = np.zeros((SIZE, SIZE), bool)
    mask[: int(np.floor(_v_edge(cam))) + 1] = True
    out, rep = compute(run, cut_type, {"hair": hair, "camera": cam, "mask": mask,
                                       "database": run.db})
    cut = out["hair"]
    assert rep["cut"] > 0 and rep["strands_out"] == cut.num_strands
    assert cut.purpose == "guide" and cut.guides is hair.guides
    assert cut.metadata == hair.metadata and cut.metadata is not hair.metadata


def test_cut_refuses_a_camera_posed_on_another_head_than_the_databases(run):
    """A ManualCamera on a custom head, the database on the standard head: one line naming
    the node, inputs.camera and both heads, before anything is cut."""
    from test_retrieve_node import studio_head

    studio = studio_head(run.tmp / "studio", run.db)
    with pytest.raises(DataError) as exc:
        cook_more(run.tmp, GRAPH, (
            f"  studio_cam: {{type: ManualCamera, params: {{width: {SIZE}, height: {SIZE}, "
            f"head: {studio}}}}}\n"
            "  cut_studio: {type: Cut, inputs: {hair: grow, camera: studio_cam, database: "
            "database}}\n"), "cut_studio", "other_head")
    message = str(exc.value)
    assert "\n" not in message and exc.value.field == "inputs.camera"
    graph = run.tmp / "other_head.yaml"
    lines = graph.read_text().splitlines()
    line = lines.index(next(x for x in lines if x.startswith("  cut_studio:"))) + 1
    assert message.startswith(f"{graph}:{line}: node 'cut_studio': inputs.camera: the camera "
                              "was posed on head 'studio/head.json (sha256:"), message
    assert "but the database was built on head 'standard'" in message
