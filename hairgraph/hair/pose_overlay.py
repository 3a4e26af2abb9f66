"""Overlay of the posed standard head on the photo, to judge the head alignment at a glance.

2D points are pixels (u right, v down, pixel centres at integers); 3D points are frame-H mm.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from hairgraph.hair.camera import Camera, head_depth_buffer, project_mesh_outline

#: RGB colours of the overlay elements.
OUTLINE_RGB = (255, 220, 0)
HEAD_LANDMARK_RGB = (0, 230, 90)
DETECTED_RGB = (255, 40, 80)
FACE_BOX_RGB = (60, 150, 255)

#: iBUG-300W contours: (first, last, closed).
IBUG_CONTOURS = (
    (0, 16, False),  # jaw
    (17, 21, False),  # subject's right brow
    (22, 26, False),  # left brow
    (27, 30, False),  # nose bridge
    (31, 35, False),  # nostrils
    (36, 41, True),  # subject's right eye
    (42, 47, True),  # left eye
    (48, 59, True),  # outer lips
    (60, 67, True),  # inner lips
)

_SHIFT = 4  # sub-pixel bits for cv2 drawing
#: Curvature radius (mm) of the head at its silhouette, for the outline's depth tolerance.
SILHOUETTE_RADIUS_MM = 80.0


def outline_depth_tolerance(camera: Camera) -> float:
    """Depth-test tolerance (mm) for silhouette edges: the depth change one pixel inside a
    silhouette of radius ``SILHOUETTE_RADIUS_MM``, ``sqrt(2 r / px_per_mm)``, at least 2 mm.

    The depth buffer is sampled at the nearest pixel centre; at a grazing silhouette that
    pixel sees the surface up to about this much nearer than the edge itself, so a plain 2 mm
    tolerance drops most silhouette edges and the outline comes out dashed.
    """
    s = float(np.asarray(camera.px_per_mm(camera.t[2])).reshape(-1)[0])
    return max(2.0, float(np.sqrt(2.0 * SILHOUETTE_RADIUS_MM / s)))


def _fixed(p: np.ndarray) -> np.ndarray:
    return np.round(p * (1 << _SHIFT)).astype(np.int32)


def _finite_runs(poly: np.ndarray) -> list[np.ndarray]:
    """Split a (k, 2) polyline at non-finite points (e.g. pinhole points behind the camera)."""
    ok = np.all(np.isfinite(poly), axis=1)
    cuts = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    return [poly[a:b] for a, b in zip(cuts[::2], cuts[1::2], strict=True) if b - a >= 2]


def _polylines(img, polys, color, thickness, closed=False):
    runs = []
    for p in polys:
        q = np.asarray(p, dtype=np.float64)
        if closed and len(q) >= 3 and np.all(np.isfinite(q)):
            q = np.vstack([q, q[:1]])
        runs.extend(_fixed(r) for r in _finite_runs(q))
    if runs:
        cv2.polylines(img, runs, False, color, thickness, cv2.LINE_AA, _SHIFT)


def _dots(img, points, color, radius):
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    for c in _fixed(p[np.all(np.isfinite(p), axis=1)]):
        cv2.circle(img, (int(c[0]), int(c[1])), radius << _SHIFT, color, -1, cv2.LINE_AA, _SHIFT)


def _contours(points: np.ndarray) -> list[tuple[np.ndarray, bool]]:
    return [(points[a : b + 1], closed) for a, b, closed in IBUG_CONTOURS]


def pose_overlay(
    image_rgb: Any,
    camera: Camera,
    head_vertices: Any,
    head_faces: Any,
    head_landmarks: Any,
    detected_landmarks_2d: Any = None,
    face_box: Any = None,
) -> np.ndarray:
    """Draw the posed standard head over the photo.

    * the head's projected silhouette (:func:`project_mesh_outline` with a depth buffer, so
      hidden edges are dropped; tolerance :func:`outline_depth_tolerance`), in ``OUTLINE_RGB``;
    * the head's 68 projected 3D landmarks as dots joined along the iBUG contours (jaw,
      brows, nose, eyes, lips), in ``HEAD_LANDMARK_RGB``;
    * the detected 2D landmarks, if given, as dots (joined along the contours when there are
      68), in ``DETECTED_RGB``;
    * the face box, if given, in ``FACE_BOX_RGB``.

    Lines are anti-aliased; their width grows with the image size.

    Parameters
    ----------
    image_rgb : (H, W, 3) uint8 (or (H, W) uint8 gray); the camera's image size.
    camera : the head pose.
    head_vertices : (V, 3) mm, frame H.   head_faces : (F, 3) int, consistent winding.
    head_landmarks : (68, 3) mm, frame H, iBUG order.
    detected_landmarks_2d : (N, 2) px or None.
    face_box : (x, y, w, h) px or None.

    Returns
    -------
    (H, W, 3) uint8 RGB (a new array).
    """
    img = _check_overlay_image(image_rgb, camera)
    lm3 = np.asarray(head_landmarks, dtype=np.float64)
    if lm3.shape != (68, 3):
        raise ValueError(f"head_landmarks must be (68, 3) mm, got shape {lm3.shape}")
    out = np.ascontiguousarray(np.dstack([img] * 3) if img.ndim == 2 else img.copy())
    thick = max(1, round(max(img.shape[:2]) / 500))
    radius = thick + 1

    zbuf = head_depth_buffer(camera, head_vertices, head_faces)
    eps = outline_depth_tolerance(camera)
    outline = project_mesh_outline(camera, head_vertices, head_faces, zbuf, eps)
    _polylines(out, outline, OUTLINE_RGB, thick)
    if face_box is not None:
        _draw_face_box(out, face_box, thick)
    uv, _ = camera.project(lm3)
    for pts, closed in _contours(uv):
        _polylines(out, [pts], HEAD_LANDMARK_RGB, thick, closed)
    _dots(out, uv, HEAD_LANDMARK_RGB, radius)
    if detected_landmarks_2d is not None:
        _draw_detected(out, detected_landmarks_2d, thick, radius)
    return out


def _check_overlay_image(image_rgb: Any, camera: Camera) -> np.ndarray:
    img = np.asarray(image_rgb)
    if img.dtype != np.uint8 or not (img.ndim == 2 or (img.ndim == 3 and img.shape[2] == 3)):
        raise ValueError(f"image_rgb must be (H, W, 3) uint8, got {img.shape} {img.dtype}")
    if img.shape[:2] != (camera.height, camera.width):
        raise ValueError(
            f"image size {img.shape[1]}x{img.shape[0]} != camera image size "
            f"{camera.width}x{camera.height}"
        )
    return img


def _draw_face_box(out: np.ndarray, face_box: Any, thick: int) -> None:
    box = np.asarray(face_box, dtype=np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)):
        raise ValueError(f"face_box must be (x, y, w, h) px, got {face_box!r}")
    x, y, w, h = box
    corners = np.array([[x, y], [x + w - 1, y], [x + w - 1, y + h - 1], [x, y + h - 1]])
    _polylines(out, [corners], FACE_BOX_RGB, thick, closed=True)


def _draw_detected(out: np.ndarray, detected_landmarks_2d: Any, thick: int, radius: int) -> None:
    det = np.asarray(detected_landmarks_2d, dtype=np.float64)
    if det.ndim != 2 or det.shape[1] != 2:
        raise ValueError(f"detected_landmarks_2d must be (N, 2) px, got shape {det.shape}")
    if len(det) == 68:
        for pts, closed in _contours(det):
            _polylines(out, [pts], DETECTED_RGB, max(1, thick // 2), closed)
    _dots(out, det, DETECTED_RGB, radius)
