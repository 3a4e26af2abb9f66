"""Head pose on rendered photos of the standard head with a known camera (issue criterion:
projected landmarks within 5 % of the face width of the truth, for auto and landmarks)."""

import cv2
import numpy as np
import pytest

from hairgraph.hair.head import build_standard_head
from hairgraph.hair.pose import IBUG_RIGID, detect_face_and_eyes, manual_camera
from hairgraph.hair.render_photo import linear_to_display, render_hair_photo

FRAMINGS = [(1.6, (255.5, 230.0)), (2.0, (270.0, 210.0))]  # px/mm, head origin


@pytest.fixture(scope="module")
def head():
    return build_standard_head()


def render(head, scale, origin):
    truth = manual_camera((512, 512), 0.0, 0.0, 0.0, scale, origin)
    shot = render_hair_photo(truth, np.zeros((0, 2, 3), np.float32), None, head.vertices,
                             head.faces)
    gray = cv2.cvtColor(linear_to_display(shot.image), cv2.COLOR_RGB2GRAY)
    return truth, gray


def landmark_error(camera, truth, head) -> float:
    """Mean distance of the projected rigid landmarks to the truth / the true face width."""
    rigid = list(IBUG_RIGID)
    uv, _ = camera.project(head.landmarks)
    uv_t, _ = truth.project(head.landmarks)
    face_width = np.linalg.norm(uv_t[16] - uv_t[0])
    return float(np.linalg.norm(uv - uv_t, axis=1)[rigid].mean() / face_width)


@pytest.mark.parametrize("scale,origin", FRAMINGS)
def test_auto_pose_on_a_rendered_head(head, scale, origin):
    from hairgraph.hair.landmarks import auto_pose_from_haar

    truth, gray = render(head, scale, origin)
    face, eyes = detect_face_and_eyes(gray)
    assert face is not None
    camera = auto_pose_from_haar((512, 512), face, eyes, head)
    assert landmark_error(camera, truth, head) < 0.05  # measured 4.5 %


@pytest.mark.parametrize("scale,origin", FRAMINGS)
def test_landmarks_pose_on_a_rendered_head(head, scale, origin):
    pytest.importorskip("dlib", reason="optional extra hairgraph[landmarks] not installed")
    from hairgraph.hair.landmarks import detect_landmarks, pose_from_landmarks

    truth, gray = render(head, scale, origin)
    detected = detect_landmarks(gray)
    assert detected is not None
    camera, _ = pose_from_landmarks((512, 512), detected, head)
    assert landmark_error(camera, truth, head) < 0.05  # measured 1.6-2.7 %
