"""The editor's server (Starlette TestClient) on a small real graph: every endpoint, the same
retrieval as the graph's own Retrieve on the saved SVG, and bad requests refused with a 4xx
that change nothing, in memory or on disk."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from editor_world import fresh_copy, shared_world

PORT = 8765
BASE = f"http://127.0.0.1:{PORT}"
JSON = {"content-type": "application/json"}


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return shared_world(tmp_path_factory)


@pytest.fixture
def editor(world, tmp_path):
    """A fresh session on a copy of the graph folder, and a client addressed as a browser on
    127.0.0.1 would address it."""
    from starlette.testclient import TestClient

    from hairgraph.editor.app import create_app
    from hairgraph.editor.server import allowed_hosts
    from hairgraph.editor.session import EditSession

    w = fresh_copy(world, tmp_path)
    session = EditSession(w["graph"], {}, w["cache"], log=lambda text: None)
    client = TestClient(create_app(session, allowed_hosts("127.0.0.1", PORT)), base_url=BASE)
    return w, session, client


def post(client, path, body, **headers):
    return client.post(path, content=json.dumps(body), headers={**JSON, **headers})


def snapshot(folder):
    """Every file under ``folder`` with its bytes (what a refused request must not change)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


def test_state_starts_from_the_graphs_strokes_file(editor):
    w, session, client = editor
    st = client.get("/api/state").json()
    assert len(st["strokes"]) == 1 and st["saved"] and not st["can_undo"]
    assert st["save_path"] == "strokes/drawn.svg" and st["image_size"] == [256, 256]
    assert st["examples"] == ["bob_chin", "afro", "bob_chin__mirror", "afro__mirror"]
    first = st["strokes"][0]
    assert first["example"] == "bob_chin" and len(first["strand_uv"]) >= 2
    assert first["candidates"][0]["example"] == "bob_chin" and len(first["candidates"]) == 4
    for name in ("photo", "mask", "pose"):
        r = client.get(f"/api/layer/{name}.png")
        assert r.status_code == 200 and r.content[:8] == b"\x89PNG\r\n\x1a\n"
    assert client.get("/api/layer/nothing.png").status_code == 404
    page = client.get("/")
    assert page.status_code == 200 and "editor.js" in page.text
    assert client.get("/static/editor.js").status_code == 200
    assert "default-src 'self'" in page.headers["content-security-policy"]


def test_a_drawn_stroke_retrieves_what_the_graph_retrieves_from_the_saved_svg(editor):
    from hairgraph.cli import main

    w, session, client = editor
    for stroke in w["strokes"][1:]:
        r = post(client, "/api/strokes", {"points": stroke.tolist()})
        assert r.status_code == 200, r.text
    st = r.json()
    assert [s["example"] for s in st["strokes"]] == ["bob_chin", "bob_chin", "afro"]
    assert all(s["retrieve_ms"] >= 0 for s in st["strokes"]) and not st["saved"]
    r = post(client, "/api/save", {})
    assert r.status_code == 200 and r.json()["saved"] == "strokes/drawn.svg"
    assert r.json()["state"]["saved"]
    out = w["folder"] / "out"
    assert main(["run", str(w["graph"]), "--node", "ret", "-o", str(out), "--cache",
                 str(w["cache"]), "--progress", "none"]) == 0
    cooked = json.loads((out / "ret.retrieval.json").read_text())["strokes"]
    mine = session.retrieval().matches
    assert len(cooked) == len(mine) == 3
    for c, m in zip(cooked, mine, strict=True):
        assert (c["example"], c["strand"], c["distance_px"], c["mean_distance_px"]) == (
            m.example, m.strand, m.distance_px, m.mean_distance_px)
        assert [x["example"] for x in c["candidates"]] == [x.example for x in m.candidates]


def test_with_the_nearest_example_wired_the_editor_still_retrieves_what_the_graph_does(
        world, tmp_path):
    """On the graph wired as the shipped pipelines are (Retrieve prefer and Combine fallback
    from NearestExample), the editor applies the same near-tie preference: its picks equal
    the graph's Retrieve on the saved SVG, its nearest example the graph's NearestExample,
    and the preview builds with the fallback label."""
    from starlette.testclient import TestClient

    from hairgraph.cli import main
    from hairgraph.editor.app import create_app
    from hairgraph.editor.server import allowed_hosts
    from hairgraph.editor.session import EditSession

    w = fresh_copy(world, tmp_path)
    session = EditSession(w["folder"] / "g_prefer.yaml", {}, w["cache"], log=lambda t: None)
    assert session.parts.prefer and session.parts.fallback
    client = TestClient(create_app(session, allowed_hosts("127.0.0.1", PORT)), base_url=BASE)
    for stroke in w["strokes"][1:]:
        assert post(client, "/api/strokes", {"points": stroke.tolist()}).status_code == 200
    assert post(client, "/api/save", {}).status_code == 200
    assert client.get("/api/preview").status_code == 200
    out = w["folder"] / "out_prefer"
    assert main(["run", str(w["folder"] / "g_prefer.yaml"), "--node", "ret", "-o", str(out),
                 "--cache", str(w["cache"]), "--progress", "none"]) == 0
    cooked = json.loads((out / "ret.retrieval.json").read_text())["strokes"]
    mine = session.retrieval().matches
    assert [(c["example"], c["strand"]) for c in cooked] == [(m.example, m.strand)
                                                              for m in mine]
    # the same sums, to the rounding of the graph's strokes: the Strokes artifact stores the
    # prepared points to 0.001 px, which moves each of a stroke's m points by at most
    # 0.0005 √2 px and so its Eq. 1 sum by at most m times that (the editor keeps them exact)
    lengths = [round(c["distance_px"] / c["mean_distance_px"]) for c in cooked]
    for c, m, count in zip(cooked, mine, lengths, strict=True):
        assert abs(c["distance_px"] - m.distance_px) <= count * 0.0005 * 2 ** 0.5 + 1e-4
    choice = json.loads((out / "nearest.ranking.json").read_text())["value"]["choice"]
    assert session.matcher.names[session.nearest] == choice
    # each stroke's bounds started from its ranking's coarse pass (no search of their own)
    m = session.matcher
    assert len(m._bounds) == len(mine) and set(m._bounds) <= set(m._coarse)
    for key, bounds in m._bounds.items():
        assert bounds.exact[[c.example for c in m._coarse[key]]].all()


def test_undo_redo_delete_and_pin(editor):
    w, session, client = editor
    post(client, "/api/strokes", {"points": w["strokes"][2].tolist()})
    st = post(client, "/api/undo", {}).json()
    assert len(st["strokes"]) == 1 and st["can_redo"]
    st = post(client, "/api/redo", {}).json()
    assert len(st["strokes"]) == 2 and st["strokes"][1]["example"] == "afro"
    other = next(c["example"] for c in st["strokes"][1]["candidates"]
                 if c["example"] != "afro")
    st = post(client, "/api/pin", {"index": 1, "example": other}).json()
    assert st["strokes"][1]["example"] == other and st["strokes"][1]["pin"] == other
    assert [c["example"] for c in st["strokes"][1]["candidates"]][0] == "afro"  # to pick from
    assert len(st["strokes"][1]["candidates"]) == 4
    assert session.retrieval().matches[1].pinned
    st = post(client, "/api/pin", {"index": 1, "example": None}).json()
    assert st["strokes"][1]["example"] == "afro" and st["strokes"][1]["pin"] is None
    st = post(client, "/api/delete", {"index": 0}).json()
    assert [s["example"] for s in st["strokes"]] == ["afro"]
    st = post(client, "/api/undo", {}).json()
    assert [s["example"] for s in st["strokes"]] == ["bob_chin", "afro"]


def test_preview_pictures_change_with_the_strokes(editor):
    w, session, client = editor
    first = client.get("/api/preview").json()
    assert first["strands"] > 0 and first["version"] == session.history.version
    for key in ("front", "side", "back"):
        assert first[key].startswith("data:image/png;base64,")
    post(client, "/api/strokes", {"points": w["strokes"][2].tolist()})
    second = client.get("/api/preview").json()
    assert second["version"] == first["version"] + 1
    assert second["front"] != first["front"] and second["side"] != first["side"]
    assert set(second["stages"]) == {"combine", "grow", "render"}
    import base64

    strands = client.get("/api/preview3d").json()
    points = np.frombuffer(base64.b64decode(strands["points"]), np.float32)
    colors = np.frombuffer(base64.b64decode(strands["colors"]), np.uint8)
    k = strands["per_strand"]
    assert strands["version"] == second["version"] and k >= 2
    assert points.size == second["strands"] * k * 3 and colors.size == second["strands"] * 3
    assert np.isfinite(points).all() and np.ptp(points) > 50  # mm: strands, not a point
    head = client.get("/api/head3d").json()
    vertices = np.frombuffer(base64.b64decode(head["vertices"]), np.float32).reshape(-1, 3)
    faces = np.frombuffer(base64.b64decode(head["faces"]), np.uint32).reshape(-1, 3)
    assert len(vertices) > 1000 and faces.max() == len(vertices) - 1 and len(head["center"]) == 3


def test_cook_runs_the_graph_and_shows_the_final_strands(editor):
    w, session, client = editor
    post(client, "/api/strokes", {"points": w["strokes"][2].tolist()})
    r = post(client, "/api/cook", {})
    assert r.status_code == 200, r.text
    assert post(client, "/api/cook", {}).status_code in (200, 422)  # running: refused
    deadline = time.monotonic() + 120
    while (status := client.get("/api/cook").json())["state"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.2)
    assert status["state"] == "done", status["error"]
    assert status["fraction"] == 1.0 and status["final"] == "cut.hair"
    assert status["pictures"] == ["front", "side", "back"]
    for name in status["pictures"]:
        r = client.get(f"/api/cook/{name}.png")
        assert r.status_code == 200 and r.content[:4] == b"\x89PNG"
    assert "<path" in w["svg"].read_text() and w["svg"].read_text().count("<path") == 2


BAD_STROKES = [
    ({"points": [[10, 10]]}, 422),  # one point
    ({"points": [[10, 10], [10, 10], [10, 10]]}, 422),  # one distinct point
    ({"points": [[10, 10], [300, 20]]}, 422),  # outside the 256 px image
    ({"points": [[10, 10], [-3, 20]]}, 422),
    ({"points": [[10, 10], [20, 20]] * 10_001}, 422),  # too many points
    ({"points": [[10, 10], ["a", 20]]}, 400),
    ({"points": [[10, 10], [20, 20, 30]]}, 400),
    ({"points": [[10, 10], [True, 20]]}, 400),
    ({"points": "M 10 10 L 20 20"}, 400),
    ({}, 400),
]


def test_bad_requests_get_a_4xx_and_change_nothing(editor, tmp_path_factory):
    w, session, client = editor
    before, version = snapshot(w["folder"]), session.history.version
    outside = tmp_path_factory.mktemp("outside")
    (w["folder"] / "linked").symlink_to(outside, target_is_directory=True)
    (w["folder"] / "strokes" / "link.svg").symlink_to(outside / "x.svg")
    before = snapshot(w["folder"])
    for body, status in BAD_STROKES:
        assert post(client, "/api/strokes", body).status_code == status, body
    raw = [('{"points": [[1, 2], [NaN, 3]]}', 400), ('{"points": [[1, 2], [Infinity, 3]]}', 400),
           ('{"points": [[1, 2], [1e999, 3]]}', 422), ("not json", 400), ("[1, 2]", 400),
           ('{"points": ' + "[" * 100_000 + "]" * 100_000 + "}", 400)]
    for text, status in raw:
        assert client.post("/api/strokes", content=text, headers=JSON).status_code == status
    huge = json.dumps({"points": [[10.123456, 10.123456]] * 60_000})
    assert client.post("/api/strokes", content=huge, headers=JSON).status_code == 413

    def chunks():
        yield huge.encode()

    assert client.post("/api/strokes", content=chunks(), headers=JSON).status_code == 413
    good = json.dumps({"points": w["strokes"][2].tolist()})
    assert client.post("/api/strokes", content=good).status_code == 415  # not declared JSON
    for header in ({"origin": "http://evil.example"}, {"sec-fetch-site": "cross-site"}):
        r = client.post("/api/strokes", content=good, headers={**JSON, **header})
        assert r.status_code == 403
    r = client.get("/api/state", headers={"host": "evil.example:8765"})
    assert r.status_code == 403  # DNS rebinding: a name that is not ours
    for path in ("../escape.svg", "/tmp/escape.svg", str(outside / "x.svg"),
                 "strokes/../../escape.svg", "linked/x.svg", "strokes/link.svg", "notes.txt",
                 "", "a\0b.svg", "strokes", 7):
        r = post(client, "/api/save", {"path": path})
        assert 400 <= r.status_code < 500, path
    for body in ({"index": 5}, {"index": -1}, {"index": "0"}, {"index": 0, "example": "nope"},
                 {"index": 0, "example": 3}):
        assert 400 <= post(client, "/api/pin", body).status_code < 500, body
    assert 400 <= post(client, "/api/delete", {"index": 9}).status_code < 500
    far = {"points": [[3.0, 250.0], [20.0, 252.0], [40.0, 252.0]]}
    r = post(client, "/api/strokes", far)
    assert r.status_code == 422 and "no strand of the database comes near it" in r.json()["error"]
    assert snapshot(w["folder"]) == before and session.history.version == version
    assert list(outside.iterdir()) == []
    assert len(client.get("/api/state").json()["strokes"]) == 1


def test_save_writes_only_inside_the_folder_and_reads_back(editor):
    from hairgraph.hair.strokes import parse_svg_strokes

    w, session, client = editor
    post(client, "/api/strokes", {"points": w["strokes"][1].tolist()})
    r = post(client, "/api/save", {"path": "strokes/copy.svg"})
    assert r.status_code == 200 and not r.json()["state"]["saved"]  # not the graph's file
    raw = parse_svg_strokes((w["folder"] / "strokes" / "copy.svg").read_text(),
                            image_size=(256, 256))
    assert len(raw) == 2
    assert np.array_equal(raw[1], session.history.current[1].points)


def test_the_server_binds_to_localhost_unless_told_otherwise(editor):
    from hairgraph.editor.server import EditorServer, allowed_hosts

    w, session, client = editor
    server = EditorServer(session, port=0)
    try:
        assert server.sock.getsockname()[0] == "127.0.0.1"
        assert server.url == f"http://127.0.0.1:{server.port}/"
    finally:
        server.stop()
    assert allowed_hosts("127.0.0.1", 9000) == {"127.0.0.1:9000", "localhost:9000",
                                                "[::1]:9000"}


def test_cli_edit_errors_are_one_line(tmp_path, capsys):
    from hairgraph.cli import main

    assert main(["edit", str(tmp_path / "missing.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "graph file not found" in err[0]
    graph = tmp_path / "g.yaml"
    graph.write_text(json.dumps({"hairgraph": 1, "nodes": {
        "cam": {"type": "ManualCamera", "params": {"width": 64, "height": 64}}}}))
    assert main(["edit", str(graph)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exactly one Retrieve node" in err[0]
    assert main(["edit", str(graph), "--port", "70000"]) == 2
    capsys.readouterr()
    import socket

    with socket.socket() as busy:  # a busy port is said first, before any start-up work
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        assert main(["edit", str(graph), "--port", str(busy.getsockname()[1])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--port" in err[0] and "in use" in err[0]


def test_retrieval_time_is_reported_and_the_warm_up_stores_every_example(editor):
    w, session, client = editor
    lines = []
    session.log = lines.append
    st = post(client, "/api/strokes", {"points": w["strokes"][1].tolist()}).json()
    assert st["retrieval_ms"] > 0 and st["strokes"][-1]["retrieve_ms"] > 0
    assert len(lines) == 1 and "2 strokes retrieved in" in lines[0]
    m = session.matcher
    m.warm_up_thread.join(timeout=300)
    assert not m.warm_up_thread.is_alive() and m.warmed == len(m.names) == 4
    # every example's projection is stored: none needs projecting any more
    assert not any(m.projected.store_full(e) for e in range(len(m.names)))
    # ... and open: a stroke refining any of them reads no file (the sets are the ones kept)
    opened = {e: m.projected.full_set(e) for e in range(len(m.names))}
    assert all(m.projected.full_set(e) is s for e, s in opened.items())
    assert m.projected.full_cache >= len(m.names)
    # the warm-up's throwaway ranking is not memoised as a stroke
    assert len(m._memo) == len(session.history.current)


def test_a_stroke_waits_for_the_warm_ups_throwaway_ranking(editor, monkeypatch):
    """A stroke ranked while the warm-up's throwaway ranking runs starts after it, never
    beside it (they would share retrieval's worker threads and first compiles)."""
    import threading

    import hairgraph_nodes.retrieve as node
    from hairgraph.hair.strokes import prepare_stroke

    w, session, _ = editor
    m = session.matcher
    m.warm_up_thread.join(timeout=300)
    order, gate = [], threading.Event()

    def throwaway():
        order.append("throwaway starts")
        gate.wait(timeout=60)
        order.append("throwaway ends")

    real = node.coarse_ranking
    monkeypatch.setattr(m, "_first_ranking", throwaway)
    monkeypatch.setattr(node, "coarse_ranking",
                        lambda *a: order.append("stroke ranks") or real(*a))
    m.start_warm_up()
    stroke = prepare_stroke(w["strokes"][2], session.spacing)
    ranking = threading.Thread(target=m.match, args=(stroke, None, 1))
    ranking.start()
    ranking.join(timeout=0.5)
    assert ranking.is_alive() and "stroke ranks" not in order  # waiting for the throwaway
    gate.set()
    ranking.join(timeout=60)
    assert not ranking.is_alive()
    assert order[:3] == ["throwaway starts", "throwaway ends", "stroke ranks"]
    m.warm_up_thread.join(timeout=300)


def test_the_preferred_examples_ranking_is_memoised(world, monkeypatch):
    import hairgraph_nodes.retrieve as node
    from hairgraph.editor.session import EditSession
    from hairgraph.hair.strokes import prepare_stroke

    session = EditSession(world["graph"], {}, world["cache"], log=lambda t: None)
    m = session.matcher
    stroke = prepare_stroke(world["strokes"][2], session.spacing)
    match = m.match(stroke, None, 1)
    other = next(c.example for c in match.ranked[1:])
    calls = []
    real = node.rank_stroke
    monkeypatch.setattr(node, "rank_stroke", lambda s, p, pin, params: calls.append(pin) or real(
        s, p, pin, params))
    m.params = {**m.params, "prefer_within": 100.0}  # a near tie whatever the distances
    first, again = m.prefer(match, stroke, other), m.prefer(match, stroke, other)
    assert first == again and first.ranked[0].example == other
    assert calls == [other]  # ranked against the preferred example once
    assert first.ranked[0] == real(stroke, m.projected, other, m.params)[0]


def test_the_preview_keeps_the_examples_own_strands_as_grow_does(editor, monkeypatch):
    """Grow's own_strands in the preview (prefixes, the default): a preview strand whose
    example's own strand runs in that example's labels all the way is that strand, the
    others are regrown (regrow: all of them), each as it grows among all of them (to float32
    rounding); with
    prefixes the preview asks Grow's grow_keeping_own_strands for the own prefixes (grown on
    through the preview's field, at its step), which tests/test_grow_cut_nodes.py tests on
    strands that leave their label (here every preview strand is in its own label all the
    way)."""
    import hairgraph_nodes.grow as grow_node
    from hairgraph.hair.resample import resample_fixed

    _, session, _ = editor
    builder = session.preview_builder
    retrieval = session.retrieval(session.history.current, list(session._matches))
    assert builder.own_strands == "prefixes"
    handed = []
    real = grow_node.grow_keeping_own_strands

    def spy(*args):
        handed.append(args[8])
        return real(*args)

    monkeypatch.setattr(grow_node, "grow_keeping_own_strands", spy)
    built = {}
    try:
        for mode in ("prefixes", "examples", "regrow"):
            builder.own_strands = mode
            built[mode] = builder.build(retrieval)
    finally:
        builder.own_strands = "prefixes"
    assert handed == [True, False]  # prefixes grown on; examples: none
    kept, own_only, grown = built["prefixes"], built["examples"], built["regrow"]
    np.testing.assert_array_equal(kept.example, grown.example)
    np.testing.assert_array_equal(kept.points, own_only.points)
    same = np.zeros(len(kept.valid), bool)
    for e in np.unique(kept.example[kept.example >= 0]):
        x, valid = builder.db.strands(int(e))
        rows = np.flatnonzero(kept.example == e)
        own = resample_fixed(x[builder.index[rows]], kept.points.shape[1])
        same[rows] = valid[builder.index[rows]] & np.all(
            np.abs(kept.points[rows] - own) < 1e-4, axis=(1, 2))
    assert same.sum() > 0.1 * len(same)  # many strands are their example's own
    assert not np.array_equal(kept.points[same], grown.points[same])  # regrowth differs
    np.testing.assert_allclose(kept.points[~same], grown.points[~same], rtol=0, atol=1e-4)
