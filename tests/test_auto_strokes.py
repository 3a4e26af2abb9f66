"""Automatic strokes (Strokes method auto): known-answer fields, the node in a graph, errors."""

import json

import cv2
import numpy as np
import pytest

from hairgraph.hair.auto_strokes import (
    AutoStrokesError,
    ScalpGuide,
    TraceParams,
    orient_root_first,
    propose_strokes,
    sample_field,
    smoothed_field,
)
from tests.helpers import write

H, W = 300, 200


def _guide(v: float) -> ScalpGuide:
    """A scalp along the row ``v`` (a line of projected roots), its crown at its middle."""
    u = np.linspace(30, 170, 15)
    uv = np.stack([u, np.full_like(u, v)], axis=1)
    return ScalpGuide(uv=uv, facing=np.ones(len(u), bool), crown_uv=np.array([100.0, v]))


def _vertical(mask_rows=(20, 280), mask_cols=(40, 160)):
    theta = np.full((H, W), np.pi / 2, np.float32)
    mask = np.zeros((H, W), bool)
    mask[mask_rows[0]:mask_rows[1], mask_cols[0]:mask_cols[1]] = True
    return theta, np.ones((H, W), np.float32), mask


def test_vertical_flow_gives_vertical_strokes_root_at_the_scalp_count_honoured():
    theta, conf, mask = _vertical()
    r = propose_strokes(theta, conf, mask, _guide(5.0), TraceParams(count=3))
    assert len(r.strokes) == 3
    for s in r.strokes:
        assert np.ptp(s[:, 0]) < 0.5  # vertical
        assert s[0, 1] < s[-1, 1]  # root (first point) at the top, where the scalp is
        assert s[0, 1] == pytest.approx(20, abs=1.5) and s[-1, 1] == pytest.approx(279, abs=1.5)
    cols = np.sort([s[0, 0] for s in r.strokes])
    assert np.diff(cols).min() >= 15  # no two within the separation
    assert np.all(r.length_px >= 250)


def test_scalp_below_flips_root_and_tip():
    theta, conf, mask = _vertical()
    r = propose_strokes(theta, conf, mask, _guide(295.0), TraceParams(count=2))
    assert len(r.strokes) == 2
    assert all(s[0, 1] > s[-1, 1] for s in r.strokes)


def test_length_filter():
    theta, conf, mask = _vertical(mask_rows=(100, 150))  # 50 px tall hair
    assert propose_strokes(theta, conf, mask, None, TraceParams(min_length_px=60)).strokes == []
    r = propose_strokes(theta, conf, mask, None, TraceParams(min_length_px=40))
    assert r.strokes and all(40 <= n <= 50 for n in r.length_px)
    assert r.longest_px == pytest.approx(48, abs=2)


def test_max_length_caps_the_whole_line():
    theta, conf, mask = _vertical()
    r = propose_strokes(theta, conf, mask, None, TraceParams(max_length_px=100, count=1))
    assert r.length_px[0] == pytest.approx(100, abs=0.01)


def test_low_confidence_band_stops_streamlines():
    theta, conf, mask = _vertical()
    conf[140:152] = 0.0
    r = propose_strokes(theta, conf, mask, _guide(5.0),
                        TraceParams(count=6, min_length_px=40, smoothing_px=2, separation_px=15))
    assert len(r.strokes) >= 4
    for s in r.strokes:  # none crosses the band (smoothing_px lets them a little into it)
        assert (s[:, 1] < 143).all() or (s[:, 1] > 148).all()


def test_vortex_streamlines_follow_circles():
    n, c = 400, 199.5
    v, u = np.mgrid[0:n, 0:n]
    theta = np.mod(np.arctan2(v - c, u - c) + np.pi / 2, np.pi)  # tangent of the circles
    radius = np.hypot(u - c, v - c)
    mask = (radius > 40) & (radius < 190)
    r = propose_strokes(theta, np.ones((n, n)), mask, None,
                        TraceParams(count=5, max_length_px=400))
    assert len(r.strokes) == 5
    for s in r.strokes:
        rad = np.hypot(s[:, 0] - c, s[:, 1] - c)
        assert np.ptp(rad) < 1.0  # on one circle
        angle = np.unwrap(np.arctan2(s[:, 1] - c, s[:, 0] - c))
        assert abs(angle[-1] - angle[0]) * rad.mean() == pytest.approx(400, rel=0.02)


def test_hairpins_stop_a_line_that_turns_over_90_degrees_within_20_px():
    n, c = 64, 31.5
    v, u = np.mgrid[0:n, 0:n]
    theta = np.mod(np.arctan2(v - c, u - c) + np.pi / 2, np.pi)
    radius = np.hypot(u - c, v - c)
    mask = (radius > 6) & (radius < 10)  # circles of radius 8 px: 20 px is 143 degrees
    r = propose_strokes(theta, np.ones((n, n)), mask, None,
                        TraceParams(count=1, min_length_px=5, max_turn_deg=45, smoothing_px=0,
                                    seed_spacing_px=4))
    s = r.strokes[0]
    span = np.degrees(np.ptp(np.unwrap(np.arctan2(s[:, 1] - c, s[:, 0] - c))))
    # each half stops at its first check (after 20 px + a step), not at max_length (800 px)
    assert r.length_px[0] <= 2 * 22 and span < 330


def test_orientation_wrap_at_zero_and_pi_is_one_direction():
    # horizontal hair whose angles alternate between just above 0 and just below pi
    theta = np.where((np.indices((H, W)).sum(0) % 2) == 0, 0.02, np.pi - 0.02).astype(np.float32)
    mask = np.zeros((H, W), bool)
    mask[100:200, 10:190] = True
    r = propose_strokes(theta, np.ones((H, W)), mask, None, TraceParams(count=2))
    assert len(r.strokes) == 2
    for s in r.strokes:
        assert np.ptp(s[:, 1]) < 0.5 and np.ptp(s[:, 0]) > 170


def test_gravity_pulls_hanging_hair_toward_the_heads_down_only_off_the_scalp():
    theta = np.full((H, W), np.radians(60), np.float32)  # diagonal map everywhere
    mask = np.zeros((H, W), bool)
    mask[20:290, 20:180] = True
    guide = _guide(5.0)  # the scalp: one row at v = 5, so hair below v ~ 45 hangs
    plain = propose_strokes(theta, np.full((H, W), 0.5), mask, guide, TraceParams(count=1))
    d = np.diff(plain.strokes[0], axis=0)
    assert np.degrees(np.arctan2(d[:, 1], d[:, 0])).mean() == pytest.approx(60, abs=1)
    pulled = propose_strokes(theta, np.full((H, W), 0.5), mask, guide,
                             TraceParams(count=1, gravity=5.0, gravity_ramp_px=10.0))
    s = pulled.strokes[0]
    low = s[s[:, 1] > 60]
    d = np.diff(low, axis=0)
    assert len(low) > 50 and np.abs(np.degrees(np.arctan2(d[:, 0], d[:, 1]))).max() < 8


def test_sample_field_is_bilinear_and_zero_outside():
    f = np.zeros((4, 5, 2), np.float32)
    f[..., 0] = np.arange(5)[None, :]
    f[..., 1] = np.arange(4)[:, None] * 10
    got = sample_field(f, np.array([[1.5, 2.25], [-1.0, 0.0], [4.0, 3.0]]))
    assert np.allclose(got, [[1.5, 22.5], [0, 0], [4, 30]])


def test_smoothed_field_does_not_leak_outside_or_across_the_mask_edge():
    theta, conf, mask = _vertical()
    conf[:, :100] = 0.0  # no hair orientation left of u=100 (inside the mask too)
    d = smoothed_field(theta, conf, mask, 3.0)
    assert np.abs(d[~mask]).max() == 0.0
    assert np.hypot(*d[150, 150]) == pytest.approx(1.0, abs=1e-4)  # mask-normalised average


def test_orient_root_first_without_guide_puts_the_upper_end_first():
    a = np.array([[5.0, 50.0], [5.0, 10.0]], np.float32)
    out = orient_root_first([a, a[::-1]], None)
    assert all(s[0, 1] == 10.0 for s in out)


def test_root_end_above_the_scalp_within_the_hair_margin_is_the_root():
    from dataclasses import replace

    from hairgraph.hair.auto_strokes import root_ends

    v, u = np.mgrid[100:151:5, 50:151:5]  # the projected scalp: a filled block of roots
    guide = ScalpGuide(uv=np.stack([u.ravel(), v.ravel()], 1).astype(float),
                       facing=np.ones(v.size, bool), crown_uv=np.array([100.0, 100.0]))
    line = np.array([[100.0, 75.0], [80.0, 110.0], [60.0, 140.0]])  # hair over the top
    flip, _ = root_ends([line], guide)
    assert flip[0]  # without a margin, the end inside the projected scalp wins
    flip, root_px = root_ends([line], replace(guide, margin_px=30.0))
    assert not flip[0] and root_px[0] == pytest.approx(25.0)


def test_bad_shapes_and_empty_mask():
    theta, conf, mask = _vertical()
    with pytest.raises(AutoStrokesError, match="must match"):
        propose_strokes(theta[:10], conf, mask, None)
    with pytest.raises(AutoStrokesError, match="empty"):
        propose_strokes(theta, conf, np.zeros_like(mask), None)


# ------------------------------------------------------------------------------- the node

GRAPH = """
hairgraph: 1
params:
  strokes: {type: path, default: auto}
  min_length: {type: float, default: 60.0}
nodes:
  photo: {type: Photo, params: {path: photo.png}}
  mask: {type: HairMask, inputs: {image: photo}, params: {path: mask.png}}
  orient: {type: OrientationMap, inputs: {image: photo, mask: mask}}
  pose: {type: ManualCamera, params: {width: 256, height: 256, scale: 0.8, origin: [127.5, 140.0]}}
  strokes:
    type: Strokes
    inputs: {image: photo, map: orient.map, mask: mask.mask, camera: pose.camera}
    params: {path: "${strokes}", count: 4, min_length: "${min_length}", separation: 20.0}
outputs: {strokes: strokes}
"""


@pytest.fixture(scope="module")
def photo_dir(tmp_path_factory):
    """A 256x256 photo of vertical dark/bright strands in a rectangle (its mask beside it)."""
    folder = tmp_path_factory.mktemp("auto_strokes")
    u = np.arange(256)
    img = np.full((256, 256), 40, np.uint8)
    stripes = (127 + 100 * np.cos(2 * np.pi * u / 5.0)).astype(np.uint8)
    img[40:230, 60:200] = stripes[None, 60:200]
    cv2.imwrite(str(folder / "photo.png"), np.dstack([img] * 3))
    mask = np.zeros((256, 256), np.uint8)
    mask[40:230, 60:200] = 255
    cv2.imwrite(str(folder / "mask.png"), mask)
    write(folder / "g.yaml", GRAPH)
    return folder


def _run(args, capsys):
    from hairgraph.cli import main

    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def test_node_proposes_vertical_strokes_rooted_at_the_top(photo_dir, tmp_path, capsys):
    out = tmp_path / "out"
    code, err = _run(["run", photo_dir / "g.yaml", "-o", out, "--cache", photo_dir / "cache"],
                     capsys)
    assert code == 0, err
    doc = json.loads((out / "strokes.strokes.json").read_text())
    assert doc["image"] == {"width": 256, "height": 256} and len(doc["strokes"]) == 4
    assert doc["proposed"] is True  # so Retrieve drops a proposed stroke no example explains
    for s in (np.array(s["points"]) for s in doc["strokes"]):
        assert np.ptp(s[:, 0]) < 4  # vertical
        assert s[0, 1] < s[-1, 1] and s[-1, 1] - s[0, 1] > 120  # root at the top, long
        seg = np.linalg.norm(np.diff(s, axis=0), axis=1)  # resampled as drawn strokes are
        assert np.ptp(seg) < 0.01 and seg.mean() == pytest.approx(5.0, abs=0.1)
    report = json.loads((out / "strokes.auto.json").read_text())
    assert len(report["strokes"]) == 4 and report["seeds"] > 4
    assert (out / "strokes.overlay.png").is_file()


def test_node_errors_are_one_line(photo_dir, tmp_path, capsys):
    g = photo_dir / "g.yaml"
    code, err = _run(["run", g, "-o", tmp_path / "a", "--cache", photo_dir / "cache",
                      "-p", "min_length=5000"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "no streamline survived" in err and "params.min_length" in err
    bare = photo_dir / "bare.yaml"
    bare.write_text(GRAPH.replace("map: orient.map, ", ""))
    code, err = _run(["check", bare], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "node 'strokes': inputs.map: method auto needs the map input" in err
    code, err = _run(["check", g, "-p", f"strokes={photo_dir / 'missing.svg'}"], capsys)
    assert code == 2 and "params.path: file not found" in err


def test_file_method_disconnects_the_auto_inputs(photo_dir):
    from hairgraph.graph import load_graph

    svg = photo_dir / "s.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="256" height="256">'
                   '<path d="M 100 50 L 100 200"/></svg>')
    graph = load_graph(photo_dir / "g.yaml", overrides={"strokes": str(svg)})
    assert set(graph.nodes["strokes"].inputs) == {"image"}
    assert set(graph.nodes["mask"].inputs) == {"image"}
    auto = load_graph(photo_dir / "g.yaml")
    assert set(auto.nodes["strokes"].inputs) == {"image", "map", "mask", "camera"}


def test_auto_key_does_not_depend_on_the_folder_auto_was_given_from(photo_dir, tmp_path):
    from hairgraph.cook import cook_key
    from hairgraph.graph import load_graph

    keys = []
    for where in (tmp_path / "a", tmp_path / "b"):
        spec = load_graph(photo_dir / "g.yaml", overrides={"strokes": str(where / "auto")}
                          ).nodes["strokes"]
        keys.append(cook_key(spec.type, spec.params, {"map": "m", "camera": "c"}))
    assert keys[0] == keys[1]
    spec.params["count"] = 5
    assert cook_key(spec.type, spec.params, {"map": "m", "camera": "c"}) != keys[0]
