"""A small graph for the editor tests: the small retrieval database (bob_chin and afro, 400
roots), a 256 px photo with a hair mask, a manual camera, Strokes -> Retrieve -> Combine ->
Grow -> Cut (preview sizes, so Cook is quick; ``g_prefer.yaml`` adds NearestExample as the
shipped pipelines do), and strokes drawn along known strands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from test_retrieve_node import CAMERA, SIZE, SMALL_DATABASE, pick_strands


def graph_nodes(prefer: bool = False) -> dict:
    """The editor test graph; ``prefer`` wires it as the shipped pipelines are: the nearest
    example takes the strokes' near-ties and the hair no stroke reaches."""
    nodes = {
        **SMALL_DATABASE,
        "cam": CAMERA,
        "photo": {"type": "Photo", "params": {"path": "photo.png"}},
        "mask": {"type": "HairMask", "inputs": {"image": "photo"},
                 "params": {"method": "file", "path": "mask.png"}},
        "strokes": {"type": "Strokes", "inputs": {"image": "photo"},
                    "params": {"path": "strokes/drawn.svg"}},
        "ret": {"type": "Retrieve", "inputs": {"database": "db", "camera": "cam",
                                              "strokes": "strokes", "image": "photo"}},
        "combine": {"type": "Combine", "inputs": {"retrieval": "ret.retrieval",
                                                  "database": "db"},
                    "params": {"preview": True}},
        "grow": {"type": "Grow", "inputs": {"field": "combine.field", "database": "db",
                                            "labels": "combine.labels"},
                 "params": {"preview": True}},
        "cut": {"type": "Cut", "inputs": {"hair": "grow", "camera": "cam", "mask": "mask.mask",
                                          "database": "db"}},
    }
    if prefer:
        nodes["nearest"] = {"type": "NearestExample", "inputs": {
            "database": "db", "camera": "cam", "strokes": "strokes"}}
        nodes["ret"]["inputs"]["prefer"] = "nearest.ranking"
        nodes["combine"]["inputs"]["fallback"] = "nearest.ranking"
    return nodes


_WORLDS: dict[str, dict] = {}


def shared_world(tmp_path_factory) -> dict:
    """One :func:`make_world` per test session (the database build takes ~30 s), shared by
    the editor test modules; each test copies what it writes to (see :func:`fresh_copy`)."""
    if "world" not in _WORLDS:
        _WORLDS["world"] = make_world(tmp_path_factory.mktemp("editor_world"))
    return _WORLDS["world"]


def fresh_copy(world: dict, folder: Path) -> dict:
    """The world's graph folder copied to ``folder`` (the cache shared, read and written
    through the cache's own locking), so a test's saves never touch another's files."""
    import shutil

    for name in ("g.yaml", "g_prefer.yaml", "photo.png", "mask.png"):
        shutil.copy(world["folder"] / name, folder / name)
    shutil.copytree(world["folder"] / "strokes", folder / "strokes")
    return {**world, "folder": folder, "graph": folder / "g.yaml",
            "svg": folder / "strokes" / "drawn.svg"}


def make_world(folder: Path) -> dict:
    """Write the graph folder (graph, photo, mask, one initial stroke) and cook the database
    into ``folder/cache``; returns paths, the database, the camera and three strands' strokes
    (projected strands of bob_chin and afro, px)."""
    import cv2

    from hairgraph.cli import main
    from hairgraph.database import Database
    from hairgraph.hair.camera import camera_from_dict
    from hairgraph.hair.strokes import strokes_to_svg

    folder.mkdir(parents=True, exist_ok=True)
    photo = np.zeros((SIZE, SIZE, 3), np.uint8)
    photo[:, :, 1] = np.linspace(40, 200, SIZE, dtype=np.uint8)[:, None]
    cv2.imwrite(str(folder / "photo.png"), photo)
    mask = np.zeros((SIZE, SIZE), np.uint8)
    cv2.circle(mask, (SIZE // 2, SIZE // 2 - 20), 90, 255, -1)
    cv2.imwrite(str(folder / "mask.png"), mask)
    (folder / "strokes").mkdir(exist_ok=True)
    cache = folder / "cache"
    boot = folder / "boot"
    boot.mkdir(exist_ok=True)
    (boot / "g.yaml").write_text(json.dumps({"hairgraph": 1,
                                             "nodes": {**SMALL_DATABASE, "cam": CAMERA}}))
    assert main(["run", str(boot / "g.yaml"), "-o", str(boot / "out"), "--cache", str(cache),
                 "--progress", "none"]) == 0
    db = Database(boot / "out" / "db.database")
    cam = camera_from_dict(json.loads((boot / "out" / "cam.camera.json").read_text()))
    picks = [uv for _, uv in pick_strands(db, cam, 0, +1, count=2)]
    picks.append(pick_strands(db, cam, 1, -1)[0][1])
    strokes = [np.asarray(p, np.float64)[::2] for p in picks]  # as a hand would: fewer points
    (folder / "strokes" / "drawn.svg").write_text(strokes_to_svg(strokes[:1], (SIZE, SIZE)))
    (folder / "g.yaml").write_text(json.dumps({"hairgraph": 1, "name": "editor_test",
                                               "nodes": graph_nodes(),
                                               "outputs": {"hair": "cut.hair"}}))
    (folder / "g_prefer.yaml").write_text(json.dumps({
        "hairgraph": 1, "name": "editor_test_prefer", "nodes": graph_nodes(prefer=True),
        "outputs": {"hair": "cut.hair"}}))
    return {"folder": folder, "graph": folder / "g.yaml", "cache": cache, "db": db,
            "cam": cam, "strokes": strokes, "svg": folder / "strokes" / "drawn.svg"}
