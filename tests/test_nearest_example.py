"""NearestExample, the fidelity baseline: the one example nearest all strokes (summed Eq. 2)."""

import json

import numpy as np
import pytest
from test_retrieve_node import CAMERA, SMALL_DATABASE, pick_strands, run, strokes_file

from hairgraph.database import Database
from hairgraph.hair.camera import camera_from_dict
from hairgraph.usd_io import read_strands


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("nearest")
    code, err, out = run(tmp, {**SMALL_DATABASE, "cam": CAMERA}, tmp / "cache")
    assert code == 0, err
    db = Database(out / "db.database")
    cam = camera_from_dict(json.loads((out / "cam.camera.json").read_text()))
    return tmp, db, cam


def _nearest(tmp, name, strokes):
    path = strokes_file(tmp / f"{name}.json", strokes)
    return run(tmp / name, {
        **SMALL_DATABASE, "cam": CAMERA,
        "strokes": {"type": "Strokes", "params": {"path": str(path)}},
        "base": {"type": "NearestExample",
                 "inputs": {"database": "db", "camera": "cam", "strokes": "strokes"}},
    }, tmp / "cache")


def test_strokes_along_one_example_pick_it_whole(world):
    tmp, db, cam = world
    afro = db.names.index("afro")
    strokes = [uv for _, uv in pick_strands(db, cam, afro, -1, count=2)]
    code, err, out = _nearest(tmp, "afro", strokes)
    assert code == 0, err
    ranking = json.loads((out / "base.ranking.json").read_text())["value"]
    assert ranking["choice"] == "afro" and ranking["strokes"] == 2
    distances = [e["distance_px"] for e in ranking["examples"]]
    assert distances == sorted(distances) and len(distances) == len(db)
    hair = read_strands(out / "base.hair.usdc")
    x, valid = hair.to_fixed(400)
    want, want_valid = db.strands(afro)
    np.testing.assert_array_equal(valid, want_valid)
    np.testing.assert_allclose(x[valid], want[want_valid], atol=1e-4)
    assert set(hair.primvars["exampleId"].tolist()) == {afro}


def test_the_sum_over_strokes_decides(world):
    """One stroke along bob_chin and two along afro: afro wins the sum, though bob_chin is
    the nearest example of the first stroke."""
    tmp, db, cam = world
    bob, afro = db.names.index("bob_chin"), db.names.index("afro")
    strokes = ([pick_strands(db, cam, bob, +1)[0][1]]
               + [uv for _, uv in pick_strands(db, cam, afro, -1, count=2)])
    code, err, out = _nearest(tmp, "mixed", strokes)
    assert code == 0, err
    ranking = json.loads((out / "base.ranking.json").read_text())["value"]
    totals = {e["name"]: e["distance_px"] for e in ranking["examples"]}
    assert ranking["choice"] == min(totals, key=totals.get) == "afro"
    code, err, out = _nearest(tmp, "first", strokes[:1])
    assert code == 0, err
    assert json.loads((out / "base.ranking.json").read_text())["value"]["choice"] == "bob_chin"


def _prefer(tmp, name, strokes, within, first=None):
    path = strokes_file(tmp / f"{name}.json", strokes)
    nodes = {
        **SMALL_DATABASE, "cam": CAMERA,
        "all": {"type": "Strokes", "params": {"path": str(path)}},
        "strokes": {"type": "ChooseStrokes", "inputs": {"strokes": "all"},
                    "params": {"count": first or len(strokes)}},
        "base": {"type": "NearestExample",
                 "inputs": {"database": "db", "camera": "cam", "strokes": "strokes"}},
        "ret": {"type": "Retrieve", "params": {"prefer_within": within},
                "inputs": {"database": "db", "camera": "cam", "strokes": "strokes",
                           "prefer": "base.ranking"}},
    }
    return run(tmp / name, nodes, tmp / "cache")


def _bob_afro_afro(db, cam):
    bob, afro = db.names.index("bob_chin"), db.names.index("afro")
    return ([pick_strands(db, cam, bob, +1)[0][1]]
            + [uv for _, uv in pick_strands(db, cam, afro, -1, count=2)])


def test_retrieve_gives_near_ties_to_the_preferred_example(world):
    """Strokes along bob_chin, afro, afro: afro is the baseline's choice. With a loose
    prefer_within (40 px a point) the bob_chin stroke takes afro too, at its own (larger)
    afro distance; with 0 it keeps bob_chin, its strict best."""
    tmp, db, cam = world
    strokes = _bob_afro_afro(db, cam)
    picks = {}
    for within in (0.0, 40.0):
        code, err, out = _prefer(tmp, f"prefer{within:g}", strokes, within)
        assert code == 0, err
        picks[within] = json.loads((out / "ret.retrieval.json").read_text())["strokes"]
    assert [m["example"] for m in picks[0.0]] == ["bob_chin", "afro", "afro"]
    assert [m["example"] for m in picks[40.0]] == ["afro", "afro", "afro"]
    strict, loose = picks[0.0][0], picks[40.0][0]
    assert loose["distance_px"] > strict["distance_px"]
    assert "bob_chin" in [c["example"] for c in loose["candidates"]]  # the best, now second
    assert picks[40.0][1:] == picks[0.0][1:]  # the strokes that picked afro are unchanged


def test_first_strokes_keeps_a_prefix(world):
    """ChooseStrokes count 1 of (bob_chin, afro, afro): the baseline sees one stroke and picks
    bob_chin, as the one-stroke file does."""
    tmp, db, cam = world
    code, err, out = _prefer(tmp, "prefix", _bob_afro_afro(db, cam), 0.0, first=1)
    assert code == 0, err
    ranking = json.loads((out / "base.ranking.json").read_text())["value"]
    assert ranking["strokes"] == 1 and ranking["choice"] == "bob_chin"
    assert len(json.loads((out / "strokes.strokes.json").read_text())["strokes"]) == 1


def test_retrieve_and_nearest_example_share_one_projection(world):
    """Both nodes rank against the photo's projected coarse copy: one shared memo piece (named
    by the database, camera and format, not by either node), so NearestExample does not store
    a copy of its own and a new version of either node keeps the projections."""
    from hairgraph.cache_admin import scan

    tmp, db, cam = world
    code, err, _ = _prefer(tmp, "shared", _bob_afro_afro(db, cam), 0.0)
    assert code == 0, err
    labels = [item.label for item in scan(tmp / "cache") if item.kind == "piece"]
    assert labels.count("projection") == 1
    assert not [label for label in labels if label.endswith(" projection")]
    assert labels.count("full_projection") >= 1  # Retrieve's refined examples, shared too
