"""A studio's own head (mesh + scalp selection + landmarks) in place of the standard head."""

import json

import numpy as np
import pytest

from hairgraph.cook import Cooker
from hairgraph.custom_head import HeadError, read_head_description
from hairgraph.graph import load_graph
from hairgraph.hair.head import build_standard_head
from hairgraph.usd_io import read_strands

from helpers import fixture_registry, write


def export_head(folder, head, scale=1.0, drop_face=False, shift=0.0):
    """Write a head description of ``head`` as a studio would: OBJ + scalp list + landmarks."""
    folder.mkdir(parents=True, exist_ok=True)
    faces = head.faces[:-1] if drop_face else head.faces
    v = head.vertices / scale + np.array([shift, 0.0, 0.0])
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (folder / "head.obj").write_text("\n".join(lines) + "\n")
    (folder / "scalp.json").write_text(json.dumps(np.flatnonzero(head.scalp_faces).tolist()))
    (folder / "landmarks.json").write_text(json.dumps((head.landmarks / scale).tolist()))
    desc = {"mesh": "head.obj", "scalp": "scalp.json", "landmarks": "landmarks.json",
            "scale": scale}
    (folder / "head.json").write_text(json.dumps(desc))
    return folder / "head.json"


@pytest.fixture(scope="module")
def standard():
    return build_standard_head()


def test_a_described_head_reads_back_as_the_head_it_describes(tmp_path, standard):
    head = read_head_description(export_head(tmp_path / "h", standard, scale=10.0))  # cm
    np.testing.assert_allclose(head.vertices, standard.vertices, atol=1e-3)
    assert np.array_equal(head.scalp_faces, standard.scalp_faces)
    np.testing.assert_allclose(head.landmarks, standard.landmarks, atol=1e-3)
    assert np.allclose(head.vertices[head.mirror_vertex], head.vertices * [-1, 1, 1], atol=1e-3)
    assert abs(head.face_width_mm - standard.face_width_mm) < 1e-3
    assert np.all((head.vertex_normals * standard.vertex_normals).sum(1) > 0.9)


@pytest.mark.parametrize("problem,needle", [
    ("open", "not closed"), ("asymmetric", "not symmetric"), ("landmarks", "68 finite"),
    ("scalp", "neither a file nor a face set"),
])
def test_unusable_heads_are_clear_errors(tmp_path, standard, problem, needle):
    path = export_head(tmp_path / "h", standard, drop_face=problem == "open",
                       shift=5.0 if problem == "asymmetric" else 0.0)
    doc = json.loads(path.read_text())
    if problem == "landmarks":
        (tmp_path / "h" / "landmarks.json").write_text("[[0, 0, 0]]")
    if problem == "scalp":
        doc["scalp"] = "no_such_set"
    path.write_text(json.dumps(doc))
    with pytest.raises(HeadError, match=needle) as info:
        read_head_description(path)
    assert "\n" not in str(info.value)


def test_nodes_grow_hair_on_a_custom_head(tmp_path, standard):
    desc = export_head(tmp_path / "studio", standard)
    g = write(tmp_path / "g.yaml", f"""
        hairgraph: 1
        nodes:
          hair: {{type: GenerateStyle, params: {{style: bob_chin, roots: 1200, head: {desc}}}}}
    """)
    out = tmp_path / "out"
    graph = load_graph(g, registry=fixture_registry())
    Cooker(graph, cache_dir=tmp_path / "c").run(out)
    hair = read_strands(out / "hair.hair.usdc")
    assert 900 < hair.num_strands <= 1200
    # Changing the head's landmark file changes the key: the head enters the cache key.
    key = Cooker(graph, cache_dir=tmp_path / "c").key("hair")
    lm = json.loads((tmp_path / "studio" / "landmarks.json").read_text())
    lm[0][0] += 0.5
    (tmp_path / "studio" / "landmarks.json").write_text(json.dumps(lm))
    graph = load_graph(g, registry=fixture_registry())
    assert Cooker(graph, cache_dir=tmp_path / "c").key("hair") != key
