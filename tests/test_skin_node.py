"""The Skin node in a real graph: hair and guides read from USD files (ReadStrands), the guides
moved rigidly or overridden by an artist's layer, and the inputs Skin must refuse."""


import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairgraph.errors import DataError
from hairgraph.hair.resample import arc_lengths
from hairgraph.registry import build_registry
from hairgraph.strands import Strands
from hairgraph.testing import check_node_type
from hairgraph.usd_io import read_strands, write_strands

from helpers import cook_graph

CLUSTERS, MEMBERS, SAMPLES = 3, 6, 24
FADE = 20.0  # mm, Skin's default root fade

GRAPH = """
    hairgraph: 1
    nodes:
      hair: {{type: ReadStrands, params: {{path: hair.usda}}}}
      guides: {{type: ReadStrands, params: {{path: guides.usda}}{override}}}
      skin: {{type: Skin, inputs: {{hair: hair, guides: guides}}}}
"""

OVERRIDE = """#usda 1.0
over "Hair" {{
    over "Strands" {{
        point3f[] points = [{points}]
    }}
}}
"""


def clustered_hair() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three bent clusters above a sphere: members (C M, n, 3) mm, labels, centre index."""
    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, SAMPLES)[:, None]
    members, labels, centre = [], [], []
    for c in range(CLUSTERS):
        root = np.array([60.0 * (c - 1), 90.0, 0.0])
        path = root + 150.0 * t * np.array([0.2, -1.0, 0.3]) + 25.0 * np.sin(3 * t) * [1, 0, 0]
        centre.append(len(members))
        for m in range(MEMBERS):
            offset = np.zeros(3) if m == 0 else rng.normal(0.0, 2.0, 3)
            members.append(path + offset)
            labels.append(c)
    return np.array(members, np.float32), np.array(labels, np.int32), np.array(centre)


def guides_of(x: np.ndarray, centre: np.ndarray) -> Strands:
    k = len(centre)
    return Strands.from_fixed(x[centre], purpose="guide",
                              primvars={"clusterId": np.arange(k, dtype=np.int32),
                                        "centreStrand": centre.astype(np.int32)})


def rigid(points: np.ndarray, angle_deg: float, about: np.ndarray, shift) -> np.ndarray:
    r = Rotation.from_rotvec(np.radians(angle_deg) * np.array([0.3, 1.0, 0.2]) / 1.063)
    return (r.apply(points.reshape(-1, 3) - about) + about + shift).reshape(points.shape)


def cook(folder, override: str = "") -> dict:
    return cook_graph(folder, GRAPH.format(override=override)).results


@pytest.fixture()
def scene(tmp_path):
    x, labels, centre = clustered_hair()
    write_strands(Strands.from_fixed(x, primvars={"clusterId": labels}), tmp_path / "hair.usda")
    return tmp_path, x, labels, centre


def test_the_node_type_is_well_formed():
    assert check_node_type(build_registry(entry_points=False).get("Skin")) == []


def test_unchanged_guides_leave_the_hair_unchanged(scene):
    folder, x, labels, centre = scene
    write_strands(guides_of(x, centre), folder / "guides.usda")
    cook(folder)
    out = read_strands(folder / "out" / "skin.hair.usdc")
    assert np.abs(out.fixed_points() - x).max() < 1e-4
    np.testing.assert_array_equal(out.primvars["clusterId"], labels)
    assert out.guides is not None and out.guides.purpose == "guide"
    assert out.guides.num_strands == CLUSTERS


def test_a_rigid_motion_of_one_guide_moves_its_cluster_rigidly_and_no_other(scene):
    folder, x, labels, centre = scene
    g = x[centre].copy()
    root = g[1, 0].astype(np.float64)
    g[1] = rigid(g[1], 25.0, root, [0.0, 0.0, 0.0])
    write_strands(Strands.from_fixed(g, purpose="guide", primvars={
        "clusterId": np.arange(CLUSTERS, dtype=np.int32),
        "centreStrand": centre.astype(np.int32)}), folder / "guides.usda")
    cook(folder)
    out = read_strands(folder / "out" / "skin.hair.usdc").fixed_points()
    moved = labels == 1
    assert np.abs(out[~moved] - x[~moved]).max() < 1e-4
    expect = rigid(x[moved].astype(np.float64), 25.0, root, [0.0, 0.0, 0.0])
    beyond_fade = arc_lengths(x[moved]) > FADE + 1.0
    err = np.linalg.norm(out[moved] - expect, axis=-1)
    assert err[beyond_fade].max() < 1e-3  # rigid, to float32 rounding of the layers
    assert np.abs(out[moved][:, 0] - x[moved][:, 0]).max() < 1e-4  # roots stay on the scalp
    assert err[beyond_fade].size > 0 and np.linalg.norm(expect - x[moved], axis=-1).max() > 20


def test_an_override_layer_on_the_guides_changes_that_cluster_only(scene):
    folder, x, labels, centre = scene
    write_strands(guides_of(x, centre), folder / "guides.usda")
    plain = cook(folder)
    before = read_strands(folder / "out" / "skin.hair.usdc").fixed_points()
    g = x[centre].astype(np.float64)
    g[2] = rigid(g[2], -30.0, g[2, 0], [0.0, 0.0, 0.0])  # the artist restyles guide 2
    text = ", ".join(f"({a:.5f}, {b:.5f}, {c:.5f})" for a, b, c in g.reshape(-1, 3))
    (folder / "restyle.usda").write_text(OVERRIDE.format(points=text))
    edited = cook(folder, override=", override: restyle.usda")
    after = read_strands(folder / "out" / "skin.hair.usdc").fixed_points()
    assert plain["skin"]["status"] == "cooked" and edited["skin"]["status"] == "cooked"
    assert edited["hair"]["status"] == "cached"
    same = labels != 2
    assert np.abs(after[same] - before[same]).max() < 1e-4
    assert np.linalg.norm(after[~same] - before[~same], axis=-1).max() > 20.0


def test_guides_of_another_cluster_count_are_refused(scene):
    folder, x, labels, centre = scene
    write_strands(guides_of(x, centre[:2]), folder / "guides.usda")
    with pytest.raises(DataError, match="2 guides but the hair has 3 clusters") as err:
        cook(folder)
    assert (err.value.node, err.value.field) == ("skin", "inputs.guides")


def test_hair_without_clusters_is_refused(tmp_path):
    x, _, centre = clustered_hair()
    write_strands(Strands.from_fixed(x), tmp_path / "hair.usda")
    write_strands(guides_of(x, centre), tmp_path / "guides.usda")
    with pytest.raises(DataError, match="no hairgraph:clusterId") as err:
        cook(tmp_path)
    assert (err.value.node, err.value.field) == ("skin", "inputs.hair")


def test_a_centre_strand_outside_its_cluster_is_refused(scene):
    folder, x, labels, centre = scene
    write_strands(guides_of(x, centre[[1, 0, 2]]), folder / "guides.usda")
    with pytest.raises(DataError, match="centreStrand does not name a member") as err:
        cook(folder)
    assert err.value.field == "inputs.guides"
