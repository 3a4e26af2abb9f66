"""The Retrieve node on a small real database: picks, pins, the projection memo, errors."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import hairgraph.errors
import hairgraph.hair.retrieval
import hairgraph.registry
from hairgraph.cli import main
from hairgraph.database import COARSE_STEP, Database
from hairgraph.hair.camera import camera_from_dict
from hairgraph.registry import build_registry
from hairgraph.testing import check_node_type
from hairgraph_nodes.retrieve import Retrieve, parse_pins

FIXTURES = Path(__file__).parent / "retrieve_fixture_nodes"
SIZE = 256
CAMERA = {"type": "ManualCamera", "params": {"width": SIZE, "height": SIZE}}
#: Nodes ``ex`` and ``db``: a database of bob_chin and afro (and mirrors), 400 roots, 8 mm.
SMALL_DATABASE = {
    "ex": {"type": "GenerateExamples",
           "params": {"styles": "bob_chin,afro", "roots": 400, "samples": 16, "workers": 1}},
    "db": {"type": "BuildDatabase", "inputs": {"examples": "ex"},
           "params": {"roots": 400, "samples": 16, "grid": 8.0, "preview_factor": 2,
                      "workers": 1, "contact_sheet": False}},
}


def registry():
    return build_registry(extra_folders=[FIXTURES], entry_points=False)


@pytest.fixture(autouse=True)
def with_fixture_nodes(monkeypatch):
    monkeypatch.setattr(hairgraph.registry, "_DEFAULT", registry())


def run(folder: Path, nodes: dict, cache: Path, *extra) -> tuple[int, str, Path]:
    """Run a graph (JSON is YAML) through the CLI: exit code, stderr, output folder."""
    import contextlib
    import io

    folder.mkdir(parents=True, exist_ok=True)
    graph = folder / "g.yaml"
    graph.write_text(json.dumps({"hairgraph": 1, "nodes": nodes}))
    out = folder / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(graph), "-o", str(out), "--cache", str(cache), *extra])
    return code, err.getvalue(), out


def strokes_file(path: Path, strokes, size=(SIZE, SIZE)) -> Path:
    doc = {"image": {"width": size[0], "height": size[1]},
           "strokes": [{"points": np.asarray(s).round(3).tolist()} for s in strokes]}
    path.write_text(json.dumps(doc))
    return path


def pick_strands(db, cam, e, side, count=1, margin=1.1):
    """``count`` long projected strands of example e, inside the image, their roots on
    ``side`` of x = 0 (away from the mirror image), kept in the coarse copy, mostly in view
    (the samples the head hides, which Retrieve leaves out, only at the root or the tip), each
    the brute-force best (by ``margin``) of every strand of the database as Retrieve sees
    them, for a stroke drawn along its visible samples: [(strand, (m, 2) px), ...]."""
    from hairgraph.hair.occlusion import hidden_samples
    from hairgraph.hair.retrieval import project_visible, stroke_distance
    from hairgraph.hair.strokes import prepare_stroke
    from hairgraph_nodes.retrieve import head_occlusion

    occlusion = head_occlusion(db, cam)  # the head as Retrieve's projection sees it

    def seen(i):  # example i's projected strands as Retrieve sees them
        x, valid = db.strands(i)
        uv, visible = project_visible(cam, x, occlusion)
        return uv, valid & visible

    x, valid = db.strands(e)
    uv, depth = cam.project(x)
    shown = ~hidden_samples(uv, depth, occlusion.zbuf)
    one_run = np.abs(np.diff(shown.astype(np.int8), axis=1)).sum(axis=1) <= 2
    in_view = one_run & (shown.mean(axis=1) >= 0.8) & ~(~shown[:, 0] & ~shown[:, -1])
    inside = np.all((uv > 2) & (uv < SIZE - 3), axis=(1, 2))
    length = np.linalg.norm(np.diff(uv, axis=1), axis=2).sum(axis=1)
    ok = (valid & inside & in_view & (side * x[:, 0, 0] > 30.0)
          & (np.arange(len(x)) % COARSE_STEP == 0))
    every = [seen(i) for i in range(len(db))]
    all_uv = np.concatenate([u for u, _ in every])
    all_valid = np.concatenate([v for _, v in every])
    picks = []
    longest = np.argsort(-length)
    for s in longest[ok[longest]][:40]:  # only strands that pass every test above
        stroke = uv[s][shown[s]]
        d = stroke_distance(prepare_stroke(stroke), all_uv, all_valid)
        own = e * len(x) + s
        if d[own] * margin < np.delete(d, own).min():
            picks.append((int(s), stroke))
            if len(picks) == count:
                return picks
    raise AssertionError(f"no {count} clear strands in example {e}")


def pick_strand(db, cam, e, side):
    """One strand of :func:`pick_strands`: (strand, (n, 2) px)."""
    return pick_strands(db, cam, e, side)[0]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("retrieve")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hairgraph.registry, "_DEFAULT", registry())
        code, err, out = run(tmp, {**SMALL_DATABASE, "cam": CAMERA}, tmp / "cache")
    assert code == 0, err
    shutil.copytree(tmp / "cache", tmp / "cache_db_only")  # no projection piece yet
    db = Database(out / "db.database")
    cam = camera_from_dict(json.loads((out / "cam.camera.json").read_text()))
    assert db.names == ["bob_chin", "afro", "bob_chin__mirror", "afro__mirror"]
    s0, uv0 = pick_strand(db, cam, 0, +1)
    s1, uv1 = pick_strand(db, cam, 1, -1)
    files = tmp / "files"
    files.mkdir()
    strokes_file(files / "one.json", [uv0])
    strokes_file(files / "two.json", [uv0, uv1])
    strokes_file(files / "size.json", [uv0], size=(300, 300))
    strokes_file(files / "far.json", [uv0, [[3, 252], [20, 252], [40, 252]]])
    import cv2

    photo = np.zeros((SIZE, SIZE, 3), np.uint8)
    photo[:, :, 2] = np.linspace(0, 255, SIZE, dtype=np.uint8)[None, :]  # a red ramp
    cv2.imwrite(str(files / "photo.png"), photo)
    cv2.imwrite(str(files / "small.png"), photo[:100, :120])
    empty = files / "empty.database"
    shutil.copytree(db.path, empty)
    manifest = json.loads((empty / "database.json").read_text())
    manifest["examples"] = []
    (empty / "database.json").write_text(json.dumps(manifest))
    return {"db": db, "cam": cam, "picks": [(0, s0), (1, s1)], "files": files,
            "cache": tmp / "cache", "cache_db_only": tmp / "cache_db_only", "empty": empty,
            "studio": studio_head(files / "studio", db)}


def studio_head(folder: Path, db, scale=1.1) -> Path:
    """A custom head description: the database's (standard) head ``scale`` times larger."""
    from types import SimpleNamespace

    from test_custom_head import export_head

    mesh = db.head_mesh()
    scalp = np.zeros(len(mesh["faces"]), bool)
    scalp[mesh["face_sets"]["scalp"]] = True
    head = SimpleNamespace(vertices=mesh["points"] * scale, faces=mesh["faces"],
                           scalp_faces=scalp,
                           landmarks=np.asarray(mesh["metadata"]["landmarks"]) * scale)
    return export_head(folder, head)


def graph(world, strokes="two.json", params=None, database=None, camera=None,
          strokes_node=None, photo=None):
    nodes = {
        "db": {"type": "OpenDatabase", "params": {"path": str(database or world["db"].path)}},
        "cam": camera or CAMERA,
        "strokes": strokes_node or {"type": "Strokes",
                                    "params": {"path": str(world["files"] / strokes)}},
        "ret": {"type": "Retrieve", "inputs": {"database": "db", "camera": "cam",
                                              "strokes": "strokes"},
                "params": params or {}},
    }
    if photo:
        nodes["photo"] = {"type": "Photo", "params": {"path": str(world["files"] / photo)}}
        nodes["ret"]["inputs"]["image"] = "photo"
    return nodes


def read_outputs(out: Path, node="ret"):
    from hairgraph.usd_io import read_strands

    doc = json.loads((out / f"{node}.retrieval.json").read_text())
    return doc["strokes"], read_strands(out / f"{node}.matched.usdc")


def test_node_contract():
    assert check_node_type(Retrieve) == []


def test_pin_syntax():
    assert parse_pins([]) == {} and parse_pins(["2=bob_chin", "3 = afro"]) == {1: "bob_chin",
                                                                              2: "afro"}
    for bad in (["bob_chin"], ["0=afro"], ["x=afro"], ["2="], ["1=a", "1=b"]):
        with pytest.raises(hairgraph.errors.DataError):
            parse_pins(bad)


def test_strokes_drawn_along_strands_retrieve_them(world, tmp_path):
    code, err, out = run(tmp_path, graph(world), world["cache"])
    assert code == 0, err
    matches, matched = read_outputs(out)
    db = world["db"]
    assert [(m["example_index"], m["strand"]) for m in matches] == world["picks"]
    assert [m["example"] for m in matches] == ["bob_chin", "afro"]
    for m in matches:
        assert m["mean_distance_px"] < 3.0 and not m["pinned"] and not m["mirrored"]
        assert len(m["candidates"]) == 3  # keep 5, but the database has 4 examples
        assert all(c["distance_px"] >= m["distance_px"] for c in m["candidates"])
    assert list(matched.primvars["exampleId"]) == [0, 1]
    colors = matched.primvars["displayColor"]
    assert colors.shape == (2, 3) and not np.allclose(colors[0], colors[1])
    for k, (e, s) in enumerate(world["picks"]):
        assert np.allclose(matched.strand(k), db.strands(e)[0][s], atol=1e-3)
    import cv2

    overlay = cv2.imread(str(out / "ret.overlay.png"))
    assert overlay.shape == (SIZE, SIZE, 3) and (overlay != 235).any()


def test_pin_forces_the_example(world, tmp_path):
    code, err, out = run(tmp_path, graph(world, params={"pin": ["1=afro__mirror"]}),
                         world["cache"])
    assert code == 0, err
    matches, matched = read_outputs(out)
    assert matches[0]["example"] == "afro__mirror" and matches[0]["pinned"]
    assert matches[0]["mirrored"] and matches[0]["candidates"] == []
    assert (matches[1]["example_index"], matches[1]["strand"]) == world["picks"][1]
    assert list(matched.primvars["exampleId"]) == [3, 1]


def test_projection_is_memoised_across_strokes(world, tmp_path, monkeypatch):
    from hairgraph.hair.retrieval import _Grid

    calls = {"coarse": 0, "project": 0, "grid": 0, "strands": 0}
    coarse, project = Database.coarse, hairgraph.hair.retrieval.project_coarse
    strands, grid = Database.strands, _Grid.build.__func__

    def counting(name, fn):
        def wrapper(*args, **kwargs):
            calls[name] += 1
            return fn(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(Database, "coarse", counting("coarse", coarse))
    monkeypatch.setattr(Database, "strands", counting("strands", strands))
    monkeypatch.setattr(hairgraph.hair.retrieval, "project_coarse", counting("project", project))
    monkeypatch.setattr(_Grid, "build", classmethod(counting("grid", grid)))
    cache = tmp_path / "cache"
    shutil.copytree(world["cache_db_only"], cache)  # the database is cached, not projected
    code, err, out = run(tmp_path / "a", graph(world, "one.json"), cache)
    assert code == 0, err
    # the coarse copy's grid, and one per refined example (all 4: keep 5, refine 4)
    assert calls == {"coarse": 1, "project": 1, "grid": 5, "strands": 4}
    first = read_outputs(out)[0]
    assert len(first) == 1
    code, err, out = run(tmp_path / "b", graph(world, "two.json"), cache)
    assert code == 0, err
    second = read_outputs(out)[0]
    assert len(second) == 2  # Retrieve re-cooked for the new stroke ...
    assert second[0] == first[0] and [(m["example_index"], m["strand"]) for m in second] == \
        world["picks"]
    # ... but loaded the projection, its sample grid and the projected full-resolution
    # examples from the memo pieces; only the matched strands' examples are read again
    chosen = len({e for e, _ in world["picks"]})
    assert calls == {"coarse": 1, "project": 1, "grid": 5, "strands": 4 + chosen}
    code, err, out = run(tmp_path / "c", graph(world, "two.json", camera={
        "type": "ManualCamera", "params": {"width": SIZE, "height": SIZE, "yaw": 10.0}}), cache)
    assert code == 0, err
    assert calls["coarse"] == 2 and calls["project"] == 2  # a new camera: projected again
    assert calls["grid"] == 10 and calls["strands"] == 8 + chosen


def test_direction_variant_and_coarse_only(world, tmp_path):
    code, err, out = run(tmp_path, graph(world, params={"direction": True, "refine": 0,
                                                        "keep": 2}), world["cache"])
    assert code == 0, err
    matches, _ = read_outputs(out)
    assert [m["example_index"] for m in matches] == [0, 1]
    assert all(len(m["candidates"]) == 1 for m in matches)


def test_overlay_on_the_photo(world, tmp_path):
    import cv2

    code, err, out = run(tmp_path, graph(world, photo="photo.png"), world["cache"])
    assert code == 0, err
    overlay = cv2.imread(str(out / "ret.overlay.png"))
    assert overlay.shape == (SIZE, SIZE, 3)
    assert overlay[-1, -1, 2] > 200 and overlay[-1, 0, 2] < 30  # the photo's ramp is there
    matches, _ = read_outputs(out)
    assert [(m["example_index"], m["strand"]) for m in matches] == world["picks"]


@pytest.mark.parametrize("case,needle", [
    ("no_strokes", "inputs.strokes: there are no strokes"),
    ("size", "inputs.strokes: the strokes were drawn on a 300x300 image"),
    ("no_hair", "inputs.camera: the camera sees no hair"),
    ("pin_unknown", "params.pin: stroke 1: no example named 'bob_chn' in the database "
                    "(near: bob_chin"),
    ("pin_stroke", "params.pin: stroke 3 is pinned but there are 2 strokes"),
    ("pin_syntax", "params.pin: 'afro' is not"),
    ("far", "stroke 2: no strand of the database comes near it"),
    ("empty_db", "inputs.database: "),
    ("image_size", "inputs.image: the image is 120x100 but the camera's is 256x256"),
    ("other_head", "inputs.camera: the camera was posed on head 'studio/head.json (sha256:"),
])
def test_errors_exit_2_with_one_line(world, tmp_path, case, needle):
    g = {
        "no_strokes": lambda: graph(world, strokes_node={"type": "EmptyStrokes"}),
        "size": lambda: graph(world, "size.json"),
        "no_hair": lambda: graph(world, camera={"type": "ManualCamera", "params": {
            "width": SIZE, "height": SIZE, "origin": [3000.0, 3000.0]}}),
        "pin_unknown": lambda: graph(world, params={"pin": ["1=bob_chn"]}),
        "pin_stroke": lambda: graph(world, params={"pin": ["3=afro"]}),
        "pin_syntax": lambda: graph(world, params={"pin": ["afro"]}),
        "far": lambda: graph(world, "far.json"),
        "empty_db": lambda: graph(world, database=world["empty"]),
        "image_size": lambda: graph(world, photo="small.png"),
        "other_head": lambda: graph(world, camera={"type": "ManualCamera", "params": {
            "width": SIZE, "height": SIZE, "head": str(world["studio"])}}),
    }[case]()
    code, err, _ = run(tmp_path, g, world["cache"])
    assert code == 2, err
    assert "node 'ret'" in err and needle in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def proposed(world, name: str) -> dict:
    return {"type": "ProposedStrokes", "params": {"path": str(world["files"] / name)}}


def test_a_far_proposed_stroke_is_dropped_with_a_warning(world, tmp_path):
    """far.json: stroke 1 along a strand, stroke 2 a line in the image's corner no strand
    comes near. Drawn, it is an error (above); proposed, it is dropped and the rest is the
    same retrieval as stroke 1 alone (the fixture reads the points as they are: no
    resampling)."""
    code, err, out = run(tmp_path / "far", graph(world, strokes_node=proposed(world,
                                                                              "far.json")),
                         world["cache"])
    assert code == 0, err
    matches, matched = read_outputs(out)
    one_code, one_err, one_out = run(tmp_path / "one", graph(
        world, strokes_node=proposed(world, "one.json")), world["cache"])
    assert one_code == 0, one_err
    alone, _ = read_outputs(one_out)
    assert [m["stroke"] for m in matches] == [0] and len(matched.counts) == 1
    assert [(m["example_index"], m["strand"]) for m in matches] == world["picks"][:1]
    assert matches[0]["distance_px"] == alone[0]["distance_px"]
    warning = (out / "ret.warnings.txt").read_text()
    assert warning.startswith("stroke 2: no strand of the database comes near it")
    assert "dropped (a proposed stroke)" in warning


def test_when_every_proposed_stroke_is_far_the_cook_fails(world, tmp_path):
    files = world["files"]
    strokes_file(files / "all_far.json", [[[3, 252], [20, 252], [40, 252]]])
    code, err, _ = run(tmp_path, graph(world, strokes_node=proposed(world, "all_far.json")),
                       world["cache"])
    assert code == 2, err
    assert ("inputs.strokes: no proposed stroke comes near the database: stroke 1: no strand "
            "of the database comes near it") in err
    assert err.count("\n") == 1 and "Traceback" not in err


# ------------------------------------------------------------------ one head for both inputs


def cache_files(cache: Path) -> set[Path]:
    """Every entry, memo piece and temporary file of a cache (not its lock files)."""
    return {f for sub in ("entries", "memo", "tmp") for f in (cache / sub).rglob("*")}


def test_a_camera_posed_on_another_head_is_refused_and_nothing_is_written(world, tmp_path):
    """HeadPose on a custom head, a database built on the standard head: exit 2, one line
    naming the node, the field and both heads; no Retrieve entry or memo piece is left."""
    from hairgraph.custom_head import read_head_description
    from hairgraph.hair.head_id import custom_head_id

    studio = world["studio"]
    nodes = graph(world, photo="photo.png", camera={
        "type": "HeadPose", "inputs": {"image": "photo"},
        "params": {"method": "manual", "head": str(studio)}})
    cache = tmp_path / "cache"
    shutil.copytree(world["cache_db_only"], cache)
    for node in ("db", "cam", "strokes"):  # all Retrieve reads is cooked and cached first
        code, err, out = run(tmp_path / node, nodes, cache, "--node", node)
        assert code == 0, err
    camera = json.loads((tmp_path / "cam" / "out" / "cam.camera.json").read_text())
    head = read_head_description(studio)
    assert camera["head"] == custom_head_id(studio, head.vertices, head.faces).to_dict()
    assert camera["head"]["name"] == "studio/head.json"
    before = cache_files(cache)
    code, err, out = run(tmp_path / "ret", nodes, cache)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert (f"node 'ret': inputs.camera: the camera was posed on head 'studio/head.json "
            f"({camera['head']['digest']})' but the database was built on head 'standard': "
            "pose the camera on the database's head") in err, err
    assert cache_files(cache) == before
    assert not (out / "ret.retrieval.json").exists()


@pytest.fixture(scope="module")
def studio_world(world, tmp_path_factory):
    """A small database built on the custom head, and a stroke along one of its strands."""
    tmp = tmp_path_factory.mktemp("studio")
    head = str(world["studio"])
    small = {"roots": 400, "samples": 16, "workers": 1, "head": head}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hairgraph.registry, "_DEFAULT", registry())
        code, err, out = run(tmp, {
            "ex": {"type": "GenerateExamples", "params": {"styles": "bob_chin", **small}},
            "db": {"type": "BuildDatabase", "inputs": {"examples": "ex"},
                   "params": {"grid": 8.0, "preview_factor": 2, "contact_sheet": False,
                              **small}},
            "cam": {**CAMERA, "params": {**CAMERA["params"], "head": head}}}, tmp / "cache")
    assert code == 0, err
    db = Database(out / "db.database")
    cam = camera_from_dict(json.loads((out / "cam.camera.json").read_text()))
    strand, uv = pick_strand(db, cam, 0, +1)
    strokes_file(world["files"] / "studio.json", [uv])
    return {"db": db, "cache": tmp / "cache", "head": head, "pick": (0, strand)}


def test_the_database_knows_the_custom_head_it_was_built_on(world, studio_world):
    from hairgraph.custom_head import read_head_description
    from hairgraph.hair.head_id import STANDARD_HEAD, custom_head_id

    head = read_head_description(studio_world["head"])
    built_on = studio_world["db"].head_id()  # digested from the database's head.usdc
    assert built_on == custom_head_id(studio_world["head"], head.vertices, head.faces)
    assert built_on != STANDARD_HEAD and world["db"].head_id() == STANDARD_HEAD


def test_a_camera_on_the_database_head_retrieves(world, studio_world, tmp_path):
    """Camera and database on the same custom head: the check passes and the strand the
    stroke was drawn along comes back; the standard head's camera is refused."""
    db = studio_world["db"]
    camera = {**CAMERA, "params": {**CAMERA["params"], "head": studio_world["head"]}}
    nodes = graph(world, "studio.json", database=db.path, camera=camera)
    code, err, out = run(tmp_path / "same", nodes, studio_world["cache"])
    assert code == 0, err
    matches, _ = read_outputs(out)
    assert [(m["example_index"], m["strand"]) for m in matches] == [studio_world["pick"]]
    code, err, _ = run(tmp_path / "other", graph(world, "studio.json", database=db.path),
                       studio_world["cache"])
    assert code == 2 and err.count("\n") == 1, err
    assert (f"node 'ret': inputs.camera: the camera was posed on head 'standard' but the "
            f"database was built on head 'studio/head.json ({db.head_id().digest})'") in err, err


# ---------------------------------------------------- sweep: projected strands come back


SWEEP_POSES = ({}, {"yaw": 30.0, "pitch": 10.0}, {"yaw": -40.0, "roll": 10.0})
PER_EXAMPLE = 2


@pytest.fixture(scope="module")
def sweep(world, tmp_path_factory):
    """Per camera pose, strokes drawn along PER_EXAMPLE strands of every example (mirrors
    included), and the Retrieve graph of all poses."""
    tmp = tmp_path_factory.mktemp("sweep")
    db = world["db"]
    cameras = {f"cam{k}": {"type": "ManualCamera",
                           "params": {"width": SIZE, "height": SIZE, **pose}}
               for k, pose in enumerate(SWEEP_POSES)}
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hairgraph.registry, "_DEFAULT", registry())
        code, err, out = run(tmp / "cameras", cameras, world["cache"])
    assert code == 0, err
    nodes = {"db": {"type": "OpenDatabase", "params": {"path": str(db.path)}}, **cameras}
    picks = {}
    for k in range(len(SWEEP_POSES)):
        cam = camera_from_dict(json.loads((out / f"cam{k}.camera.json").read_text()))
        strokes = []
        for e in range(len(db)):
            # Retrieve refines all 4 examples, so its search is exact at full resolution: a
            # 2 % margin is enough (fewer strands are clear by 10 % once hidden samples go)
            for s, uv in pick_strands(db, cam, e, +1 if e % 2 == 0 else -1, PER_EXAMPLE,
                                      margin=1.02):
                picks.setdefault(k, []).append((e, s))
                strokes.append(uv)
        path = strokes_file(tmp / f"sweep{k}.json", strokes)
        nodes[f"strokes{k}"] = {"type": "Strokes", "params": {"path": str(path)}}
        nodes[f"ret{k}"] = {"type": "Retrieve", "inputs": {
            "database": "db", "camera": f"cam{k}", "strokes": f"strokes{k}"}}
    return {"nodes": nodes, "picks": picks}


def test_sweep_strokes_along_database_strands_retrieve_them(world, sweep, tmp_path):
    """>= 20 strokes, each the projection of a database strand, half of them on mirrored
    examples, under three camera poses: the Retrieve node returns that example and strand."""
    db, picks = world["db"], sweep["picks"]
    cases = [ep for k in picks for ep in picks[k]]
    assert len(picks) == 3 and len(cases) >= 20
    assert sum(db.source_index(e)[1] for e, _ in cases) >= len(cases) // 2
    code, err, out = run(tmp_path, sweep["nodes"], world["cache"])
    assert code == 0, err
    for k, want in picks.items():
        matches, matched = read_outputs(out, f"ret{k}")
        assert [(m["example_index"], m["strand"]) for m in matches] == want, k
        assert [m["example"] for m in matches] == [db.names[e] for e, _ in want]
        assert [m["mirrored"] for m in matches] == [db.source_index(e)[1] for e, _ in want]
        for i, (e, s) in enumerate(want):
            assert np.allclose(matched.strand(i), db.strands(e)[0][s], atol=1e-3)


def test_stored_arrays_come_back_memory_mapped_and_read_ahead(tmp_path, monkeypatch):
    """A stored projection reads back as it was saved, memory-mapped, and every file is
    handed to the kernel's read-ahead first (so first touches do not fault it in page by
    page)."""
    import os

    from hairgraph_nodes.retrieve import load_arrays, save_arrays

    arrays = {"uv": np.arange(24, dtype=np.float32).reshape(3, 4, 2),
              "valid": np.array([True, False, True])}
    save_arrays(tmp_path, arrays)
    advised = []
    if hasattr(os, "posix_fadvise"):
        real = os.posix_fadvise
        monkeypatch.setattr(os, "posix_fadvise", lambda fd, off, n, how: advised.append(
            (os.readlink(f"/proc/self/fd/{fd}"), how)) or real(fd, off, n, how))
    back = load_arrays(tmp_path)
    assert back.keys() == arrays.keys()
    for k, v in arrays.items():
        np.testing.assert_array_equal(back[k], v)
        assert back[k].base is not None and not back[k].flags.writeable  # a read-only map
    if hasattr(os, "posix_fadvise"):
        assert sorted(advised) == sorted((str(tmp_path / f"{k}.npy"), os.POSIX_FADV_WILLNEED)
                                         for k in arrays)
