"""Overlay of the posed standard head: outline, projected landmarks, detections, face box."""

import numpy as np
import pytest

from hairgraph.hair.camera import head_depth_buffer, project_mesh_outline
from hairgraph.hair.head import build_standard_head
from hairgraph.hair.pose import manual_camera
from hairgraph.hair.pose_overlay import (
    DETECTED_RGB,
    FACE_BOX_RGB,
    HEAD_LANDMARK_RGB,
    outline_depth_tolerance,
    pose_overlay,
)

W, H = 320, 240
GRAY = 90


@pytest.fixture(scope="module")
def head():
    return build_standard_head(resolution_mm=4.0)


@pytest.fixture(scope="module")
def scene(head):
    cam = manual_camera((W, H), yaw=10, pitch=-5, roll=3, scale_px_per_mm=0.8,
                        head_origin_px=(160, 130))  # fmt: skip
    img = np.full((H, W, 3), GRAY, np.uint8)
    return cam, img


def near(out, uv, rgb, tol=60):
    """Per point: is any pixel within 1 px of uv close to the colour rgb?"""
    iu, iv = np.rint(uv).astype(int).T
    hits = np.zeros(len(uv), bool)
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            px = out[np.clip(iv + dv, 0, H - 1), np.clip(iu + du, 0, W - 1)].astype(int)
            hits |= np.abs(px - np.array(rgb)).sum(axis=1) < tol
    return hits


def test_overlay_draws_projected_landmarks(head, scene):
    cam, img = scene
    out = pose_overlay(img, cam, head.vertices, head.faces, head.landmarks)
    assert out.shape == img.shape and out.dtype == np.uint8
    assert np.all(img == GRAY)  # the input is not modified
    uv, _ = cam.project(head.landmarks)
    assert near(out, uv, HEAD_LANDMARK_RGB).all()
    # Nothing is drawn far from the projected head.
    vuv, _ = cam.project(head.vertices)
    lo, hi = np.floor(vuv.min(axis=0)).astype(int) - 3, np.ceil(vuv.max(axis=0)).astype(int) + 3
    keep = np.ones((H, W), bool)
    keep[max(lo[1], 0) : hi[1], max(lo[0], 0) : hi[0]] = False
    assert np.all(out[keep] == GRAY)


def test_overlay_draws_visible_outline(head, scene):
    cam, img = scene
    out = pose_overlay(img, cam, head.vertices, head.faces, head.landmarks)
    zbuf = head_depth_buffer(cam, head.vertices, head.faces)
    eps = outline_depth_tolerance(cam)
    lines = project_mesh_outline(cam, head.vertices, head.faces, zbuf, eps)
    pts = np.vstack(lines)
    drawn = np.abs(out[np.clip(np.rint(pts[:, 1]).astype(int), 0, H - 1),
                       np.clip(np.rint(pts[:, 0]).astype(int), 0, W - 1)].astype(int) - GRAY)
    assert (drawn.sum(axis=1) > 30).mean() > 0.9  # fmt: skip
    # The depth test drops hidden silhouette edges: fewer than with no depth test at all.
    all_lines = project_mesh_outline(cam, head.vertices, head.faces)
    assert sum(map(len, lines)) < sum(map(len, all_lines))


def test_overlay_draws_detections_and_face_box(head, scene):
    cam, img = scene
    uv, _ = cam.project(head.landmarks)
    detected = uv + [0.0, 14.0]
    box = (120.0, 60.0, 80.0, 90.0)
    out = pose_overlay(img, cam, head.vertices, head.faces, head.landmarks, detected, box)
    assert near(out, detected, DETECTED_RGB).mean() > 0.95  # a few may sit under later dots
    edge = np.array([[130.0, 60.0], [199.0, 100.0], [160.0, 149.0], [120.0, 70.0]])
    assert near(out, edge, FACE_BOX_RGB, tol=150).all()
    few = pose_overlay(img, cam, head.vertices, head.faces, head.landmarks, detected[:5])
    assert near(few, detected[:5], DETECTED_RGB).all()


def test_overlay_line_width_scales_with_image(head):
    small = manual_camera((W, H), scale_px_per_mm=0.8)
    big = manual_camera((4 * W, 4 * H), scale_px_per_mm=3.2)
    a = pose_overlay(np.zeros((H, W, 3), np.uint8), small, head.vertices, head.faces,
                     head.landmarks)  # fmt: skip
    b = pose_overlay(np.zeros((4 * H, 4 * W, 3), np.uint8), big, head.vertices, head.faces,
                     head.landmarks)  # fmt: skip
    # Same drawing scaled 4x: with thicker lines the inked fraction stays comparable.
    fa, fb = (np.any(x > 0, axis=2).mean() for x in (a, b))
    assert fb > 0.5 * fa


def test_overlay_pinhole_and_gray(head):
    cam = manual_camera((W, H), yaw=-20, model="pinhole", scale_px_per_mm=0.8)
    gray = np.full((H, W), GRAY, np.uint8)
    out = pose_overlay(gray, cam, head.vertices, head.faces, head.landmarks)
    assert out.shape == (H, W, 3)
    uv, _ = cam.project(head.landmarks)
    assert near(out, uv, HEAD_LANDMARK_RGB).all()


def test_overlay_rejects_bad_input(head, scene):
    cam, img = scene
    with pytest.raises(ValueError, match="camera image size"):
        pose_overlay(img[:-1], cam, head.vertices, head.faces, head.landmarks)
    with pytest.raises(ValueError, match="head_landmarks"):
        pose_overlay(img, cam, head.vertices, head.faces, head.landmarks[:60])
    with pytest.raises(ValueError, match="detected_landmarks_2d"):
        pose_overlay(img, cam, head.vertices, head.faces, head.landmarks, np.zeros((5, 3)))
