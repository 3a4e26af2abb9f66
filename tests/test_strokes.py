"""Stroke parsing (SVG, JSON), validation, preprocessing and overlays."""

import json

import numpy as np
import pytest

from hairgraph.hair.strokes import (
    StrokeError,
    parse_json_strokes,
    parse_svg_strokes,
    parse_transform,
    prepare_stroke,
    smooth_stroke,
    strokes_overlay,
    validate_strokes,
)


def svg(body, attrs='width="400" height="300"'):
    return f'<svg xmlns="http://www.w3.org/2000/svg" {attrs}>{body}</svg>'


def path(d, extra=""):
    return parse_svg_strokes(svg(f'<path d="{d}" {extra}/>'))


def dist_to_polyline(q, poly):
    """Distance of points q (k, 2) to a polyline (m, 2)."""
    poly = poly[np.r_[True, np.any(np.diff(poly, axis=0) != 0, axis=1)]]
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(np.einsum("kij,ij->ki", q[:, None] - a, ab) / np.sum(ab**2, 1), 0, 1)
    return np.min(np.linalg.norm(q[:, None] - (a + t[..., None] * ab), axis=2), axis=1)


def bezier(ctrl, t):
    ctrl = np.asarray(ctrl, float)
    t = t[:, None]
    if len(ctrl) == 3:
        return (1 - t) ** 2 * ctrl[0] + 2 * t * (1 - t) * ctrl[1] + t**2 * ctrl[2]
    return ((1 - t) ** 3 * ctrl[0] + 3 * t * (1 - t) ** 2 * ctrl[1]
            + 3 * t**2 * (1 - t) * ctrl[2] + t**3 * ctrl[3])


def assert_follows(poly, truth, tol=0.5):
    """poly stays within tol of the dense true curve and vice versa."""
    assert dist_to_polyline(truth, poly).max() <= tol + 1e-6
    assert dist_to_polyline(poly, truth).max() <= 0.05


T = np.linspace(0, 1, 2001)

# ---------------------------------------------------------------------------------- path data


def test_lines_absolute_and_relative():
    want = [[10, 20], [30, 40], [50, 40], [50, 60], [10, 20]]
    for d in ["M 10 20 L 30 40 H 50 V 60 Z", "m 10 20 l 20 20 h 20 v 20 z", "M10,20L30,40H50V60z"]:
        (s,) = path(d)
        np.testing.assert_allclose(s, want)


def test_implicit_repeats_and_number_syntax():
    np.testing.assert_allclose(path("M0 0 10 0 10 10")[0], [[0, 0], [10, 0], [10, 10]])
    np.testing.assert_allclose(path("m0 0 10 0 0 10")[0], [[0, 0], [10, 0], [10, 10]])
    np.testing.assert_allclose(path("M-.5.5L1e1-2E0")[0], [[-0.5, 0.5], [10, -2]])
    np.testing.assert_allclose(path("M1.5.5l+2-1e-3")[0], [[1.5, 0.5], [3.5, 0.499]])
    np.testing.assert_allclose(path("M 0 0 L 1 1 2 2 h 1 1 v -1 -1")[0],
                               [[0, 0], [1, 1], [2, 2], [3, 2], [4, 2], [4, 1], [4, 0]])


def test_each_moveto_starts_a_stroke_and_closepath_reopens_at_start():
    s = path("M 10 10 L 20 20 M 30 30 l 5 0 Z l 0 7 m 100 0 l 1 1")
    assert len(s) == 4
    np.testing.assert_allclose(s[0], [[10, 10], [20, 20]])
    np.testing.assert_allclose(s[1], [[30, 30], [35, 30], [30, 30]])
    np.testing.assert_allclose(s[2], [[30, 30], [30, 37]])  # after Z: starts at the start point
    np.testing.assert_allclose(s[3], [[130, 37], [131, 38]])  # m after l is relative
    # a lone moveto draws nothing and is dropped
    assert len(path("M 0 0 M 5 5 L 6 6")) == 1


def test_cubic_absolute_and_relative():
    ctrl = [[10, 10], [10, 110], [110, 110], [110, 10]]
    for d in ["M10 10C10 110 110 110 110 10", "m10 10c0 100 100 100 100 0"]:
        (s,) = path(d)
        np.testing.assert_allclose(s[[0, -1]], [[10, 10], [110, 10]])
        assert_follows(s, bezier(ctrl, T))


def test_smooth_cubic_reflects_the_previous_control_point():
    (s,) = path("M0 0 C 0 50 50 50 50 0 S 100 -50 100 0")
    (ref,) = path("M0 0 C 0 50 50 50 50 0 C 50 -50 100 -50 100 0")
    np.testing.assert_allclose(s, ref)
    (rel,) = path("m0 0 c 0 50 50 50 50 0 s 50 -50 50 0")
    np.testing.assert_allclose(rel, ref)
    assert_follows(s, np.vstack([bezier([[0, 0], [0, 50], [50, 50], [50, 0]], T),
                                 bezier([[50, 0], [50, -50], [100, -50], [100, 0]], T)]))
    # S without a preceding C uses the current point as first control point
    (s2,) = path("M0 0 S 50 100 100 0")
    assert_follows(s2, bezier([[0, 0], [0, 0], [50, 100], [100, 0]], T))


def test_quadratic_and_smooth_quadratic():
    (s,) = path("M 0 0 Q 50 100 100 0 T 200 0")
    (rel,) = path("m 0 0 q 50 100 100 0 t 100 0")
    np.testing.assert_allclose(rel, s)
    truth = np.vstack([bezier([[0, 0], [50, 100], [100, 0]], T),
                       bezier([[100, 0], [150, -100], [200, 0]], T)])
    assert_follows(s, truth)
    (t_only,) = path("M 0 0 T 100 0")  # T after M: a straight line
    np.testing.assert_allclose(t_only[[0, -1]], [[0, 0], [100, 0]])
    assert np.all(t_only[:, 1] == 0) and np.all(np.diff(t_only[:, 0]) > 0)


def test_arc_absolute_relative_and_compact_flags():
    for d in ["M 0 100 A 50 50 0 0 1 100 100", "M0 100a50 50 0 01100 0"]:
        (s,) = path(d)
        r = np.hypot(s[:, 0] - 50, s[:, 1] - 100)
        assert np.all(np.abs(r - 50) < 0.05)
        assert s[:, 1].min() == pytest.approx(50, abs=0.5)  # sweep 1 goes up (toward -v)
        np.testing.assert_allclose(s[[0, -1]], [[0, 100], [100, 100]], atol=1e-9)
    (down,) = path("M 0 100 A 50 50 0 0 0 100 100")
    assert down[:, 1].max() == pytest.approx(150, abs=0.5)


def test_malformed_path_data_names_file_and_stroke():
    with pytest.raises(StrokeError) as info:
        parse_svg_strokes(svg('<path d="M 0 0 L 1 1"/><path id="wisp" d="M 0 0 L 5 x"/>'),
                          source="cut.svg")
    msg = str(info.value)
    assert "cut.svg" in msg and "stroke 2" in msg and "wisp" in msg and "\n" not in msg
    for bad in ["L 0 0 1 1", "M 0 0 L 1", "M 0 0 K 1 1", "M 0 0 A 5 5 0 2 0 1 1"]:
        with pytest.raises(StrokeError):
            path(bad)


# -------------------------------------------------------------------------------- transforms


def test_transform_parsing():
    def apply(t, p):
        return (parse_transform(t) @ [p[0], p[1], 1.0])[:2]

    np.testing.assert_allclose(apply("translate(10,20)", (1, 1)), [11, 21])
    np.testing.assert_allclose(apply("translate(10)", (1, 1)), [11, 1])
    np.testing.assert_allclose(apply("scale(2)", (1, 3)), [2, 6])
    np.testing.assert_allclose(apply("scale(2, -1)", (1, 3)), [2, -3])
    np.testing.assert_allclose(apply("rotate(90)", (10, 0)), [0, 10], atol=1e-12)
    np.testing.assert_allclose(apply("rotate(90 10 10)", (20, 10)), [10, 20], atol=1e-12)
    np.testing.assert_allclose(apply("skewX(45)", (0, 10)), [10, 10], atol=1e-12)
    np.testing.assert_allclose(apply("skewY(45)", (10, 0)), [10, 10], atol=1e-12)
    np.testing.assert_allclose(apply("matrix(1 2 3 4 5 6)", (1, 1)), [9, 12])
    np.testing.assert_allclose(apply("translate(10) scale(2)", (1, 1)), [12, 2])  # right first
    np.testing.assert_allclose(apply("scale(2),translate(10)", (1, 1)), [22, 2])
    with pytest.raises(StrokeError):
        parse_transform("translate(1,2) wobble(3)")


def test_nested_group_transforms_compose():
    body = ('<g transform="translate(100,50)"><g transform="scale(2)">'
            '<path transform="rotate(90)" d="M 10 0 L 20 0"/>'
            '<polyline points="1,1 2,1 2,2"/><line x1="0" y1="0" x2="5" y2="0"/>'
            "</g></g>")
    s = parse_svg_strokes(svg(body))
    assert len(s) == 3
    np.testing.assert_allclose(s[0], [[100, 70], [100, 90]], atol=1e-12)
    np.testing.assert_allclose(s[1], [[102, 52], [104, 52], [104, 54]])
    np.testing.assert_allclose(s[2], [[100, 50], [110, 50]])


def test_curves_are_flattened_after_transforming():
    # a small curve scaled 10x must still be within 0.5 px of the scaled curve
    (s,) = parse_svg_strokes(svg('<path transform="scale(10)" d="M1 1C1 11 11 11 11 1"/>'))
    truth = bezier([[10, 10], [10, 110], [110, 110], [110, 10]], T)
    assert_follows(s, truth)
    assert len(s) > 15


def test_viewbox_maps_to_width_and_height():
    d = '<path d="M 0 0 L 100 50"/>'
    (s,) = parse_svg_strokes(svg(d, 'width="200" height="100" viewBox="0 0 100 50"'))
    np.testing.assert_allclose(s, [[0, 0], [200, 100]])
    (s,) = parse_svg_strokes(svg(d, 'width="200px" height="100px" viewBox="-10 -5 100 50"'))
    np.testing.assert_allclose(s, [[20, 10], [220, 110]])
    # meet with a different aspect: uniform scale 2, centred vertically
    (s,) = parse_svg_strokes(svg(d, 'width="200" height="200" viewBox="0 0 100 50"'))
    np.testing.assert_allclose(s, [[0, 50], [200, 150]])
    (s,) = parse_svg_strokes(
        svg(d, 'width="200" height="200" viewBox="0 0 100 50" preserveAspectRatio="none"')
    )
    np.testing.assert_allclose(s, [[0, 0], [200, 200]])
    # physical units at 96 dpi: a 1024 px photo imported into a mm document
    mm = 1024 * 25.4 / 96
    (s,) = parse_svg_strokes(
        svg(f'<path d="M 0 0 L {mm} {mm / 2}"/>',
            f'width="{mm}mm" height="{mm}mm" viewBox="0 0 {mm} {mm}"')
    )
    np.testing.assert_allclose(s, [[0, 0], [1024, 512]], atol=1e-9)
    # no width/height: the image size, if known, is the viewport
    (s,) = parse_svg_strokes(svg(d, 'viewBox="0 0 100 50"'), image_size=(400, 200))
    np.testing.assert_allclose(s, [[0, 0], [400, 200]])


INKSCAPE = """<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<!-- Created with Inkscape (http://www.inkscape.org/) -->
<svg
   width="512"
   height="512"
   viewBox="0 0 135.46666 135.46666"
   version="1.1"
   id="svg5"
   inkscape:version="1.2.2 (b0a8486541, 2022-12-01)"
   sodipodi:docname="strokes.svg"
   xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
   xmlns:sodipodi="http://sodipodi.sourceforge.net/DTD/sodipodi-0.dtd"
   xmlns:xlink="http://www.w3.org/1999/xlink"
   xmlns="http://www.w3.org/2000/svg"
   xmlns:svg="http://www.w3.org/2000/svg">
  <sodipodi:namedview
     id="namedview7"
     pagecolor="#ffffff"
     inkscape:document-units="mm" />
  <defs id="defs2"><path id="hidden-def" d="M 0 0 L 9 9" /></defs>
  <g inkscape:groupmode="layer" id="layer0" inkscape:label="photo" sodipodi:insensitive="true">
    <image width="135.46666" height="135.46666" preserveAspectRatio="none"
       xlink:href="photo.jpg" id="image1" x="0" y="0" />
  </g>
  <g
     inkscape:label="Layer 1"
     inkscape:groupmode="layer"
     id="layer1"
     transform="translate(-10.583333,-5.2916665)">
    <path
       style="fill:none;stroke:#ff0000;stroke-width:0.8;stroke-linecap:round"
       d="m 37.041666,21.166667 c 5.291667,10.583333 2.645834,21.166666 -2.645833,31.75"
       id="path1"
       inkscape:label="fringe" />
    <path
       style="fill:none;stroke:#00ff00;stroke-width:0.8"
       d="M 74.083333,26.458334 L 95.25,58.208333"
       id="path2" />
    <path style="display:none;fill:none" d="M 1,1 L 2,2" id="hidden" />
  </g>
</svg>
"""


def test_inkscape_file():
    strokes = parse_svg_strokes(INKSCAPE, source="strokes.svg")
    assert len(strokes) == 2  # defs, image, hidden path and namedview are skipped
    k = 512 / 135.46666  # viewBox user unit (mm) -> px
    x0, y0 = 37.041666 - 10.583333, 21.166667 - 5.2916665
    ctrl = np.array([[x0, y0], [x0 + 5.291667, y0 + 10.583333],
                     [x0 + 2.645834, y0 + 21.166666], [x0 - 2.645833, y0 + 31.75]]) * k
    np.testing.assert_allclose(strokes[0][0], [100.0, 60.0], atol=1e-3)
    np.testing.assert_allclose(strokes[0][-1], ctrl[-1], atol=1e-9)
    assert_follows(strokes[0], bezier(ctrl, T))
    np.testing.assert_allclose(
        strokes[1],
        (np.array([[74.083333, 26.458334], [95.25, 58.208333]]) - [10.583333, 5.2916665]) * k,
        atol=1e-9,
    )
    assert validate_strokes(strokes, (512, 512), "strokes.svg") == []


def test_svg_without_usable_paths():
    for body in ['<rect x="0" y="0" width="10" height="10"/>', '<path d=""/>',
                 '<defs><path d="M0 0L5 5"/></defs>', '<path d="M 5 5"/>']:
        with pytest.raises(StrokeError) as info:
            parse_svg_strokes(svg(body), source="empty.svg")
        assert "empty.svg" in str(info.value) and "no usable paths" in str(info.value)
    with pytest.raises(StrokeError, match="not an SVG"):
        parse_svg_strokes("<html/>", source="x.svg")
    with pytest.raises(StrokeError, match="not well-formed"):
        parse_svg_strokes("<svg><path d='M0 0 L1 1'></svg>", source="x.svg")


def test_entities_and_doctype_subsets_are_rejected():
    lol = ('<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY a "aaaaaaaaaa">'
           '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>'
           '<svg xmlns="http://www.w3.org/2000/svg"><path id="&b;" d="M0 0L1 1"/></svg>')
    with pytest.raises(StrokeError) as info:
        parse_svg_strokes(lol, source="evil.svg")
    assert "evil.svg" in str(info.value) and "entit" in str(info.value)
    ext = ('<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY x SYSTEM "file:///etc/passwd">]>'
           "<svg><path d='M0 0L1 1' id='&x;'/></svg>")
    with pytest.raises(StrokeError):
        parse_svg_strokes(ext, source="evil.svg")
    # a bare public DOCTYPE (as Illustrator writes) is harmless and accepted
    plain = ('<?xml version="1.0"?><!DOCTYPE svg PUBLIC "-//W3C//DTD SVG 1.1//EN" '
             '"http://www.w3.org/Graphics/SVG/1.1/DTD/svg11.dtd">'
             '<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0L1 1"/></svg>')
    assert len(parse_svg_strokes(plain)) == 1


# ---------------------------------------------------------------------------------------- JSON


def test_json_strokes():
    doc = {
        "image": {"width": 640, "height": 480},
        "strokes": [{"points": [[1, 2], [3, 4], [5, 6]]}, {"points": [[7, 8], [9, 10]]}],
    }
    strokes, size = parse_json_strokes(json.dumps(doc), "s.json")
    assert size == (640, 480) and len(strokes) == 2
    np.testing.assert_allclose(strokes[0], [[1, 2], [3, 4], [5, 6]])
    assert strokes[0].dtype == np.float64
    strokes, size = parse_json_strokes('{"strokes": [[[0, 0], [1, 1]]]}', "s.json")
    assert size is None and strokes[0].shape == (2, 2)


def test_json_errors_name_file_and_stroke():
    bad = '{"strokes": [{"points": [[0, 0], [1, 1]]}, {"points": [[0, 0, 3]]}]}'
    with pytest.raises(StrokeError) as info:
        parse_json_strokes(bad, "shot/strokes.json")
    assert "shot/strokes.json" in str(info.value) and "stroke 2" in str(info.value)
    for text in ["{", '{"strokes": 3}', '{"strokes": []}',
                 '{"image": {"width": -1, "height": 5}, "strokes": [[[0, 0], [1, 1]]]}']:
        with pytest.raises(StrokeError) as info:
            parse_json_strokes(text, "shot/strokes.json")
        assert "shot/strokes.json" in str(info.value) and "\n" not in str(info.value)


# ---------------------------------------------------------------------------------- validation


def test_validate_errors_one_line_with_file_and_stroke():
    ok = np.array([[10.0, 10.0], [50.0, 50.0]])
    cases = [
        ([ok, np.array([[5.0, 5.0], [5.0, 5.0]])], "stroke 2", "fewer than 2 distinct"),
        ([ok, ok, np.array([[5.0]])], "stroke 3", "(m, 2)"),
        ([np.array([[1.0, np.nan], [2.0, 3.0]])], "stroke 1", "NaN"),
        ([ok, np.array([[500.0, 10.0], [600.0, 90.0]])], "stroke 2", "entirely outside"),
    ]
    for strokes, where, what in cases:
        with pytest.raises(StrokeError) as info:
            validate_strokes(strokes, (200, 100), "photo_strokes.svg")
        msg = str(info.value)
        assert "photo_strokes.svg" in msg and where in msg and what in msg and "\n" not in msg
    with pytest.raises(StrokeError, match="no strokes"):
        validate_strokes([], (200, 100), "photo_strokes.svg")


def test_validate_one_point_svg_stroke():
    strokes = parse_svg_strokes(svg('<path d="M 1 1 L 9 9 M 5 5 L 5 5"/>'), source="a.svg")
    with pytest.raises(StrokeError) as info:
        validate_strokes(strokes, (400, 300), "a.svg")
    assert "a.svg" in str(info.value) and "stroke 2" in str(info.value)


def test_validate_partly_outside_is_a_warning():
    part = np.array([[50.0, 50.0], [250.0, 50.0]])
    crossing = np.array([[-50.0, 50.0], [250.0, 50.0]])  # both vertices out, crosses the image
    warnings = validate_strokes([part, crossing], (200, 100), "s.svg")
    assert len(warnings) == 2 and "stroke 1" in warnings[0] and "stroke 2" in warnings[1]
    assert validate_strokes([np.array([[0.0, 0.0], [199.0, 99.0]])], (200, 100), "s.svg") == []
    assert validate_strokes([part], None, "s.svg") == []


# ------------------------------------------------------------------------------ preprocessing


def test_smooth_keeps_endpoints_and_averages_three():
    p = np.array([[0, 0], [1, 3], [2, 0], [3, 3], [4, 0]], float)
    np.testing.assert_allclose(smooth_stroke(p), [[0, 0], [1, 1], [2, 2], [3, 1], [4, 0]])


def test_prepare_stroke_resamples_uniformly():
    line = np.array([[0.0, 0.0], [30.0, 40.0], [30.0, 40.0], [60.0, 80.0]])  # length 100
    out = prepare_stroke(line, spacing_px=5.0)
    assert out.dtype == np.float32 and out.shape == (21, 2)
    np.testing.assert_allclose(np.linalg.norm(np.diff(out, axis=0), axis=1), 5.0, atol=1e-4)
    np.testing.assert_allclose(out[[0, -1]], [[0, 0], [60, 80]])
    assert prepare_stroke(line, num_points=32).shape == (32, 2)
    # a wiggly stroke: uniform spacing along the smoothed curve, root and tip kept
    t = np.linspace(0, 1, 200)
    wig = np.c_[300 * t, 20 * np.sin(12 * t) + np.random.default_rng(0).normal(0, 1, 200)]
    out = prepare_stroke(wig, spacing_px=5.0)
    seg = np.linalg.norm(np.diff(out, axis=0), axis=1)
    assert seg.max() <= 5.0 * 1.05 and np.allclose(out[[0, -1]], wig[[0, -1]], atol=1e-4)
    with pytest.raises(StrokeError):
        prepare_stroke(np.array([[1.0, 1.0], [1.0, 1.0]]))


# ------------------------------------------------------------------------------------ overlay


def test_strokes_overlay_draws_stroke_arrow_and_number():
    img = np.full((120, 160, 3), 40, np.uint8)
    stroke = np.array([[20.0, 60.0], [140.0, 60.0]])
    out = strokes_overlay(img, [stroke])
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.all(img == 40)  # the input is untouched
    assert np.any(out[60, 60] != 40)  # on the stroke
    assert np.any(out[55:66, 126:138] != 40, axis=2).sum() > 25  # arrow head near the tip
    assert np.any(out[40:56, 24:40] != 40)  # the number "1" above-right of the root
    assert np.all(out[100:, :] == 40)  # far from everything
    gray = strokes_overlay(np.zeros((50, 50), np.uint8), [])
    assert gray.shape == (50, 50, 3)


def test_strokes_svg_round_trip():
    from hairgraph.hair.strokes import strokes_to_svg

    strokes = [np.array([[10.0, 20.0], [30.5, 40.25], [50.0, 45.0]]),
               np.array([[100.0, 5.0], [90.0, 60.0]])]
    back = parse_svg_strokes(strokes_to_svg(strokes, (128, 96)), source="x.svg")
    assert len(back) == 2
    for a, b in zip(strokes, back, strict=True):
        np.testing.assert_allclose(b, a, atol=0.01)
