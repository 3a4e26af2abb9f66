"""Samples hidden behind the head are left out of retrieval (hairgraph.hair.occlusion, §3.3):
the depth test, the replacement that keeps Eq. 1 exact over the visible samples, and a
stroke that Eq. 1 as printed matches to a strand behind the head."""

import numpy as np

from hairgraph.hair.camera import WeakPerspectiveCamera, camera_rotation, head_depth_buffer
from hairgraph.hair.occlusion import HeadOcclusion, hidden_samples, hide_occluded_samples
from hairgraph.hair.retrieval import project_coarse, project_visible, retrieve, stroke_distance

#: Frontal orthographic camera, 1 px a mm: (x, y, z) mm -> (u, v) = (x, -y) px.
CAMERA = WeakPerspectiveCamera(camera_rotation(0, 0, 0), [0, 0, 1000], 1.0, 0, 0, 640, 480)


def occluder(z: float = 50.0) -> np.ndarray:
    """The depth buffer of a square head stand-in over u, v in [100, 300] px at height z mm."""
    quad = np.array([[100, -100, z], [300, -100, z], [300, -300, z], [100, -300, z]], float)
    return head_depth_buffer(CAMERA, quad, np.array([[0, 1, 2], [0, 2, 3]]))


def line(u0: float, u1: float, v: float, z: float, n: int = 41) -> np.ndarray:
    """A strand (n, 3) mm projecting to the segment (u0, v) -> (u1, v) px, at height z."""
    u = np.linspace(u0, u1, n)
    return np.stack([u, np.full(n, -v), np.full(n, z)], axis=1).astype(np.float32)


def test_depth_convention_of_the_fixture():
    zbuf = occluder()
    _, behind = CAMERA.project(line(150, 160, 200, 0.0))
    _, front = CAMERA.project(line(150, 160, 200, 100.0))
    assert np.isinf(zbuf[50, 50]) and np.isfinite(zbuf[200, 200])
    assert np.all(behind > zbuf[200, 150]) and np.all(front < zbuf[200, 150])


def test_hidden_samples_is_the_depth_test_inside_the_image_only():
    zbuf = occluder()
    ref = float(zbuf[200, 200])
    uv = np.array([[200, 200], [200, 200], [200, 200], [50, 50], [-40, 200], [np.nan, 1]])
    depth = np.array([ref - 10, ref + 1.5, ref + 2.5, ref + 99, ref + 99, ref + 99])
    np.testing.assert_array_equal(hidden_samples(uv, depth, zbuf),
                                  [False, False, True, False, False, False])
    # eps 2 mm by default; 0 makes a sample 1.5 mm behind the surface hidden
    assert hidden_samples(uv[1], depth[1], zbuf, eps=0.0)


def test_hidden_samples_become_visible_samples_of_their_own_strand():
    uv = np.arange(4 * 4 * 2, dtype=np.float32).reshape(4, 4, 2)
    before = uv.copy()
    hidden = np.array([[False, True, True, False],    # middle: the sample before each
                       [True, True, False, False],    # leading: the first visible one
                       [True, True, True, True],      # none visible
                       [False, False, False, False]])
    seen = hide_occluded_samples(uv, hidden)
    np.testing.assert_array_equal(seen, [True, True, False, True])
    np.testing.assert_array_equal(uv[0], before[0][[0, 0, 0, 3]])
    np.testing.assert_array_equal(uv[1], before[1][[2, 2, 2, 3]])
    np.testing.assert_array_equal(uv[2], before[2])  # left as it was (the caller drops it)
    np.testing.assert_array_equal(uv[3], before[3])


def test_eq1_over_the_replaced_strands_is_eq1_over_the_visible_samples():
    rng = np.random.default_rng(3)
    uv = rng.uniform(0, 400, (30, 20, 2)).astype(np.float32)
    hidden = rng.random((30, 20)) < 0.4
    hidden[5] = True
    stroke = rng.uniform(0, 400, (12, 2)).astype(np.float32)
    replaced = uv.copy()
    seen = hide_occluded_samples(replaced, hidden)
    got = stroke_distance(stroke, replaced, seen)
    for s in range(len(uv)):
        if not seen[s]:
            assert np.isinf(got[s])
            continue
        visible = uv[s][~hidden[s]]
        want = np.linalg.norm(stroke[:, None] - visible[None], axis=2).min(axis=1).sum()
        np.testing.assert_allclose(got[s], want, rtol=1e-5)


def test_a_strand_behind_the_head_no_longer_matches_a_stroke_drawn_over_it():
    """Example 0's strand lies exactly under the stroke but behind the head stand-in; example
    1's lies 5 px below it, in front. Eq. 1 as printed picks example 0; with the occlusion,
    example 1, in the coarse pass and in the full-resolution refinement alike."""
    zbuf = occluder()
    stroke = np.stack([np.linspace(120, 280, 33), np.full(33, 200.0)], axis=1)
    behind, front = line(120, 280, 200, 0.0), line(120, 280, 205, 100.0)
    coarse = np.stack([behind[None, ::4], front[None, ::4]])  # (2, 1, 11, 3)
    full = {0: behind[None], 1: front[None]}

    def strands(e):
        return full[e], np.ones(1, bool)

    kwargs = {"root_index": np.zeros(1, int), "sample_index": np.arange(0, 41, 4),
              "full_strands": strands}
    plain = project_coarse(CAMERA, coarse, np.ones((2, 1), bool), **kwargs)
    seen = project_coarse(CAMERA, coarse, np.ones((2, 1), bool),
                          occlusion=HeadOcclusion(lambda: zbuf), **kwargs)
    for refine, drawn in ((0, front[::4]), (2, front)):
        assert retrieve(stroke, plain, keep=2, refine=refine).example == 0
        result = retrieve(stroke, seen, keep=1, refine=refine)
        assert result.example == 1
        want = stroke_distance(stroke, CAMERA.project(drawn[None])[0])[0]
        assert 5.0 * len(stroke) <= want
        np.testing.assert_allclose(result.distance, want, rtol=1e-5)
    assert not seen.valid[0, 0] and seen.valid[1, 0]
    both = np.stack([behind, front])
    assert project_visible(CAMERA, both)[1].tolist() == [True, True]
    uv, visible = project_visible(CAMERA, both, HeadOcclusion(lambda: zbuf))
    assert visible.tolist() == [False, True] and uv.dtype == np.float32


def test_the_depth_buffer_is_made_once_and_only_when_used():
    calls = []

    def depth_buffer():
        calls.append(1)
        return occluder()

    occ = HeadOcclusion(depth_buffer)
    assert calls == []
    uv = np.array([[[200.0, 200.0], [50.0, 50.0]]], np.float32)
    for _ in range(2):
        seen = occ.apply(uv.copy(), np.array([[1e6, 1e6]]))
    assert calls == [1] and seen.tolist() == [True]
