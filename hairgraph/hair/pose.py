"""Head pose (the transform T of the paper) from landmarks, a face box, or manual angles.

See ALGORITHMS §2. All 3D points are frame-H millimetres, all 2D points pixels
(u right, v down, pixel centres at integers); ``image_size`` is ``(width, height)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hairgraph.hair.camera import (
    DEFAULT_WEAK_DISTANCE_MM,
    R0,
    Camera,
    PinholeCamera,
    WeakPerspectiveCamera,
    camera_rotation,
)

from ..errors import DataError

#: iBUG-300W 68-point groups (0-based indices).
IBUG_JAW = tuple(range(0, 17))
IBUG_BROWS = tuple(range(17, 27))
IBUG_NOSE = tuple(range(27, 36))
IBUG_EYE_RIGHT = tuple(range(36, 42))  # subject's right eye (the viewer's left)
IBUG_EYE_LEFT = tuple(range(42, 48))  # subject's left eye
IBUG_MOUTH = tuple(range(48, 68))
#: The 51 rigid landmarks: all but the 17 jaw-contour points, which slide with pose (§2.2.3).
IBUG_RIGID = tuple(range(17, 68))
#: Brows, nose and eyes only: use when the mouth has an expression.
IBUG_RIGID_NO_MOUTH = tuple(range(17, 48))


class PoseError(DataError):
    """Pose input is unusable (one-line message)."""


def _check_correspondences(points_3d: Any, points_2d: Any, minimum: int):
    p3 = np.asarray(points_3d, dtype=np.float64)
    p2 = np.asarray(points_2d, dtype=np.float64)
    if p3.ndim != 2 or p3.shape[1] != 3:
        raise PoseError(f"points_3d must be (N, 3) mm, got shape {p3.shape}")
    if p2.shape != (len(p3), 2):
        raise PoseError(f"points_2d must be (N, 2) = ({len(p3)}, 2) px, got shape {p2.shape}")
    if len(p3) < minimum:
        raise PoseError(f"need at least {minimum} landmark correspondences, got {len(p3)}")
    if not (np.all(np.isfinite(p3)) and np.all(np.isfinite(p2))):
        raise PoseError("landmarks contain NaN or inf")
    return p3, p2


def _image_size(image_size: Any) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in image_size)
    except (TypeError, ValueError) as exc:
        raise PoseError(f"image_size must be (width, height), got {image_size!r}") from exc
    if w < 1 or h < 1:
        raise PoseError(f"image_size must be positive, got {image_size!r}")
    return w, h


def _rms(residual: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(residual.reshape(-1, 2) ** 2, axis=1))))


# --------------------------------------------------------------------------------------------
# Weak perspective from landmarks (§2.2.5)
# --------------------------------------------------------------------------------------------


def weak_pose_closed_form(points_3d: Any, points_2d: Any) -> tuple[np.ndarray, float, np.ndarray]:
    """Affine fit ``uv = A @ X + b`` and its nearest scaled rotation.

    Returns
    -------
    R : (3, 3) rotation (rows 1-2 = U V1^T of the SVD of A, row 3 = r1 x r2).
    s : px/mm, mean of the two singular values.
    b : (2,) px, where the frame-H origin projects.
    """
    p3, p2 = _check_correspondences(points_3d, points_2d, 4)
    design = np.hstack([p3, np.ones((len(p3), 1))])
    sol, *_ = np.linalg.lstsq(design, p2, rcond=None)  # (4, 2)
    A, b = sol[:3].T, sol[3]
    U, sig, Vt = np.linalg.svd(A, full_matrices=False)
    rows = U @ Vt
    R = np.vstack([rows, np.cross(rows[0], rows[1])])
    return R, float(sig.mean()), b


def _weak_residual(params: np.ndarray, p3: np.ndarray, p2: np.ndarray) -> np.ndarray:
    R = Rotation.from_rotvec(params[:3]).as_matrix()
    uv = np.exp(params[3]) * (p3 @ R[:2].T) + params[4:6]
    return (uv - p2).ravel()


def weak_pose_from_landmarks(
    points_3d: Any, points_2d: Any, image_size: Any, huber_px: float = 1.0
) -> tuple[WeakPerspectiveCamera, float]:
    """Weak-perspective camera from >= 4 3D-2D landmark pairs.

    Closed form (affine least squares + SVD), then a robust refinement of (rotation vector,
    log s, tu, tv) with ``scipy.optimize.least_squares`` and a Huber loss (``huber_px``).
    If the closed form does not face the camera (``R[2, 2] >= 0``), the refinement is also
    started from the frontal ``R0`` and the better result is kept.

    Parameters
    ----------
    points_3d : (N, 3) mm, frame H (e.g. ``landmarks[IBUG_RIGID]``).
    points_2d : (N, 2) px, same order.
    image_size : (width, height) px.

    Returns
    -------
    camera : with ``t = (0, 0, DEFAULT_WEAK_DISTANCE_MM)``.
    rms_px : RMS reprojection error over the landmarks.
    """
    p3, p2 = _check_correspondences(points_3d, points_2d, 4)
    w, h = _image_size(image_size)
    R, s, b = weak_pose_closed_form(p3, p2)
    if not (np.isfinite(s) and s > 0):
        raise PoseError("landmarks are degenerate (affine fit has zero scale)")
    starts = [R]
    if R[2, 2] >= 0:
        starts.append(R0.copy())
    best = None
    for r_init in starts:
        x0 = np.r_[Rotation.from_matrix(r_init).as_rotvec(), np.log(s), b]
        res = least_squares(
            _weak_residual, x0, args=(p3, p2), loss="huber", f_scale=huber_px, method="trf"
        )
        if best is None or res.cost < best.cost:
            best = res
    R = Rotation.from_rotvec(best.x[:3]).as_matrix()
    cam = WeakPerspectiveCamera(
        R, [0.0, 0.0, DEFAULT_WEAK_DISTANCE_MM], np.exp(best.x[3]), best.x[4], best.x[5], w, h
    )
    return cam, _rms(_weak_residual(best.x, p3, p2))


# --------------------------------------------------------------------------------------------
# Pinhole from landmarks (§2.2.4)
# --------------------------------------------------------------------------------------------


def default_intrinsics(image_size: Any, focal_px: float | None = None) -> np.ndarray:
    """(3, 3) K with f = ``focal_px`` (default 2 x width) and c at the image centre."""
    w, h = _image_size(image_size)
    f = 2.0 * w if focal_px is None else float(focal_px)
    if not (np.isfinite(f) and f > 0):
        raise PoseError(f"focal_px must be positive, got {focal_px!r}")
    return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def pinhole_pose_from_landmarks(
    points_3d: Any, points_2d: Any, image_size: Any, focal_px: float | None = None
) -> tuple[PinholeCamera, float]:
    """Pinhole camera from >= 4 landmark pairs: ``cv2.solvePnP`` (SQPnP) + ``solvePnPRefineLM``.

    Parameters
    ----------
    points_3d : (N, 3) mm, frame H.   points_2d : (N, 2) px.
    image_size : (width, height) px.
    focal_px : f in px (default 2 x width, §2.2.4); principal point at the image centre.
        The subject's head size differs from the standard head; that is absorbed in t_z.

    Returns
    -------
    camera, rms_px.
    """
    p3, p2 = _check_correspondences(points_3d, points_2d, 4)
    w, h = _image_size(image_size)
    K = default_intrinsics((w, h), focal_px)
    ok, rvec, tvec = cv2.solvePnP(p3, p2, K, None, flags=cv2.SOLVEPNP_SQPNP)
    if not ok:
        raise PoseError("cv2.solvePnP (SQPnP) found no pose for these landmarks")
    rvec, tvec = cv2.solvePnPRefineLM(p3, p2, K, None, rvec, tvec)
    R, _ = cv2.Rodrigues(rvec)
    cam = PinholeCamera(K, R, tvec.ravel(), w, h)
    uv, _ = cam.project(p3)
    return cam, _rms(uv - p2)


# --------------------------------------------------------------------------------------------
# Manual pose (§2.3)
# --------------------------------------------------------------------------------------------


def manual_camera(
    image_size: Any,
    yaw: float = 0.0,
    pitch: float = 0.0,
    roll: float = 0.0,
    scale_px_per_mm: float | None = None,
    head_origin_px: Any = None,
    model: str = "weak",
    fx: float | None = None,
    fy: float | None = None,
    cx: float | None = None,
    cy: float | None = None,
    t_mm: Any = None,
    matrix: Any = None,
) -> Camera:
    """Camera from the manual-pose YAML fields of ALGORITHMS §2.3.

    Parameters
    ----------
    image_size : (width, height) px.
    yaw, pitch, roll : degrees, ``R_pose = Rz(roll) @ Rx(pitch) @ Ry(yaw)``; camera
        ``R = R0 @ R_pose``.
    scale_px_per_mm : weak: s. Pinhole without ``t_mm``: the head origin's distance is chosen
        so that fx / t_z equals it. Default: 2.6 px/mm per 1024 px of image width.
    head_origin_px : (u, v) where the frame-H origin projects (default: image centre).
    model : "weak" or "pinhole".
    fx, fy, cx, cy : pinhole intrinsics, px (default fx = fy = 2 x width, c = image centre).
    t_mm : pinhole translation (3,) mm; overrides ``scale_px_per_mm`` / ``head_origin_px``.
    matrix : optional (3, 3) ``R_pose`` (acting on frame H, before R0) replacing the angles.
    """
    w, h = _image_size(image_size)
    if matrix is not None:
        r_pose = np.asarray(matrix, dtype=np.float64)
        if r_pose.shape != (3, 3):
            raise PoseError(f"pose matrix must be 3x3, got shape {r_pose.shape}")
        R = R0 @ r_pose
    else:
        R = camera_rotation(yaw, pitch, roll)
    s = 2.6 * w / 1024.0 if scale_px_per_mm is None else float(scale_px_per_mm)
    if not (np.isfinite(s) and s > 0):
        raise PoseError(f"scale_px_per_mm must be positive, got {scale_px_per_mm!r}")
    if head_origin_px is None:
        u0, v0 = (w - 1) / 2.0, (h - 1) / 2.0
    else:
        u0, v0 = (float(x) for x in head_origin_px)
    if model == "weak":
        return WeakPerspectiveCamera(R, [0.0, 0.0, DEFAULT_WEAK_DISTANCE_MM], s, u0, v0, w, h)
    if model != "pinhole":
        raise PoseError(f"camera model must be 'weak' or 'pinhole', got {model!r}")
    fx = 2.0 * w if fx is None else float(fx)
    fy = fx if fy is None else float(fy)
    cx = (w - 1) / 2.0 if cx is None else float(cx)
    cy = (h - 1) / 2.0 if cy is None else float(cy)
    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    if t_mm is None:
        z = fx / s
        t_mm = z * (np.linalg.inv(K) @ np.array([u0, v0, 1.0]))
    return PinholeCamera(K, R, t_mm, w, h)


# --------------------------------------------------------------------------------------------
# Automatic frontal pose from a face box and eyes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FaceBoxToHead:
    """How an OpenCV Haar face box relates to the head (measured, not from the paper).

    The defaults were measured on scikit-image's astronaut photo with
    ``haarcascade_frontalface_default.xml``: box (177, 67, 93, 93), eyes at (201.5, 100.5)
    and (247.5, 102.5) after histogram equalisation, face skin ~92 px wide at eye level.

    Attributes
    ----------
    width_ratio : box width / projected face width (``head_face_width_mm`` x s); the face
        width is the cheek-to-cheek (bizygomatic / iBUG points 0-16) width at eye level.
    eye_u, eye_v : the eye midpoint sits at ``(x + eye_u * w, y + eye_v * h)`` in the box.
    iod_ratio_range : plausible inter-ocular distance / box width; detected eyes outside it
        are ignored (a Haar eye false positive) and the box alone sets the scale.
    """

    width_ratio: float = 1.0
    eye_u: float = 0.5
    eye_v: float = 0.36
    iod_ratio_range: tuple[float, float] = (0.3, 0.7)


def auto_pose_from_face_box(
    image_size: Any,
    face_box: Any,
    eye_centers_2d: Any,
    head_eye_centers_3d: Any,
    head_face_width_mm: float,
    face_box_to_head: FaceBoxToHead = FaceBoxToHead(),  # noqa: B008 (frozen dataclass)
) -> WeakPerspectiveCamera:
    """Frontal weak-perspective camera (yaw = pitch = 0) from a face detection.

    * With two eyes: roll from the eye line, s = 2D / 3D inter-ocular distance (3D measured
      in the x-y plane), and the 3D eye midpoint is placed on the 2D eye midpoint.
    * Without eyes (or implausible ones, see :class:`FaceBoxToHead`): roll = 0,
      s = box width / (width_ratio x ``head_face_width_mm``), and the eye midpoint is placed at
      ``(x + eye_u * w, y + eye_v * h)``.

    Parameters
    ----------
    image_size : (width, height) px.
    face_box : (x, y, w, h) px (top-left corner and size, OpenCV convention).
    eye_centers_2d : (2, 2) px or None; either order (sorted by u: the subject's right eye
        appears at smaller u in a frontal photo).
    head_eye_centers_3d : (2, 3) mm, frame H; either order (sorted by x: right eye has x < 0).
    head_face_width_mm : the standard head's face width, mm.

    Returns
    -------
    WeakPerspectiveCamera with ``R = R0 @ Rz(roll)``, ``t = (0, 0, DEFAULT_WEAK_DISTANCE_MM)``.
    """
    w_img, h_img = _image_size(image_size)
    box = np.asarray(face_box, dtype=np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise PoseError(f"face_box must be (x, y, w, h) with w, h > 0, got {face_box!r}")
    e3 = np.asarray(head_eye_centers_3d, dtype=np.float64)
    if e3.shape != (2, 3) or not np.all(np.isfinite(e3)):
        raise PoseError(f"head_eye_centers_3d must be (2, 3) mm, got shape {e3.shape}")
    e3 = e3[np.argsort(e3[:, 0])]
    if not (np.isfinite(head_face_width_mm) and head_face_width_mm > 0):
        raise PoseError(f"head_face_width_mm must be positive, got {head_face_width_mm!r}")
    cfg = face_box_to_head
    mid3 = e3.mean(axis=0)
    d3 = e3[1, :2] - e3[0, :2]

    eyes = None
    if eye_centers_2d is not None:
        e2 = np.asarray(eye_centers_2d, dtype=np.float64)
        if e2.shape != (2, 2) or not np.all(np.isfinite(e2)):
            raise PoseError(f"eye_centers_2d must be (2, 2) px, got shape {e2.shape}")
        e2 = e2[np.argsort(e2[:, 0])]
        iod = np.linalg.norm(e2[1] - e2[0])
        lo, hi = cfg.iod_ratio_range
        if lo <= iod / box[2] <= hi:
            eyes = e2

    if eyes is not None:
        d2 = eyes[1] - eyes[0]
        # Image eye vector is s * (cos r, -sin r) rotated from the 3D one (v points down).
        roll = np.degrees(np.arctan2(-d2[1], d2[0]) - np.arctan2(d3[1], d3[0]))
        s = np.linalg.norm(d2) / np.linalg.norm(d3)
        target = eyes.mean(axis=0)
    else:
        roll = 0.0
        s = box[2] / (cfg.width_ratio * head_face_width_mm)
        target = np.array([box[0] + cfg.eye_u * box[2], box[1] + cfg.eye_v * box[3]])
    R = camera_rotation(0.0, 0.0, float(roll))
    tu, tv = target - s * (R @ mid3)[:2]
    return WeakPerspectiveCamera(
        R, [0.0, 0.0, DEFAULT_WEAK_DISTANCE_MM], s, tu, tv, w_img, h_img
    )


# --------------------------------------------------------------------------------------------
# Haar face and eye detection
# --------------------------------------------------------------------------------------------


def _cascade_dir() -> Path:
    """Folder of OpenCV's bundled Haar cascades (``cv2.data.haarcascades``; present in
    opencv-contrib-python-headless 5.1, with a fallback to the package's ``data`` folder)."""
    data = getattr(cv2, "data", None)
    if data is not None and getattr(data, "haarcascades", None):
        return Path(data.haarcascades)
    return Path(cv2.__file__).resolve().parent / "data"


_CASCADES: dict[str, cv2.CascadeClassifier] = {}
#: The Haar cascades :func:`detect_face_and_eyes` loads.
CASCADE_FILES = ("haarcascade_frontalface_default.xml", "haarcascade_eye.xml")


def haar_cascade_files() -> list[Path]:
    """The OpenCV Haar cascade XML files :func:`detect_face_and_eyes` reads (for cache keys)."""
    return [_cascade_dir() / name for name in CASCADE_FILES]


def photo_gray(image_rgb: Any) -> np.ndarray:
    """The one grey conversion of a photo for the face detectors (Haar and dlib).

    Parameters
    ----------
    image_rgb : (H, W, 3) uint8 sRGB-encoded (e.g. ``image_io.to_display_rgb``).

    Returns
    -------
    (H, W) uint8, ITU-R BT.601 luma ``0.299 R + 0.587 G + 0.114 B`` (``cv2.COLOR_RGB2GRAY``).
    """
    rgb = np.asarray(image_rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise PoseError(f"photo must be (H, W, 3) uint8 RGB, got {rgb.shape} {rgb.dtype}")
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def _cascade(name: str) -> cv2.CascadeClassifier:
    if name not in _CASCADES:
        path = _cascade_dir() / name
        clf = cv2.CascadeClassifier(str(path))
        if clf.empty():
            raise RuntimeError(f"{path}: OpenCV Haar cascade missing or unreadable")
        _CASCADES[name] = clf
    return _CASCADES[name]


def _detect(clf, image, scale, neighbours, min_size):
    boxes, _, weights = clf.detectMultiScale3(
        image,
        scaleFactor=scale,
        minNeighbors=neighbours,
        minSize=(int(min_size), int(min_size)),
        outputRejectLevels=True,
    )
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return boxes, np.asarray(weights, dtype=np.float64).reshape(-1)


def detect_face_and_eyes(gray: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Largest frontal face and its two eyes with OpenCV's bundled Haar cascades.

    The image is histogram-equalised; faces come from ``haarcascade_frontalface_default``,
    eyes from ``haarcascade_eye`` inside the upper 60 % of the face box. The best-scoring
    detection in each half of the box (by cascade level weight) is kept, so both eyes are on
    opposite sides of the face centre line.

    Parameters
    ----------
    gray : (H, W) uint8.

    Returns
    -------
    face_box : (4,) float64 (x, y, w, h) px, or None.
    eye_centers : (2, 2) float64 px ordered [subject's right eye (smaller u), subject's left
        eye], the same order as iBUG landmarks 36-41 / 42-47, or None if both were not found.
    """
    g = np.asarray(gray)
    if g.ndim != 2 or g.dtype != np.uint8:
        raise ValueError(f"gray must be a (H, W) uint8 image, got {g.shape} {g.dtype}")
    g = cv2.equalizeHist(g)
    faces, fw = _detect(
        _cascade("haarcascade_frontalface_default.xml"), g, 1.1, 5, max(24, min(g.shape) // 12)
    )
    if len(faces) == 0:
        return None, None
    face = faces[np.argmax(faces[:, 2] * faces[:, 3])]
    x, y, w, h = (int(round(c)) for c in face)
    roi = g[y : y + int(0.6 * h), x : x + w]
    eyes, ew = _detect(_cascade("haarcascade_eye.xml"), roi, 1.05, 3, max(8, w // 10))
    if len(eyes) == 0:
        return face, None
    centers = eyes[:, :2] + (eyes[:, 2:] - 1.0) / 2.0 + [x, y]  # pixel-box centres
    # Reject eye boxes far too large or too small for this face.
    ok = (eyes[:, 2] >= 0.1 * w) & (eyes[:, 2] <= 0.45 * w)
    mid_u = x + (w - 1) / 2.0
    best = []
    for side in (centers[:, 0] < mid_u, centers[:, 0] >= mid_u):
        cand = np.flatnonzero(side & ok)
        if cand.size == 0:
            return face, None
        best.append(cand[np.argmax(ew[cand])])
    return face, centers[best]
