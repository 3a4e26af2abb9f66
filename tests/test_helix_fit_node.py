"""The HelixFit node in a real graph (ReadStrands -> HelixFit -> Skin with a ManualCamera):
clusters, guides on their centre strands, helix pieces, the final hair, and bad params."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairgraph.errors import DataError
from hairgraph.hair.helix import helix_points
from hairgraph.registry import build_registry
from hairgraph.strands import Strands
from hairgraph.testing import check_node_type
from hairgraph.usd_io import read_strands, write_strands

from helpers import cook_graph

GROUPS, PER_GROUP, SAMPLES = 4, 12, 40

GRAPH = """
    hairgraph: 1
    nodes:
      hair: {{type: ReadStrands, params: {{path: hair.usda}}}}
      camera: {{type: ManualCamera, params: {{width: 512, height: 512, scale: 1.5, yaw: 25.0}}}}
      fit:
        type: HelixFit
        inputs: {{hair: hair, camera: camera}}
        params: {{clusters: {k}, keep_projection: {keep}, course: {course}}}
      skin: {{type: Skin, inputs: {{hair: fit.hair, guides: fit.guides}}}}
"""


def curly_groups() -> np.ndarray:
    """Four wisps of ringlets hanging from a head-sized arc: (G P, n, 3) mm."""
    rng = np.random.default_rng(2)
    out = []
    for g in range(GROUPS):
        t = np.linspace(0.0, 6 * np.pi, SAMPLES)
        coil = helix_points(t, 8.0 + 2.0 * g, 25.0, 1 if g % 2 else -1)  # about +z
        coil = coil[:, [0, 2, 1]] * [1.0, -1.0, 1.0]  # hanging down -y
        root = np.array([-90.0 + 60.0 * g, 80.0, 40.0])
        for _ in range(PER_GROUP):
            out.append(root + rng.normal(0.0, 1.5, 3) + coil - coil[0])
    return np.array(out, dtype=np.float32)


def cook(folder, k: int, keep: bool = True, course: str = "structure") -> dict:
    return cook_graph(folder, GRAPH.format(k=k, keep=str(keep).lower(), course=course)).files


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    folder = tmp_path_factory.mktemp("helix_fit")
    x = curly_groups()
    write_strands(Strands.from_fixed(x), folder / "hair.usda")
    return x, cook(folder, GROUPS)


def test_the_node_type_is_well_formed():
    assert check_node_type(build_registry(entry_points=False).get("HelixFit")) == []


def test_each_wisp_is_one_cluster_and_its_guide_starts_on_its_centre_strand(fitted):
    x, files = fitted
    hair = read_strands(files["fit"]["hair"])
    labels = hair.primvars["clusterId"]
    groups = np.repeat(np.arange(GROUPS), PER_GROUP)
    assert sorted(len(set(labels[groups == g])) for g in range(GROUPS)) == [1] * GROUPS
    assert len(set(labels)) == GROUPS
    np.testing.assert_array_equal(hair.fixed_points(), x)  # HelixFit only labels the hair
    guides = read_strands(files["fit"]["guides"])
    assert guides.purpose == "guide" and guides.num_strands == GROUPS
    centre = guides.primvars["centreStrand"]
    np.testing.assert_array_equal(labels[centre], guides.primvars["clusterId"])
    g = guides.fixed_points()
    assert np.abs(g[:, 0] - x[centre, 0]).max() < 1e-3  # roots on the centre strands' roots
    gap = np.linalg.norm(g[:, :, None] - x[centre][:, None], axis=-1).min(axis=2)
    assert np.mean(gap) < 5.0  # aligned to the centre strand by ICP (mm)


def test_guides_keep_their_centre_strands_pixels_and_take_the_fits_depth(fitted, tmp_path):
    # The photo fixes a centre strand's projection; the helices only give it depth. With
    # keep_projection (default) every guide sample sits on its centre strand sample's pixel
    # at the aligned fit's depth; without it the aligned fit is kept as it is, off those
    # pixels but at the same depths.
    from hairgraph.artifacts.camera import ARTIFACT as CAMERA

    x, files = fitted
    write_strands(Strands.from_fixed(x), tmp_path / "hair.usda")
    loose = cook(tmp_path, GROUPS, keep=False)
    camera = CAMERA.read(files["camera"]["camera"], [])
    centre = read_strands(files["fit"]["guides"]).primvars["centreStrand"]
    uv_c, _ = camera.project(x[centre].astype(np.float64))
    kept = camera.project(read_strands(files["fit"]["guides"]).fixed_points().astype(float))
    free = camera.project(read_strands(loose["fit"]["guides"]).fixed_points().astype(float))
    np.testing.assert_allclose(kept[0], uv_c, atol=1e-3)
    assert np.abs(free[0] - uv_c).max() > 0.5
    np.testing.assert_allclose(kept[1], free[1], atol=1e-3)


def test_the_guides_course_is_the_centre_strands_unless_asked_for_the_helices(fitted,
                                                                             tmp_path):
    # The wisps' coils (radius 8-14 mm) tilted toward the camera by 45 deg and given to
    # HelixFit at one depth each (the coils' projection on a flat course, as Deform2D leaves
    # a structure strand it bent in the image). `structure` keeps the centre strands' course
    # and adds the curls, within a curl's diameter of it; `helices` keeps the helices' own
    # course (hairgraph.hair.helix_fit.on_prior_course is tested on known helices).
    from hairgraph.artifacts.camera import ARTIFACT as CAMERA

    _, files = fitted
    camera = CAMERA.read(files["camera"]["camera"], [])
    toward = Rotation.from_rotvec([np.radians(45.0), 0.0, 0.0]).as_matrix()
    coils = camera.from_camera(camera.to_camera(curly_groups().astype(np.float64)) @ toward.T)
    uv, z = camera.project(coils)
    flat = camera.unproject(uv, np.mean(z, axis=1, keepdims=True) + 0 * z)
    write_strands(Strands.from_fixed(flat.astype(np.float32)), tmp_path / "hair.usda")
    depth = {}
    for course in ("structure", "helices"):
        guides = read_strands(cook(tmp_path, GROUPS, course=course)["fit"]["guides"])
        _, z_g = camera.project(guides.fixed_points().astype(np.float64))
        _, z_c = camera.project(flat[guides.primvars["centreStrand"]])
        depth[course] = z_g - z_c
    assert np.all(np.abs(depth["structure"]).max(axis=1) <= 2.0 * 14.0), depth
    assert np.abs(depth["structure"] - depth["helices"]).max() > 0.5


def test_the_helix_pieces_are_reported_per_guide(fitted):
    _, files = fitted
    helices = json.loads(files["fit"]["helices"].read_text())["value"]
    assert helices["guides"] == GROUPS
    assert len(helices["offsets"]) == GROUPS + 1 and helices["offsets"][-1] == len(
        helices["radius"])
    assert set(helices["handedness"]) <= {-1, 1}
    assert all(r > 0 for r in helices["radius"])


def test_skin_after_helix_fit_keeps_clusters_and_guides(fitted):
    x, files = fitted
    final = read_strands(files["skin"]["hair"])
    assert final.num_strands == len(x) and "clusterId" in final.primvars
    assert final.guides is not None and final.guides.num_strands == GROUPS
    assert np.abs(final.fixed_points()[:, 0] - x[:, 0]).max() < 1e-3  # roots stay put


def test_more_clusters_than_strands_is_refused(tmp_path):
    write_strands(Strands.from_fixed(curly_groups()[:5]), tmp_path / "hair.usda")
    with pytest.raises(DataError, match="6 clusters asked for but the hair has 5") as err:
        cook(tmp_path, 6)
    assert (err.value.node, err.value.field) == ("fit", "params.clusters")
