"""Pose-aware automatic hair mask (HairMask method grabcut with a camera): IoU against the exact
masks of rendered photos, and a plausible mask on a real portrait (scikit-image's astronaut)."""

import numpy as np
import pytest

from hairgraph.hair.hair_mask import HairMaskError, grabcut_hair_mask, pose_hair_mask
from hairgraph.hair.head import build_standard_head, head_sdf_grid
from hairgraph.hair.pose import detect_face_and_eyes, manual_camera, photo_gray
from hairgraph.hair.render_photo import linear_to_display, render_hair_photo, trace_strokes
from hairgraph.hair.roots import scalp_roots
from hairgraph.hair.styles import CATALOGUE, generate_style

SIZE = 384
#: (style, yaw in degrees): short to long, curly, an up-do, turned both ways.
CASES = [
    ("bob_chin", 0.0),
    ("long_wavy_side_part", 25.0),
    ("afro", 15.0),
    ("half_up", -10.0),
    ("short_curly", 10.0),
    ("long_straight_centre", -25.0),
]


@pytest.fixture(scope="module")
def standard():
    head = build_standard_head()
    roots = scalp_roots(head, count=3000, seed=0)
    sdf = head_sdf_grid(head, spacing_mm=2.0, pad_mm=40.0)
    return head, roots, sdf


def render(standard, style, yaw):
    """A 384 px photo of ``style`` at ``yaw``: (display RGB, exact mask, camera, strokes)."""
    head, roots, sdf = standard
    hair = generate_style(CATALOGUE[style], head, roots, sdf, samples=60)
    camera = manual_camera((SIZE, SIZE), yaw, 0.0, 0.0, 0.9, (191.5, 160.0))
    shot = render_hair_photo(camera, hair.points, hair.valid, head.vertices, head.faces, seed=1)
    strokes = trace_strokes(shot, camera, hair.points, hair.valid, count=8, seed=1,
                            min_length_px=15.0)
    return linear_to_display(shot.image), shot.mask, camera, strokes


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("style, yaw", CASES)
def test_pose_mask_matches_rendered_hair(standard, style, yaw):
    photo, truth, camera, strokes = render(standard, style, yaw)
    mask = pose_hair_mask(photo, strokes, camera, standard[0])
    score = iou(mask, truth)
    print(f"{style} yaw {yaw:+.0f}: IoU {score:.3f}")
    # measured 0.899 0.921 0.926 0.903 0.949 0.910
    assert score >= 0.85, f"{style} yaw {yaw}: IoU {score:.3f}"


def test_pose_beats_the_face_box_seeding(standard):
    photo, truth, camera, strokes = render(standard, "long_straight_centre", -25.0)
    face, _ = detect_face_and_eyes(photo_gray(photo))
    rough = grabcut_hair_mask(photo, strokes, face)
    posed = pose_hair_mask(photo, strokes, camera, standard[0])
    assert iou(posed, truth) > iou(rough, truth)


def test_pose_mask_checks_its_inputs(standard):
    photo, truth, camera, strokes = render(standard, "bob_chin", 0.0)
    with pytest.raises(HairMaskError, match="camera image size"):
        pose_hair_mask(photo[:-1], strokes, camera, standard[0])
    with pytest.raises(HairMaskError, match="head needs"):
        pose_hair_mask(photo, strokes, camera, object())
    with pytest.raises(HairMaskError, match="at least one stroke"):
        pose_hair_mask(photo, [], camera, standard[0])


# --------------------------------------------------------------------------------------------
# A real portrait
# --------------------------------------------------------------------------------------------

#: Strokes drawn on the astronaut's hair (px, root to tip): over the crown to either side.
ASTRONAUT_STROKES = [
    np.array([[215, 40], [190, 50], [172, 80], [166, 115]], float),
    np.array([[225, 40], [250, 48], [270, 75], [276, 110]], float),
]


@pytest.fixture(scope="module")
def astronaut_mask(standard):
    skdata = pytest.importorskip("skimage.data")
    from hairgraph.hair.landmarks import (
        auto_pose_from_haar,
        detect_landmarks,
        landmarks_available,
        pose_from_landmarks,
    )

    rgb = skdata.astronaut()
    gray = photo_gray(rgb)
    head = standard[0]
    if landmarks_available():
        camera, _ = pose_from_landmarks((512, 512), detect_landmarks(gray), head)
    else:
        face, eyes = detect_face_and_eyes(gray)
        camera = auto_pose_from_haar((512, 512), face, eyes, head)
    return rgb, pose_hair_mask(rgb, ASTRONAUT_STROKES, camera, head)


def test_astronaut_mask_is_plausible(astronaut_mask):
    """Her hair (brown, above and beside the face box (177, 67, 93, 93)) is in; the flag
    (left), the shuttle model (right) and the spacesuit (below the chin) are out."""
    rgb, mask = astronaut_mask
    area = mask.sum()
    assert 0.02 * mask.size < area < 0.12 * mask.size  # measured 0.045
    v, u = np.nonzero(mask)
    assert np.mean(v < 67 + 93) > 0.95  # above the bottom of the face box
    assert np.mean((u > 140) & (u < 310)) > 0.98  # beside the face, not out to the flag
    crown = mask[20:60, 180:270]
    assert crown.mean() > 0.9  # the hair on top of her head
    assert not mask[:, :100].any()  # the flag
    assert not mask[:, 350:].any()  # the shuttle model
    assert mask[200:].sum() == 0  # the spacesuit
    face = mask[100:150, 195:255]  # eyes to mouth
    assert face.mean() < 0.01
