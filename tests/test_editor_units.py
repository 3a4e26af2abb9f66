"""The editor's small pieces without a server: the stroke history, save-path confinement, the
SVG rounding and the strand rasteriser (known-answer pictures)."""

from __future__ import annotations

import numpy as np
import pytest

from hairgraph.editor.history import History, Stroke, svg_rounded
from hairgraph.editor.paths import PathRefused, confined_path
from hairgraph.editor.render import _polylines


def stroke(x: float) -> Stroke:
    return Stroke(svg_rounded([[x, 0.0], [x, 10.0]]))


def test_history_undo_redo_and_checkpoints():
    h = History([stroke(1)])
    assert not h.can_undo and h.version == 0
    h.add(stroke(2))
    h.pin(1, "afro")
    assert [s.pin for s in h.current] == [None, "afro"] and h.version == 2
    assert h.undo() and h.current[1].pin is None and h.can_redo
    h.delete(0)
    assert not h.can_redo and [s.points[0, 0] for s in h.current] == [2.0]
    saved = h.checkpoint()
    h.add(stroke(3))
    h.restore(saved)
    assert len(h.current) == 1 and h.version == saved[3] and not h.can_redo
    while h.undo():
        pass
    assert [s.points[0, 0] for s in h.current] == [1.0]
    assert not h.undo() and h.redo()


def test_svg_rounding_is_what_the_svg_reader_gives_back():
    from hairgraph.hair.strokes import parse_svg_strokes, strokes_to_svg

    raw = np.array([[10.004, 20.006], [10.001, 20.009], [15.5551, 30.12345], [40.0, 50.0]])
    rounded = svg_rounded(raw)
    assert rounded.tolist() == [[10.0, 20.01], [15.56, 30.12], [40.0, 50.0]]  # repeat dropped
    back = parse_svg_strokes(strokes_to_svg([rounded], (64, 64)), image_size=(64, 64))[0]
    assert np.array_equal(back, rounded)
    assert not rounded.flags.writeable


def test_save_paths_stay_inside_the_folder(tmp_path):
    folder = tmp_path / "graph"
    (folder / "sub").mkdir(parents=True)
    outside = tmp_path / "outside"
    outside.mkdir()
    (folder / "out").symlink_to(outside, target_is_directory=True)
    (folder / "sub" / "link.svg").symlink_to(outside / "x.svg")
    assert confined_path(folder, "sub/a.svg") == folder.resolve() / "sub" / "a.svg"
    assert confined_path(folder, "new/b.SVG") == folder.resolve() / "new" / "b.SVG"
    for bad in ("../a.svg", "sub/../../a.svg", "/tmp/a.svg", "out/a.svg", "sub/link.svg",
                "a.txt", "sub", "", " ", "a\\b.svg", "a\0.svg", "x" * 500 + ".svg"):
        with pytest.raises(PathRefused):
            confined_path(folder, bad)


def test_polylines_draw_runs_of_kept_points_in_their_colours():
    out = np.zeros((40, 40, 3), np.uint8)
    uv = np.array([[[5.0, 5.0], [5.0, 15.0], [5.0, 25.0], [5.0, 35.0]],
                   [[30.0, 5.0], [30.0, 15.0], [30.0, 25.0], [30.0, 35.0]]])
    keep = np.array([[True, True, False, True], [True, True, True, True]])
    colors = np.array([[255, 0, 0], [0, 255, 0]], np.uint8)
    _polylines(out, uv, keep, colors)
    assert out[10, 5, 0] > 200 and out[10, 5, 1] == 0  # strand 0, its first segment
    assert out[30, 5].max() == 0  # points 2-3 of strand 0 are not both kept: no segment
    assert out[30, 30, 1] > 200 and out[30, 30, 0] == 0  # strand 1 drawn to its tip
    assert out[20, 18].max() == 0  # nothing between the strands
    rgba = np.zeros((40, 40, 4), np.uint8)
    _polylines(rgba, uv, keep, colors)
    assert rgba[10, 5, 3] > 200 and rgba[20, 18, 3] == 0  # opaque on strands only


def test_the_warm_up_stroke_is_the_longest_valid_strand():
    from hairgraph.editor.matcher import longest_strand

    t = np.linspace(0.0, 1.0, 5)[:, None]
    uv = np.zeros((2, 3, 5, 2), np.float32)
    uv[0, 0] = t * [30, 40]  # 50 px
    uv[0, 1] = t * [300, 400]  # 500 px, but not valid
    uv[1, 2] = t * [0, 120]  # 120 px: the longest valid one
    uv[1, 1] = t * [0, 900]
    uv[1, 1, 3] = np.nan  # not finite
    valid = np.ones((2, 3), bool)
    valid[0, 1] = False
    assert np.array_equal(longest_strand(uv, valid), uv[1, 2])
    assert longest_strand(uv, np.zeros((2, 3), bool)) is None
    assert longest_strand(np.zeros((1, 2, 5, 2), np.float32), np.ones((1, 2), bool)) is None


def test_the_matchers_memos_are_emptied_past_their_limit(monkeypatch):
    from hairgraph.editor import matcher

    monkeypatch.setattr(matcher, "MEMO_LIMIT", 3)
    memo = {}
    for k in range(4):
        matcher.remember(memo, k, str(k))
    assert memo == {k: str(k) for k in range(4)}  # at the limit: kept
    matcher.remember(memo, 9, "9")
    assert memo == {9: "9"}  # over it: emptied, then the new entry
    a = np.array([[1.0, 2.0], [3.0, 4.0]])
    assert matcher.stroke_key(a) == matcher.stroke_key(a.astype(np.float32)[::1].copy())
    assert matcher.stroke_key(a) != matcher.stroke_key(a + 0.5)
