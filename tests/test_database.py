"""Building and reading a (small) database: layout, mirroring, fields, coarse copy, resume."""

import json

import numpy as np
import pytest

from hairgraph.database import Database, build_database
from hairgraph.errors import DataError
from hairgraph.hair.field import mirror_field
from hairgraph.hair.resample import resample_fixed

from helpers import cook_graph
from synthetic import drooping_database

ROOTS = 1500


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("db")
    db, examples, roots, ctx, params = drooping_database(tmp, ROOTS)
    return db, examples, roots, ctx, params, tmp


def test_layout_and_manifest(built):
    db, *_ = built
    m = json.loads((db.path / "database.json").read_text())
    assert m["hairgraph_database"] == 1 and len(m["examples"]) == 2
    for e in m["examples"]:
        for key in ("strands", "field", "field_coarse"):
            assert (db.path / e[key]).is_file()
    assert (db.path / "head.usdc").is_file() and (db.path / "roots.npz").is_file()
    assert len(db) == 4 and db.names[2] == "down__mirror"
    reopened = Database(db.path)
    assert reopened.names == db.names
    assert "2 originals + 2 mirrored" in db.summary()


def test_strands_on_standard_roots_and_mirrors(built):
    db, examples, roots, *_ = built
    x, valid = db.strands(1)
    source = resample_fixed(examples.strands(1).fixed_points(), 40)  # uniform in arc length
    assert valid.all() and x.shape == (ROOTS, 40, 3)
    assert np.allclose(x, source, atol=1e-3)
    xm, vm = db.strands(3)  # mirror of swept_left
    sigma = db.roots().mirror
    expected = source[sigma] * np.array([-1.0, 1.0, 1.0], np.float32)
    assert vm.all() and np.allclose(xm, expected, atol=1e-3)
    assert np.allclose(xm[:, 0], roots.positions, atol=1e-3)  # mirrored strands keep the roots


def test_fields_mirror_and_follow_the_strands(built):
    db, *_ = built
    f, fm = db.field(1), db.field(3)
    flipped = mirror_field(f)
    assert np.array_equal(fm.occupancy, flipped.occupancy)
    assert np.allclose(fm.direction, flipped.direction)
    # The swept style flows toward +x on average where it has hair; its mirror toward -x.
    occ = f.occupancy
    assert f.direction[occ][:, 0].mean() > 0.1 and fm.direction[fm.occupancy][:, 0].mean() < -0.1
    assert db.field(0, coarse=True).grid.spacing == 16.0


def test_coarse_copy(built):
    db, *_ = built
    c = db.coarse()
    assert c.points.shape == (4, ROOTS // 4 if ROOTS % 4 == 0 else ROOTS // 4 + 1,
                                 len(c.sample_index), 3)
    assert c.sample_index[-1] == 39  # the tip is always kept
    x, _ = db.strands(2)
    assert np.allclose(c.points[2], x[c.root_index][:, c.sample_index], atol=0.1)


def test_rebuild_reuses_every_piece(built):
    db, examples, roots, ctx, params, tmp = built
    pieces = sorted(p for p in (tmp / "cache" / "memo").glob("*/*"))
    stamps = {p: p.stat().st_mtime_ns for p in pieces}
    again = build_database(examples, tmp / "database2", params, ctx)
    assert sorted((tmp / "cache" / "memo").glob("*/*")) == pieces
    assert {p: p.stat().st_mtime_ns for p in pieces} == stamps
    assert again.names == db.names


def test_every_layer_passes_validation(built):
    from hairgraph.validation import validate_layer

    db, *_ = built
    layers = [db.path / e["strands"] for e in db.originals] + [db.path / "head.usdc"]
    for layer in layers:
        assert validate_layer(layer) == [], layer



def test_excluded_examples_and_their_mirrors_are_left_out(built):
    import dataclasses

    from hairgraph.examples import ExampleSetError
    from hairgraph.usd_io import read_strands

    db, examples, roots, ctx, params, tmp = built
    held_out = build_database(examples, tmp / "database3",
                              dataclasses.replace(params, exclude=("down",)), ctx)
    assert held_out.names == ["swept_left", "swept_left__mirror"]
    assert held_out.manifest["build"]["exclude"] == ["down"]
    x, _ = held_out.strands(0)
    np.testing.assert_array_equal(x, db.strands(1)[0])
    assert held_out.coarse().points.shape[0] == 2
    # the ids are renumbered: swept_left is example 0 of this database
    layer = read_strands(held_out.path / held_out.originals[0]["strands"])
    assert set(layer.primvars["exampleId"].tolist()) == {0}
    for bad, message in ((("bun_top",), "cannot exclude bun_top: not in the example set"),
                         (("down", "swept_left"), "every example is excluded")):
        with pytest.raises(ExampleSetError, match=message) as err:
            build_database(examples, tmp / "database4",
                           dataclasses.replace(params, exclude=bad), ctx)
        assert err.value.field == "params.exclude"


OTHER_ROOTS = """
hairgraph: 1
nodes:
  styles:
    type: GenerateExamples
    params: {{styles: bob_chin, roots: 300, samples: 20, workers: 1}}
  database:
    type: BuildDatabase
    inputs: {{examples: styles.examples}}
    params: {{roots: 100, samples: 20, grid: 8.0, preview_factor: 2, mirror: false,
             contact_sheet: false, workers: 1, regrow: {regrow}}}
"""


def test_examples_grown_from_other_roots_are_regrown_or_refused(tmp_path):
    # The styles were grown from 300 standard roots, the database has 100: their rootIndex
    # means nothing there (it was an IndexError), so `auto` regrows them from its own roots
    # and `never` says why it cannot keep them.
    found = cook_graph(tmp_path / "auto", OTHER_ROOTS.format(regrow="auto"))
    db = Database(found.files["database"]["database"])
    x, valid = db.strands(0)
    assert x.shape[0] == 100 and valid.mean() > 0.5
    stats = json.loads(next((found.cache_dir / "memo").glob("*/*/stats.json")).read_text())
    assert stats["regrown"] is True
    with pytest.raises(DataError, match="was not grown from this database's standard roots") \
            as err:
        cook_graph(tmp_path / "never", OTHER_ROOTS.format(regrow="never"))
    assert (err.value.node, err.value.field) == ("database", "params.regrow")
