"""The Combine node on a small synthetic database: one label reproduces its example, two
labels use both examples with a monotone energy, artifacts round-trip, errors exit 2."""

import json
from pathlib import Path
from textwrap import dedent

import numpy as np
import pytest

from hairgraph.artifacts import retrieval as retrieval_artifact
from hairgraph.artifacts.field3d import ARTIFACT as FIELD3D
from hairgraph.artifacts.labels import ARTIFACT as LABELS
from hairgraph.artifacts.retrieval import Retrieval, StrokeMatch
from hairgraph.cache import Cache
from hairgraph.cli import main
from hairgraph.cook import Cooker
from hairgraph.errors import DataError
from hairgraph.graph import load_graph
from hairgraph.node import Context
from hairgraph.registry import build_registry
from hairgraph.standard import load_standard, standard_geometry
from hairgraph.testing import check_node_type
from hairgraph_nodes.combine import Combine

from helpers import FIXTURE_NODES
from synthetic import drooping_database

ROOTS = 1200

#: A test-only node type feeding a Retrieval JSON file into a graph.
RETRIEVAL_NODE = '''
from hairgraph.artifacts.retrieval import ARTIFACT
from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class RetrievalFile(Node):
    """Read a Retrieval JSON file (test data)."""

    version = 1
    outputs = [Output("retrieval", "Retrieval", "the retrieval in the file")]
    params = [Param("path", "path", doc="a Retrieval JSON file")]

    def compute(self, ctx: Context) -> dict:
        return {"retrieval": ARTIFACT.read(ctx.params["path"], [])}
'''

GRAPH = """
hairgraph: 1
params:
  retrieval: {{type: path, default: r.json}}
nodes:
  db: {{type: OpenDatabase, params: {{path: "{db}"}}}}
  ret: {{type: RetrievalFile, params: {{path: "${{retrieval}}"}}}}
  combine:
    type: Combine
    inputs: {{retrieval: ret, database: db}}
    params: {{preview: {preview}}}
"""


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("combine")
    db, _, roots, ctx, _ = drooping_database(tmp, ROOTS, sides=(0.0, 0.9), samples=30,
                                             length=110.0, n=30)
    nodes = tmp / "nodes"
    nodes.mkdir()
    (nodes / "combine_test_nodes.py").write_text(dedent(RETRIEVAL_NODE))
    return {"db": db, "roots": roots, "tmp": tmp, "nodes": nodes, "ctx": ctx}


def match(stroke: int, db, example: int, strand: int, name: str | None = None) -> StrokeMatch:
    return StrokeMatch(stroke=stroke, example=name or db.names[example], example_index=example,
                       mirrored=example >= 2, strand=strand, distance_px=10.0,
                       mean_distance_px=1.0)


def cook(env, folder: Path, matches, preview: bool = False) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    retrieval_artifact.ARTIFACT.write(Retrieval(matches), folder / "r.json", {})
    g = folder / "g.yaml"
    g.write_text(GRAPH.format(db=env["db"].path, preview=str(preview).lower()))
    registry = build_registry(extra_folders=[FIXTURE_NODES, env["nodes"]], entry_points=False)
    out = folder / "out"
    Cooker(load_graph(g, registry=registry), cache_dir=env["tmp"] / "cache").run(out)
    return out


def test_node_contract():
    assert check_node_type(Combine) == []
    Combine.validate({"costs": [0, 5, 100]}, {})
    with pytest.raises(DataError, match="costs must not decrease") as err:
        Combine.validate({"costs": [0, 100, 5]}, {})
    assert err.value.field == "params.costs"


def test_one_label_gives_its_example_exactly(env):
    db = env["db"]
    out = cook(env, env["tmp"] / "one", [match(0, db, 1, 5)])
    field = FIELD3D.read(out / "combine.field.npz", [])
    labels = LABELS.read(out / "combine.labels.npz", [])
    own = db.field(1)
    assert field.grid == own.grid  # the union of one box is that box
    assert np.array_equal(field.occupancy, own.occupancy)
    occ = own.occupancy
    # Within the hair volume F_c is the example's own field (to the int8 storage of Field3D).
    assert np.abs(field.direction[occ] - own.direction[occ]).max() < 0.02
    assert np.array_equal(field.known, occ) and np.all(field.coherence[occ] == 1.0)
    assert set(np.unique(labels.volume)) == {-1, 0} and (labels.volume[occ] == 0).all()
    assert [(lab.example, lab.strand, lab.stroke) for lab in labels.table] == [
        (db.names[1], 5, 0)]


def test_one_label_in_memory_is_exact(env, tmp_path):
    """compute() itself, before the artifact's int8 storage: bit-exact on the occupancy."""
    db = env["db"]
    ctx = Context(node="combine", inputs={"retrieval": Retrieval([match(0, db, 2, 7)]),
                                          "database": db},
                  params={p.name: p.default for p in Combine.params}, workdir=tmp_path,
                  memo_store=Cache(env["tmp"] / "cache").memo_store(),
                  memo_prefix={"type": "Combine", "version": Combine.version})
    field = Combine().compute(ctx)["field"]
    own = db.field(2)
    assert field.grid == own.grid and np.array_equal(field.occupancy, own.occupancy)
    assert np.array_equal(field.direction[own.occupancy], own.direction[own.occupancy])


def test_two_examples_use_both_and_energy_decreases(env):
    db, roots = env["db"], env["roots"]
    left, right = int(np.argmin(roots.positions[:, 0])), int(np.argmax(roots.positions[:, 0]))
    out = cook(env, env["tmp"] / "two", [match(0, db, 0, left), match(1, db, 1, right)])
    labels = LABELS.read(out / "combine.labels.npz", [])
    field = FIELD3D.read(out / "combine.field.npz", [])
    assert labels.grid == field.grid
    counts = np.bincount(labels.volume[labels.volume >= 0].astype(np.int64), minlength=2)
    assert counts.min() > 0.05 * counts.sum(), counts
    assert field.occupancy.any() and not field.occupancy[labels.volume < 0].any()
    report = json.loads((out / "combine.report.json").read_text())
    assert report == labels.report
    for level in ("coarse", "band"):
        rep = report[level]
        if rep is None:
            continue
        energies = [rep["initial_energy"], *rep["cycle_energies"]]
        assert all(b <= a + 1e-6 for a, b in zip(energies, energies[1:], strict=False))
        assert rep["moves_accepted"] <= rep["moves_tried"]
        assert set(rep["phase_seconds"]) <= {"prune", "energy", "move", "maxflow", "accept"}
        assert sum(rep["phase_seconds"].values()) <= rep["seconds"] + 1e-6
    assert report["energy"] <= report["energy_upsampled"] + 1e-6
    assert report["sites"] == int((labels.volume >= 0).sum()) and report["seconds"]["total"] > 0
    stages = {k: v for k, v in report["seconds"].items() if k != "total"}
    assert {"sites", "coarse_solve", "outputs"} <= set(stages)
    assert sum(stages.values()) <= report["seconds"]["total"] + 1e-6
    _, _, sdf = load_standard(standard_geometry(env["ctx"], ROOTS, 0))
    d, _ = sdf.sample(labels.grid.index_to_world(np.argwhere(labels.volume >= 0)))
    assert (d >= 0).all()  # no site inside the head
    for view in ("front", "side", "top"):
        from hairgraph.image_io import read_image

        image = read_image(out / f"combine.labels_{view}.png")
        assert 256 <= max(image.width, image.height) <= 1024, view


def test_preview_solves_on_the_coarse_grid(env):
    db, roots = env["db"], env["roots"]
    left, right = int(np.argmin(roots.positions[:, 0])), int(np.argmax(roots.positions[:, 0]))
    out = cook(env, env["tmp"] / "preview", [match(0, db, 0, left), match(1, db, 3, right)],
               preview=True)
    field = FIELD3D.read(out / "combine.field.npz", [])
    assert field.grid.spacing == 16.0 and field.occupancy.any()
    report = json.loads((out / "combine.report.json").read_text())
    # solved from 32 mm blocks (PREVIEW_FACTOR 2), then the band on the 16 mm preview grid
    assert report["preview"] and report["band"] is not None
    assert 0 < report["band_sites"] <= report["sites"]
    assert report["coarse_sites"] < report["sites"]


@pytest.mark.parametrize("case,needle", [
    ("empty", "the retrieval is empty"),
    ("other_database", "another database"),
    ("out_of_range", "another database"),
])
def test_bad_retrieval_exits_2_with_one_line(env, tmp_path, capsys, monkeypatch, case, needle):
    db = env["db"]
    matches = {"empty": [], "other_database": [match(0, db, 0, 3, name="bob_chin")],
               "out_of_range": [match(0, db, 9, 3, name="afro")]}[case]
    retrieval_artifact.ARTIFACT.write(Retrieval(matches), tmp_path / "r.json", {})
    g = tmp_path / "g.yaml"
    g.write_text(GRAPH.format(db=db.path, preview="false"))
    monkeypatch.setenv("HAIRGRAPH_NODE_PATH", str(env["nodes"]))
    code = main(["run", str(g), "-o", str(tmp_path / "o"), "--cache", str(tmp_path / "c")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert needle in err and "node 'combine'" in err and "inputs.retrieval" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def compute_in_memory(env, tmp_path, matches, fallback=None, **params):
    inputs = {"retrieval": Retrieval(matches), "database": env["db"]}
    if fallback is not None:
        inputs["fallback"] = {"choice": fallback, "examples": []}
    ctx = Context(node="combine", inputs=inputs,
                  params={p.name: p.default for p in Combine.params} | params, workdir=tmp_path,
                  memo_store=Cache(env["tmp"] / "cache").memo_store(),
                  memo_prefix={"type": "Combine", "version": Combine.version})
    return Combine().compute(ctx)


def test_fallback_label_takes_the_hair_far_from_every_stroke(env, tmp_path):
    """A stroke on the leftmost strand of example 0 and the fallback example 1 at 60 mm: the
    sites near that strand stay the stroke's, the sites far from it go to the fallback, whose
    field there is example 1's; at 290 mm (farther than any site) it never wins, and without
    the input there is no fallback label."""
    db, roots = env["db"], env["roots"]
    left = int(np.argmin(roots.positions[:, 0]))
    matches = [match(0, db, 0, left)]
    out = compute_in_memory(env, tmp_path, matches, db.names[1], fallback_mm=60.0)
    labels = out["labels"]
    assert [(t.example, t.strand, t.stroke) for t in labels.table] == [
        (db.names[0], left, 0), (db.names[1], -1, -1)]
    x, _ = db.strands(0)
    centres = labels.grid.index_to_world(np.argwhere(labels.volume >= 0))
    lab = labels.volume[labels.volume >= 0]
    d = np.linalg.norm(centres[:, None] - x[left][None], axis=-1).min(axis=1)
    assert (lab[d < 15.0] == 0).mean() > 0.95  # near the stroke's strand: the stroke's
    assert (d > 120.0).sum() > 100 and (lab[d > 120.0] == 1).mean() > 0.95  # far: fallback
    own = db.field(1)
    where = (labels.volume == 1) & out["field"].occupancy
    off = np.rint((own.grid.origin - labels.grid.origin) / own.grid.spacing).astype(int)
    assert where.any() and own.occupancy[tuple((np.argwhere(where) - off).T)].all()
    never = compute_in_memory(env, tmp_path, matches, db.names[1], fallback_mm=290.0)["labels"]
    assert len(never.table) == 2 and not (never.volume == 1).any()
    assert len(compute_in_memory(env, tmp_path, matches)["labels"].table) == 1


def test_fallback_choice_not_in_the_database_is_a_field_error(env, tmp_path):
    from hairgraph.errors import NodeFailure

    db = env["db"]
    with pytest.raises(NodeFailure, match="'bob_chin' is not an example") as err:
        compute_in_memory(env, tmp_path, [match(0, db, 0, 3)], "bob_chin")
    assert err.value.field == "inputs.fallback"
