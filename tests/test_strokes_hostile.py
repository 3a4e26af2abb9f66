"""Hostile stroke files: each is a one-line StrokeError (exit 2) naming the file and the field,
quickly and without a memory blow-up (F6 huge coordinates / curves, F7 huge declared image,
F8 huge stroke counts), mostly through the real CLI on a one-node graph.

"Quickly" is checked deterministically: the error names the limit, the expensive stages the
limit guards are never called (counted), and the traced memory peak stays small. The wall
times are measured by benchmarks/hostile_inputs.py."""

import json
import tracemalloc
from collections import Counter

import numpy as np
import pytest

from hairgraph.cli import main
from hairgraph.hair import strokes as S
from hairgraph.hair.strokes import StrokeError, parse_svg_strokes, prepare_strokes

from helpers import write

GRAPH = """
hairgraph: 1
params:
  s: {type: path, default: s.json}
nodes:
  strokes: {type: Strokes, params: {path: "${s}"}}
"""
SVG = '<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">{}</svg>'
IMAGE = {"width": 512, "height": 512}
MIB = 2**20


@pytest.fixture(scope="module", autouse=True)
def warm_imports(tmp_path_factory):
    """One good run first, so the memory peaks below exclude module imports."""
    tmp = tmp_path_factory.mktemp("warm")
    (tmp / "ok.json").write_text(json.dumps({"image": IMAGE, "strokes": [[[1, 1], [50, 60]]]}))
    g = write(tmp / "st.yaml", GRAPH)
    assert main(["run", "--progress", "none", str(g), "-p", f"s={tmp / 'ok.json'}",
                 "-o", str(tmp / "out"), "--cache", str(tmp / "cache")]) == 0


#: The costly stages of the Strokes node, in order; run_strokes counts their calls.
STAGES = ("_flatten_cubics", "validate_strokes", "prepare_strokes", "strokes_overlay")


def counting(calls, name, fn):
    def wrapper(*args, **kwargs):
        calls[name] += 1
        return fn(*args, **kwargs)
    return wrapper


def run_strokes(tmp_path, capsys, name, content, max_mib=200):
    """Run the one-node graph on a strokes file; returns (exit code, stderr, calls, MiB):
    calls counts the STAGES called, MiB is the traced memory peak (checked < max_mib)."""
    f = tmp_path / name
    if isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content)
    g = write(tmp_path / "st.yaml", GRAPH)
    calls = Counter()
    with pytest.MonkeyPatch.context() as mp:
        for stage in STAGES:  # the node imports them from the module when it computes
            mp.setattr(S, stage, counting(calls, stage, getattr(S, stage)))
        tracemalloc.start()
        try:
            code = main(["run", "--progress", "none", str(g), "-p", f"s={f}",
                         "-o", str(tmp_path / "out"), "--cache", str(tmp_path / "cache")])
        finally:
            peak = tracemalloc.get_traced_memory()[1] / MIB
            tracemalloc.stop()
    _, err = capsys.readouterr()
    assert peak < max_mib, f"{name}: {peak:.0f} MiB"
    return code, err, calls, peak


def assert_refused_before(calls, stage):
    """No stage from ``stage`` on was called (the limit was checked before that work)."""
    later = STAGES[STAGES.index(stage):]
    assert not any(calls[s] for s in later), dict(calls)


def assert_one_line_error(code, err, *needles):
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


# ------------------------------------------------------------------ F6: coordinates and curves


def test_f6_huge_json_coordinate(tmp_path, capsys):
    doc = {"image": IMAGE, "strokes": [{"points": [[10, 10], [1e12, 5]]}]}
    code, err, calls, _ = run_strokes(tmp_path, capsys, "big.json", json.dumps(doc))
    assert_one_line_error(code, err, "big.json", "stroke 1", "outside the 512x512 image")
    assert_refused_before(calls, "validate_strokes")  # refused while parsing, not resampled


def test_f6_huge_svg_line(tmp_path, capsys):
    code, err, calls, _ = run_strokes(tmp_path, capsys, "line.svg",
                                      SVG.format('<line x1="0" y1="0" x2="1e12" y2="5"/>'))
    assert_one_line_error(code, err, "line.svg", "stroke 1", "(1e+12, 5)", "outside")
    assert_refused_before(calls, "_flatten_cubics")


def test_f6_path_of_2000_huge_cubics(tmp_path, capsys):
    rng = np.random.default_rng(0)
    segs = " ".join("C " + " ".join(f"{v:g}" for v in rng.uniform(-1e12, 1e12, 6))
                    for _ in range(2000))
    code, err, calls, _ = run_strokes(tmp_path, capsys, "cubics.svg",
                                      SVG.format(f'<path id="p" d="M 0 0 {segs}"/>'))
    assert_one_line_error(code, err, "cubics.svg", "stroke 1", "outside")
    assert_refused_before(calls, "_flatten_cubics")  # bounds checked on the control points


def test_f6_wild_cubics_inside_the_bounds_are_bounded_work():
    # 2,000 cubics whose control points stay within the allowed margin: flattening and
    # resampling are bounded by the point budget, not by the curves' size
    rng = np.random.default_rng(1)
    segs = " ".join("C " + " ".join(f"{v:g}" for v in rng.uniform(-1000, 1500, 6))
                    for _ in range(2000))
    text = SVG.format(f'<path d="M 0 0 {segs}"/>')
    tracemalloc.start()
    try:
        (stroke,) = parse_svg_strokes(text, "wild.svg", image_size=(512, 512))
        flat_peak = tracemalloc.get_traced_memory()[1] / MIB
        tracemalloc.reset_peak()
        with pytest.raises(StrokeError, match=r"wild.svg: resampling .* over the limit"):
            prepare_strokes([stroke], spacing_px=0.5, source="wild.svg")
        resample_peak = tracemalloc.get_traced_memory()[1] / MIB
    finally:
        tracemalloc.stop()
    assert len(stroke) <= S.MAX_POINTS
    # the flattening works on at most MAX_POINTS samples (a few arrays of them, 16-64 MiB
    # each; ~20 MiB here); the refused resampling (8.3e6 points: 67 MiB an array) counts its
    # points before making any (~14 MiB here)
    assert flat_peak < 200 and resample_peak < 50, (flat_peak, resample_peak)


def test_f6_flattening_budget():
    segs = " ".join("C 0 500 500 500 500 0 C 500 -500 0 -500 0 0" for _ in range(200))
    with pytest.raises(StrokeError, match=r"flat.svg: flattening .* over the limit"):
        parse_svg_strokes(SVG.format(f'<path d="M 0 0 {segs}"/>'), "flat.svg",
                          tolerance_px=1e-9)


def test_f6_non_finite_svg_coordinates():
    with pytest.raises(StrokeError, match="inf.svg: stroke 1: NaN or infinite"):
        parse_svg_strokes(SVG.format('<path d="M 0 0 L 1e999 5"/>'), "inf.svg")


def test_f6_resampled_length_is_bounded(tmp_path, capsys):
    zigzag = [[0, 0], [511, 511]] * 50
    doc = {"image": IMAGE, "strokes": [{"points": zigzag} for _ in range(1000)]}
    code, err, calls, _ = run_strokes(tmp_path, capsys, "zigzag.json", json.dumps(doc))
    assert_one_line_error(code, err, "zigzag.json", "resampling", "over the limit")
    assert_refused_before(calls, "strokes_overlay")


# ----------------------------------------------------------------------- F7: declared image


def test_f7_huge_declared_image(tmp_path, capsys):
    doc = {"image": {"width": 100000, "height": 100000}, "strokes": [[[0, 0], [10, 5]]]}
    code, err, calls, _ = run_strokes(tmp_path, capsys, "huge.json", json.dumps(doc),
                                      max_mib=50)
    assert_one_line_error(code, err, "huge.json", "image", "100000x100000",
                          f"{S.MAX_IMAGE_PIXELS:,}")
    assert_refused_before(calls, "validate_strokes")  # no 30 GB canvas, nothing drawn


def test_f7_limit_is_the_photo_nodes():
    from hairgraph.image_io import DEFAULT_MAX_PIXELS

    assert S.MAX_IMAGE_PIXELS == DEFAULT_MAX_PIXELS
    ok = json.dumps({"image": {"width": 8000, "height": 8000}, "strokes": [[[0, 0], [1, 1]]]})
    assert S.parse_json_strokes(ok, "ok.json")[1] == (8000, 8000)
    for w, h in [(8001, 8000), (10**30, 1)]:
        text = json.dumps({"image": {"width": w, "height": h}, "strokes": [[[0, 0], [1, 1]]]})
        with pytest.raises(StrokeError, match="x.json: image: .* over the limit"):
            S.parse_json_strokes(text, "x.json")


# ------------------------------------------------------------------------- F8: many strokes


def test_f8_a_million_two_point_strokes(tmp_path, capsys):
    text = ('{"image": {"width": 512, "height": 512}, "strokes": ['
            + ",".join(["[[0,0],[1,1]]"] * 10**6) + "]}")
    code, err, calls, _ = run_strokes(tmp_path, capsys, "million.json", text)
    assert_one_line_error(code, err, "million.json", "over", "10,000 strokes")
    assert "JSON arrays" in err, err  # the cheap count before json.loads builds 3e6 lists
    assert_refused_before(calls, "validate_strokes")


def test_f8_stroke_count_limit(tmp_path, capsys):
    doc = {"image": IMAGE, "strokes": [[[0, 0], [1, 1]]] * (S.MAX_STROKES + 1)}
    code, err, calls, _ = run_strokes(tmp_path, capsys, "many.json", json.dumps(doc))
    assert_one_line_error(code, err, "many.json", "strokes: 10,001 strokes, over the limit")
    assert_refused_before(calls, "validate_strokes")


def test_f8_point_limits_for_programmatic_callers():
    many = [np.zeros((S.MAX_POINTS // 2 + 1, 2)) + [[0, 0]]] * 2
    for fn in (lambda: S.validate_strokes(many, (512, 512), "p"),
               lambda: prepare_strokes(many, 5.0, "p")):
        with pytest.raises(StrokeError, match="p: 1,000,002 points in all strokes, over"):
            fn()
    with pytest.raises(StrokeError, match="p: 10,001 strokes, over the limit"):
        S.validate_strokes([np.eye(2)] * (S.MAX_STROKES + 1), (512, 512), "p")


def test_f8_at_the_cap_is_fast(monkeypatch):
    """10,000 strokes (the limit): parse, validate, resample and draw as whole-array work,
    never one numpy pass per stroke (the wall time: benchmarks/hostile_inputs.py)."""
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 500, (S.MAX_STROKES, 2, 2)).round(1).tolist()
    text = json.dumps({"image": IMAGE, "strokes": [{"points": p} for p in pts]})
    calls = Counter()
    for name in ("prepare_stroke", "resample_stroke", "smooth_stroke", "_dedupe"):
        monkeypatch.setattr(S, name, counting(calls, name, getattr(S, name)))
    monkeypatch.setattr(S.cv2, "polylines", counting(calls, "polylines", S.cv2.polylines))
    raw, size = S.parse_json_strokes(text, "cap.json")
    S.validate_strokes(raw, size, "cap.json")
    out = prepare_strokes(raw, 5.0, "cap.json")
    S.strokes_overlay(np.full((512, 512, 3), 255, np.uint8), out)
    assert len(out) == S.MAX_STROKES
    per_stroke = {k: calls[k] for k in ("prepare_stroke", "resample_stroke", "smooth_stroke",
                                        "_dedupe")}
    assert per_stroke == dict.fromkeys(per_stroke, 0), per_stroke
    assert calls["polylines"] == len(set(S._palette(S.MAX_STROKES)))  # one per colour
    for k in (0, 1234, 9999):  # the vectorised preparation is the per-stroke one
        ref = S.prepare_stroke(raw[k], 5.0)
        assert out[k].shape == ref.shape and np.allclose(out[k], ref, atol=1e-3)


def test_prepare_strokes_matches_prepare_stroke_on_varied_strokes():
    rng = np.random.default_rng(3)
    strokes = []
    for m in (2, 3, 5, 40, 200):
        p = np.cumsum(rng.normal(0, 4, (m, 2)), axis=0) + 100
        p[1:2] = p[0:1] if m > 3 else p[1:2]  # a repeated point
        strokes.append(p)
    for spacing in (0.7, 5.0, 30.0):
        out = prepare_strokes(strokes, spacing, "v")
        for p, o in zip(strokes, out, strict=True):
            ref = S.prepare_stroke(p, spacing)
            assert o.dtype == np.float32 and o.shape == ref.shape
            np.testing.assert_allclose(o, ref, atol=1e-3)
    with pytest.raises(StrokeError, match="v: stroke 2: fewer than 2 distinct"):
        prepare_strokes([strokes[0], np.ones((4, 2))], 5.0, "v")


# ------------------------------------------------------------------------- other hostiles


def test_svg_number_budget(tmp_path, capsys):
    d = "M 0 0 " + "L 1 1 " * (S.MAX_SVG_NUMBERS // 2)
    code, err, *_ = run_strokes(tmp_path, capsys, "numbers.svg", SVG.format(f'<path d="{d}"/>'))
    assert_one_line_error(code, err, "numbers.svg", "100,000 numbers")


def test_svg_element_and_depth_budgets():
    with pytest.raises(StrokeError, match="elements.svg: more than 50,000 elements"):
        parse_svg_strokes(SVG.format("<g/>" * (S.MAX_SVG_ELEMENTS + 1)), "elements.svg")
    deep = "<g>" * 150 + '<path d="M0 0L1 1"/>' + "</g>" * 150
    with pytest.raises(StrokeError, match="deep.svg: .* nesting deeper than 100"):
        parse_svg_strokes(SVG.format(deep), "deep.svg")


def test_svg_too_many_strokes():
    d = "M 0 0 L 1 1 " * (S.MAX_STROKES + 1)
    with pytest.raises(StrokeError, match="many.svg: more than 10,000 strokes"):
        parse_svg_strokes(SVG.format(f'<path d="{d}"/>'), "many.svg")


def test_billion_laughs_through_the_cli(tmp_path, capsys):
    ents = '<!ENTITY a "aaaaaaaaaa">' + "".join(
        f'<!ENTITY {chr(98 + i)} "{("&" + chr(97 + i) + ";") * 10}">' for i in range(9))
    bomb = (f'<?xml version="1.0"?><!DOCTYPE svg [{ents}]>'
            '<svg xmlns="http://www.w3.org/2000/svg"><path id="&j;" d="M0 0L1 1"/></svg>')
    code, err, *_ = run_strokes(tmp_path, capsys, "lol.svg", bomb, max_mib=50)
    assert_one_line_error(code, err, "lol.svg", "entit")


def test_external_entity_without_internal_subset_is_refused():
    # a parameter-entity-free way to reach an external entity is through the internal subset;
    # without one, an undefined entity reference is simply malformed XML
    text = '<svg xmlns="http://www.w3.org/2000/svg"><path id="&x;" d="M0 0L1 1"/></svg>'
    with pytest.raises(StrokeError, match="x.svg: not well-formed XML"):
        parse_svg_strokes(text, "x.svg")


def test_oversized_file_is_refused_before_reading(tmp_path, capsys):
    f = tmp_path / "sparse.json"
    with open(f, "wb") as fh:
        fh.truncate(S.MAX_TEXT_CHARS + 1)  # sparse: nothing is written
    g = write(tmp_path / "st.yaml", GRAPH)
    code = main(["run", "--progress", "none", str(g), "-p", f"s={f}", "-o", str(tmp_path / "o"),
                 "--cache", str(tmp_path / "c")])
    _, err = capsys.readouterr()
    assert_one_line_error(code, err, "sparse.json", "over the limit")


@pytest.mark.parametrize("text,needle", [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"strokes": [[[1e400, 0], [1, 1]]]}', None),
    ('{"strokes": [[[' + "9" * 400 + ', 0], [1, 1]]]}', "stroke 1"),
    ('{"image": {"width": 1e400, "height": 5}, "strokes": [[[0, 0], [1, 1]]]}', "'image'"),
])
def test_json_oddities_are_stroke_errors(text, needle):
    try:
        strokes, size = S.parse_json_strokes(text, "odd.json")
        S.validate_strokes(strokes, (512, 512), "odd.json")
    except StrokeError as exc:
        assert "odd.json" in str(exc) and "\n" not in str(exc)
        assert needle is None or needle in str(exc)
    else:
        pytest.fail("accepted")


# ------------------------------------------------------------------ SVG that declares its size


def test_an_svg_that_declares_its_size_needs_no_photo(tmp_path, capsys):
    svg = SVG.format('<path d="M 10 10 L 200 300"/>')
    code, err, *_ = run_strokes(tmp_path, capsys, "sized.svg", svg)
    assert code == 0, err
    doc = json.loads((tmp_path / "out" / "strokes.strokes.json").read_text())
    assert doc["image"] == {"width": 512, "height": 512}


def test_an_svg_without_a_size_or_photo_is_one_error(tmp_path, capsys):
    svg = '<svg xmlns="http://www.w3.org/2000/svg"><path d="M 10 10 L 200 300"/></svg>'
    code, err, *_ = run_strokes(tmp_path, capsys, "unsized.svg", svg)
    assert_one_line_error(code, err, "unsized.svg", "inputs.image", "no image size")


def test_an_svg_declaring_a_huge_size_is_refused(tmp_path, capsys):
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="100000" height="100000">'
           '<path d="M 10 10 L 200 300"/></svg>')
    code, err, *_ = run_strokes(tmp_path, capsys, "huge.svg", svg)
    assert_one_line_error(code, err, "huge.svg", "over the limit")
