"""Camera models mapping frame H (mm) to the photo (px), plus visibility helpers.

Frames (ALGORITHMS §0.1):

* **H** — head frame, mm: +y up, +z out of the face, +x toward the subject's left.
* **C** — camera frame, OpenCV convention: x right, y down, z forward (into the scene), mm.
* **I** — image, px: u right, v down, pixel centres at integer coordinates.

Both models compute ``X_c = R @ X + t``. A frontal camera has ``R0 = diag(1, -1, -1)`` and a
posed one ``R = R0 @ R_pose`` with ``R_pose = Rz(roll) @ Rx(pitch) @ Ry(yaw)`` acting on
frame-H coordinates (+yaw turns the nose toward the subject's left, +pitch nods the chin down,
+roll turns about +z).

* :class:`WeakPerspectiveCamera` — ``u = s * X_c.x + tu``, ``v = s * X_c.y + tv``;
  depth = ``X_c.z``.
* :class:`PinholeCamera` — ``(u, v, 1) ~ K @ X_c``; depth = ``X_c.z``.

Everything downstream uses only :meth:`Camera.project` and :meth:`Camera.unproject`.

A camera also records the head it was posed on (:attr:`Camera.head`, a
:class:`~hairgraph.hair.head_id.HeadId`): frame H is that head's frame, so a database built on
another head cannot be projected through it. A camera that says nothing (built in code, or a
camera file of format version 1) is on hairgraph's built-in standard head.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections import defaultdict
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from ..errors import DataError
from .head_id import STANDARD_HEAD, HeadId

#: Frontal camera rotation: a 180 degree turn about x (frame H y-up/z-out -> OpenCV y-down/z-in).
R0 = np.diag([1.0, -1.0, -1.0])
R0.setflags(write=False)

#: Depth (mm) of the frame-H origin for weak-perspective cameras built without a known distance.
DEFAULT_WEAK_DISTANCE_MM = 1000.0

#: Version of the :meth:`Camera.to_dict` description (2 added ``head``).
CAMERA_FORMAT = 2

POSE_ORDER = "R_cam = R0 @ Rz(roll) @ Rx(pitch) @ Ry(yaw), R0 = diag(1, -1, -1)"

# USD measures focal length and apertures in tenths of a scene unit (GfCamera::APERTURE_UNIT).
_USD_LENS_UNIT = 0.1
# Converts OpenCV camera axes (y down, looking down +z) to USD camera axes (y up, looking down -z).
_CV_TO_USD = np.diag([1.0, -1.0, -1.0])


class CameraError(DataError):
    """A camera description is invalid (one-line message naming the source and field)."""


# --------------------------------------------------------------------------------------------
# Rotations
# --------------------------------------------------------------------------------------------


def pose_matrix(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Head rotation acting on frame-H coordinates, ``Rz(roll) @ Rx(pitch) @ Ry(yaw)``.

    Parameters
    ----------
    yaw_deg : about +y; + turns the nose toward the subject's left (+x).
    pitch_deg : about +x; + nods the head down (the nose moves toward -y).
    roll_deg : about +z.

    Returns
    -------
    (3, 3) float64 rotation.
    """
    # Extrinsic y, then x, then z: the matrix Rz(roll) @ Rx(pitch) @ Ry(yaw).
    return Rotation.from_euler("yxz", [yaw_deg, pitch_deg, roll_deg], degrees=True).as_matrix()


def camera_rotation(yaw_deg: float, pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Frame H -> camera rotation ``R0 @ pose_matrix(yaw, pitch, roll)``, (3, 3) float64."""
    return R0 @ pose_matrix(yaw_deg, pitch_deg, roll_deg)


def euler_from_pose(r_pose: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`pose_matrix`: ``(yaw, pitch, roll)`` in degrees.

    Pitch is in [-90, 90]; at pitch = +-90 (gimbal lock) yaw is set to 0 and the whole
    rotation about the vertical goes into roll.
    """
    m = np.asarray(r_pose, dtype=np.float64)
    pitch = np.arcsin(np.clip(m[2, 1], -1.0, 1.0))
    if np.hypot(m[2, 0], m[2, 2]) < 1e-9:
        yaw = 0.0
        roll = np.arctan2(m[1, 0], m[0, 0])
    else:
        yaw = np.arctan2(-m[2, 0], m[2, 2])
        roll = np.arctan2(-m[0, 1], m[1, 1])
    return float(np.degrees(yaw)), float(np.degrees(pitch)), float(np.degrees(roll))


def euler_from_rotation(r_cam: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`camera_rotation`: ``(yaw, pitch, roll)`` in degrees of a camera ``R``.

    ``R_pose = R0 @ R`` (R0 is its own inverse), then :func:`euler_from_pose`.
    """
    return euler_from_pose(R0 @ np.asarray(r_cam, dtype=np.float64))


def _check_rotation(r: Any, source: str, field: str) -> np.ndarray:
    try:
        m = np.array(r, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CameraError(f"{source}: field '{field}' is not a numeric 3x3 matrix") from exc
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise CameraError(f"{source}: field '{field}' must be a finite 3x3 matrix")
    if not np.allclose(m @ m.T, np.eye(3), atol=1e-5) or np.linalg.det(m) < 0:
        raise CameraError(f"{source}: field '{field}' must be a rotation (orthonormal, det=+1)")
    return m


def _as_float(x: Any, dtype_like: np.ndarray | None = None) -> np.ndarray:
    a = np.asarray(x)
    if a.dtype == np.float32 or (dtype_like is not None and dtype_like.dtype == np.float32):
        return a.astype(np.float32, copy=False)
    return a.astype(np.float64, copy=False)


# --------------------------------------------------------------------------------------------
# Camera models
# --------------------------------------------------------------------------------------------


class Camera(ABC):
    """Common interface of the weak-perspective and pinhole cameras.

    Attributes
    ----------
    R : (3, 3) float64, frame H -> camera rotation.
    t : (3,) float64, mm, camera-frame position of the frame-H origin.
    width, height : image size in px.
    head : the head the camera was posed on (frame H is its frame); the built-in standard
        head unless :meth:`with_head` says otherwise.
    """

    model: str = ""
    head: HeadId = STANDARD_HEAD

    def __init__(self, R: Any, t: Any, width: int, height: int, *, source: str = "camera"):
        self.R = _check_rotation(R, source, "R")
        tt = np.array(t, dtype=np.float64).reshape(-1)
        if tt.shape != (3,) or not np.all(np.isfinite(tt)):
            raise CameraError(f"{source}: field 't' must be 3 finite numbers (mm)")
        self.t = tt
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise CameraError(f"{source}: field 'image_size' must be two positive integers")
        self.width, self.height = int(width), int(height)
        self.R.setflags(write=False)
        self.t.setflags(write=False)

    # -- geometry ---------------------------------------------------------------------------

    @property
    def image_size(self) -> tuple[int, int]:
        """``(width, height)`` in px."""
        return self.width, self.height

    def to_camera(self, X: Any) -> np.ndarray:
        """Frame H -> camera frame: ``X (..., 3)`` mm -> ``X_c (..., 3)`` mm (float32 stays)."""
        X = _as_float(X)
        return X @ self.R.T.astype(X.dtype) + self.t.astype(X.dtype)

    def from_camera(self, Xc: Any) -> np.ndarray:
        """Camera frame -> frame H: ``X_c (..., 3)`` mm -> ``X (..., 3)`` mm."""
        Xc = _as_float(Xc)
        return (Xc - self.t.astype(Xc.dtype)) @ self.R.astype(Xc.dtype)

    @abstractmethod
    def project(self, X: Any) -> tuple[np.ndarray, np.ndarray]:
        """Project frame-H points.

        Parameters
        ----------
        X : (..., 3) float, mm, frame H.

        Returns
        -------
        uv : (..., 2) px (NaN for a pinhole point at depth <= 0).
        depth : (...,) mm, camera-frame z (larger = farther).
        """

    @abstractmethod
    def unproject(self, uv: Any, depth: Any) -> np.ndarray:
        """Back-project pixels at known camera depth.

        Parameters
        ----------
        uv : (..., 2) px.
        depth : (...,) mm, camera-frame z (broadcast against ``uv[..., 0]``).

        Returns
        -------
        X : (..., 3) mm, frame H.
        """

    @property
    @abstractmethod
    def K(self) -> np.ndarray:
        """(3, 3) intrinsic matrix: ``[u, v, 1] ~ K @ X_c`` (pinhole) or
        ``[u, v, 1] = K @ [X_c.x, X_c.y, 1]`` (weak perspective / orthographic)."""

    @abstractmethod
    def px_per_mm(self, depth: Any) -> np.ndarray:
        """Local image scale (px per mm) of a small fronto-parallel length at ``depth`` mm."""

    @property
    def center(self) -> np.ndarray:
        """(3,) mm, frame H: the camera-frame origin (the pinhole; for weak perspective, the
        point at depth 0 on the optical axis through the frame-H origin)."""
        return -self.R.T @ self.t

    @property
    def optical_axis(self) -> np.ndarray:
        """(3,) unit vector in frame H along which the camera looks (camera +z)."""
        return self.R[2].copy()

    @property
    @abstractmethod
    def view_direction(self) -> np.ndarray:
        """(3,) unit vector in frame H from the head (frame-H origin) toward the camera."""

    @abstractmethod
    def view_direction_at(self, X: Any) -> np.ndarray:
        """(..., 3) unit vectors in frame H from each point ``X (..., 3)`` toward the camera."""

    @property
    def yaw_pitch_roll(self) -> tuple[float, float, float]:
        """Head pose angles in degrees (see :func:`euler_from_rotation`)."""
        return euler_from_rotation(self.R)

    # -- identity and serialisation -------------------------------------------------------

    def with_head(self, head: HeadId) -> Camera:
        """This camera, posed on ``head`` (a copy; cameras are not changed in place)."""
        out = copy.copy(self)
        out.head = head
        return out

    def _common_dict(self) -> dict[str, Any]:
        yaw, pitch, roll = self.yaw_pitch_roll
        return {
            "format": "hairgraph.camera",
            "version": CAMERA_FORMAT,
            "head": self.head.to_dict(),
            "model": self.model,
            "image_size": [self.width, self.height],
            "K": self.K.tolist(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "pose_deg": {"yaw": yaw, "pitch": pitch, "roll": roll, "order": POSE_ORDER},
        }

    @abstractmethod
    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable description; :func:`camera_from_dict` is its inverse."""

    # -- USD --------------------------------------------------------------------------------

    def _usd_transform(self, offset_c: np.ndarray, units: float) -> tuple[list, list]:
        """Camera-to-world 4x4 for a USD camera whose local origin is ``offset_c`` (camera
        frame, mm). Returned in column-vector form and USD's row-vector form (transpose)."""
        m = np.eye(4)
        m[:3, :3] = self.R.T @ _CV_TO_USD
        m[:3, 3] = (self.R.T @ (offset_c - self.t)) * units
        return m.tolist(), m.T.tolist()

    @abstractmethod
    def usd_camera_params(
        self,
        near_mm: float = 10.0,
        far_mm: float = 100_000.0,
        meters_per_unit: float = 0.001,
        sensor_width_mm: float = 36.0,
    ) -> dict[str, Any]:
        """Numbers for authoring a ``UsdGeom.Camera`` that sees what this camera sees.

        Returns a dict with ``projection`` ("perspective" | "orthographic"), ``focal_length``,
        ``horizontal_aperture``, ``vertical_aperture``, ``horizontal_aperture_offset``,
        ``vertical_aperture_offset`` (all in USD's tenths of a scene unit), ``clipping_range``
        (scene units), ``camera_to_world`` (4x4 nested list, column-vector convention,
        ``X_world = M @ [x, y, z, 1]``, world = frame H in scene units; the camera looks down
        its local -Z with +Y up) and ``camera_to_world_usd`` (its transpose: the row-vector
        value for ``Gf.Matrix4d`` / ``xformOp:transform``). ``meters_per_unit`` is the stage's
        (0.001 = mm). The image spans u in [-0.5, W - 0.5] (pixel centres at integers).
        """


class WeakPerspectiveCamera(Camera):
    """Weak perspective: ``u = s * X_c.x + tu``, ``v = s * X_c.y + tv``, depth ``X_c.z``.

    Parameters
    ----------
    R : (3, 3) frame H -> camera rotation.
    t : (3,) mm; only ``t[2]`` (depth of the frame-H origin) matters for ordering, and
        ``t[:2]`` shifts the image like ``(tu, tv) / s`` does.
    scale : s, px per mm (> 0).
    tu, tv : px.
    width, height : image size, px.
    """

    model = "weak"

    def __init__(self, R, t, scale, tu, tv, width, height, *, source="camera"):
        super().__init__(R, t, width, height, source=source)
        if not (np.isfinite(scale) and scale > 0):
            raise CameraError(f"{source}: field 'scale_px_per_mm' must be a positive number")
        if not (np.isfinite(tu) and np.isfinite(tv)):
            raise CameraError(f"{source}: fields 'tu'/'tv' must be finite numbers (px)")
        self.scale, self.tu, self.tv = float(scale), float(tu), float(tv)

    def project(self, X):
        Xc = self.to_camera(X)
        off = np.array([self.tu, self.tv], dtype=Xc.dtype)
        return Xc[..., :2] * Xc.dtype.type(self.scale) + off, Xc[..., 2]

    def unproject(self, uv, depth):
        uv = _as_float(uv)
        depth = np.broadcast_to(_as_float(depth, uv), uv.shape[:-1])
        off = np.array([self.tu, self.tv], dtype=uv.dtype)
        xy = (uv - off) / uv.dtype.type(self.scale)
        Xc = np.concatenate([xy, depth[..., None].astype(uv.dtype)], axis=-1)
        return self.from_camera(Xc)

    @property
    def K(self):
        return np.array([[self.scale, 0.0, self.tu], [0.0, self.scale, self.tv], [0.0, 0.0, 1.0]])

    def px_per_mm(self, depth):
        return np.full(np.shape(depth), self.scale)

    @property
    def view_direction(self):
        return -self.R[2].copy()

    def view_direction_at(self, X):
        X = np.asarray(X)
        return np.broadcast_to(-self.R[2], X.shape).copy()

    def to_dict(self):
        d = self._common_dict()
        d.update(scale_px_per_mm=self.scale, tu=self.tu, tv=self.tv)
        return d

    def usd_camera_params(
        self, near_mm=10.0, far_mm=100_000.0, meters_per_unit=0.001, sensor_width_mm=36.0
    ):
        units = 0.001 / meters_per_unit  # scene units per mm
        # Put the USD camera's axis through the image centre so no aperture offset is needed.
        cu, cv = self.width / 2.0 - 0.5, self.height / 2.0 - 0.5
        offset_c = np.array([(cu - self.tu) / self.scale, (cv - self.tv) / self.scale, 0.0])
        m, m_usd = self._usd_transform(offset_c, units)
        h_ap = self.width / self.scale * units / _USD_LENS_UNIT
        return {
            "projection": "orthographic",
            "focal_length": sensor_width_mm * units / _USD_LENS_UNIT,
            "horizontal_aperture": h_ap,
            "vertical_aperture": self.height / self.scale * units / _USD_LENS_UNIT,
            "horizontal_aperture_offset": 0.0,
            "vertical_aperture_offset": 0.0,
            "clipping_range": [near_mm * units, far_mm * units],
            "camera_to_world": m,
            "camera_to_world_usd": m_usd,
        }


class PinholeCamera(Camera):
    """Pinhole: ``(u, v, 1) ~ K @ (R @ X + t)``; depth = camera-frame z.

    Parameters
    ----------
    K : (3, 3) intrinsics ``[[fx, skew, cx], [0, fy, cy], [0, 0, 1]]``, px.
    R, t : frame H -> camera, t in mm.
    width, height : image size, px.
    """

    model = "pinhole"

    def __init__(self, K, R, t, width, height, *, source="camera"):
        super().__init__(R, t, width, height, source=source)
        try:
            k = np.array(K, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CameraError(f"{source}: field 'K' is not a numeric 3x3 matrix") from exc
        if k.shape != (3, 3) or not np.all(np.isfinite(k)):
            raise CameraError(f"{source}: field 'K' must be a finite 3x3 matrix")
        if not (k[0, 0] > 0 and k[1, 1] > 0 and np.allclose(k[2], [0, 0, 1]) and k[1, 0] == 0):
            raise CameraError(
                f"{source}: field 'K' must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0"
            )
        self._K = k
        self._K.setflags(write=False)
        self._Kinv = np.linalg.inv(k)

    @property
    def K(self):
        return self._K.copy()

    def project(self, X):
        Xc = self.to_camera(X)
        z = Xc[..., 2]
        k = self._K.astype(Xc.dtype)
        with np.errstate(divide="ignore", invalid="ignore"):
            xn = Xc[..., 0] / z
            yn = Xc[..., 1] / z
        u = k[0, 0] * xn + k[0, 1] * yn + k[0, 2]
        v = k[1, 1] * yn + k[1, 2]
        uv = np.stack([u, v], axis=-1)
        uv[z <= 0] = np.nan
        return uv, z

    def unproject(self, uv, depth):
        uv = _as_float(uv)
        depth = np.broadcast_to(_as_float(depth, uv), uv.shape[:-1]).astype(uv.dtype)
        ki = self._Kinv.astype(uv.dtype)
        ray = uv @ ki[:2, :2].T + ki[:2, 2]  # (x/z, y/z) in the camera frame
        Xc = np.concatenate([ray * depth[..., None], depth[..., None]], axis=-1)
        return self.from_camera(Xc)

    def px_per_mm(self, depth):
        f = 0.5 * (self._K[0, 0] + self._K[1, 1])
        return f / np.asarray(depth, dtype=np.float64)

    @property
    def view_direction(self):
        c = self.center
        n = np.linalg.norm(c)
        return c / n if n > 1e-9 else -self.R[2].copy()

    def view_direction_at(self, X):
        d = self.center - np.asarray(X, dtype=np.float64)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def to_dict(self):
        return self._common_dict()

    def usd_camera_params(
        self, near_mm=10.0, far_mm=100_000.0, meters_per_unit=0.001, sensor_width_mm=36.0
    ):
        units = 0.001 / meters_per_unit
        k = self._K
        # Pixel pitch on a virtual sensor sensor_width_mm wide, in USD lens units.
        pitch = sensor_width_mm * units / _USD_LENS_UNIT / self.width
        h_ap = self.width * pitch
        v_ap = self.height * pitch * k[0, 0] / k[1, 1]  # USD has no pixel aspect: stretch vAp
        m, m_usd = self._usd_transform(np.zeros(3), units)
        return {
            "projection": "perspective",
            "focal_length": k[0, 0] * pitch,
            "horizontal_aperture": h_ap,
            "vertical_aperture": v_ap,
            # Aperture offsets move the film window; the image spans [-0.5, W - 0.5].
            "horizontal_aperture_offset": (self.width / 2.0 - 0.5 - k[0, 2]) * h_ap / self.width,
            "vertical_aperture_offset": (k[1, 2] + 0.5 - self.height / 2.0) * v_ap / self.height,
            "clipping_range": [near_mm * units, far_mm * units],
            "camera_to_world": m,
            "camera_to_world_usd": m_usd,
        }


def _field(d: dict, key: str, source: str) -> Any:
    if key not in d:
        raise CameraError(f"{source}: missing field '{key}'")
    return d[key]


def camera_from_dict(d: dict[str, Any], source: str = "camera.json") -> Camera:
    """Rebuild a camera from :meth:`Camera.to_dict` output.

    A description without ``head`` (format version 1, written before cameras recorded their
    head) is a camera posed on the built-in standard head, the only head there was.

    Raises
    ------
    CameraError
        One line naming ``source`` and the bad field.
    """
    if not isinstance(d, dict):
        raise CameraError(f"{source}: camera description must be a JSON object")
    version = d.get("version", 1)
    if not (isinstance(version, int) and 1 <= version <= CAMERA_FORMAT):
        raise CameraError(f"{source}: field 'version' is {version!r}; this hairgraph reads "
                          f"camera descriptions of versions 1 to {CAMERA_FORMAT}")
    head = STANDARD_HEAD
    if "head" in d:
        try:
            head = HeadId.from_dict(d["head"], source)
        except DataError as exc:
            raise CameraError(exc.message) from None
    return _camera_model(d, source).with_head(head)


def _camera_model(d: dict[str, Any], source: str) -> Camera:
    """The weak or pinhole camera of a description (without its head)."""
    model = _field(d, "model", source)
    size = _field(d, "image_size", source)
    if not (isinstance(size, list | tuple) and len(size) == 2):
        raise CameraError(f"{source}: field 'image_size' must be [width, height]")
    try:
        w, h = float(size[0]), float(size[1])
    except (TypeError, ValueError) as exc:
        raise CameraError(f"{source}: field 'image_size' must be two positive integers") from exc
    R, t = _field(d, "R", source), _field(d, "t", source)
    try:
        if model == "weak":
            args = [float(_field(d, k, source)) for k in ("scale_px_per_mm", "tu", "tv")]
            return WeakPerspectiveCamera(R, t, *args, w, h, source=source)
        if model == "pinhole":
            return PinholeCamera(_field(d, "K", source), R, t, w, h, source=source)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, CameraError):
            raise
        raise CameraError(f"{source}: a numeric camera field is malformed ({exc})") from exc
    raise CameraError(f"{source}: field 'model' must be 'weak' or 'pinhole', got {model!r}")


# --------------------------------------------------------------------------------------------
# Visibility helpers (ALGORITHMS §2.4)
# --------------------------------------------------------------------------------------------


def _check_mesh(vertices: Any, faces: Any) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"vertices must be (V, 3), got shape {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or not np.issubdtype(f.dtype, np.integer):
        raise ValueError(f"faces must be (F, 3) integer triangles, got {f.shape} {f.dtype}")
    if f.size and (f.min() < 0 or f.max() >= len(v)):
        raise ValueError("faces index vertices out of range")
    return v, f.astype(np.int64)


def _size_bins(n: np.ndarray) -> np.ndarray:
    """Round bounding-box sizes up to a geometric ladder (1, 2, 3, 4, 5, 6, 8, 10, 12, 15...)."""
    ladder = np.unique(np.ceil(1.25 ** np.arange(64)).astype(np.int64))
    return ladder[np.searchsorted(ladder, n)]


def head_depth_buffer(
    camera: Camera, vertices: Any, faces: Any, max_candidates: int = 2_000_000
) -> np.ndarray:
    """Rasterise a triangle mesh and keep the nearest depth per pixel.

    Vectorised scan conversion: triangles are grouped by (rounded-up) bounding-box size; each
    group tests a (triangles, by, bx) pixel grid at once with barycentric coordinates at the
    pixel centres and scatter-mins the depths. Depth is affine in (u, v) under weak
    perspective; under pinhole 1/depth is (perspective-correct). No back-face culling, so the
    mesh winding does not matter.

    Parameters
    ----------
    camera : the photo camera.
    vertices : (V, 3) mm, frame H.
    faces : (F, 3) int triangles.
    max_candidates : pixel tests per batch (bounds memory, ~30 B each).

    Returns
    -------
    (height, width) float32, mm; ``inf`` where no triangle covers the pixel centre.
    """
    v, f = _check_mesh(vertices, faces)
    W, H = camera.width, camera.height
    zbuf = np.full(H * W, np.inf, dtype=np.float32)
    if len(f) == 0:
        return zbuf.reshape(H, W)
    uv, z = camera.project(v)
    p, tz = uv[f], z[f]  # (F, 3, 2), (F, 3)
    perspective = camera.model == "pinhole"
    with np.errstate(invalid="ignore", divide="ignore"):
        ok = np.all(np.isfinite(p), axis=(1, 2)) & np.all(np.isfinite(tz), axis=1)
        if perspective:
            ok &= np.all(tz > 1e-6, axis=1)
        a, b, c = p[:, 0], p[:, 1], p[:, 2]
        area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
        ok &= np.abs(area) > 1e-12
        lo = np.ceil(p.min(axis=1))  # (F, 2) first pixel centre inside the bbox
        hi = np.floor(p.max(axis=1))
        ok &= np.all(hi >= 0, axis=1) & (lo[:, 0] <= W - 1) & (lo[:, 1] <= H - 1)
    keep = np.flatnonzero(ok)
    lo = np.clip(lo[keep], 0, [W - 1, H - 1]).astype(np.int64)
    hi = np.clip(hi[keep], 0, [W - 1, H - 1]).astype(np.int64)
    size = hi - lo + 1
    good = np.all(size >= 1, axis=1)
    keep, lo, size = keep[good], lo[good], size[good]
    if keep.size == 0:
        return zbuf.reshape(H, W)
    p, area, zt = p[keep], area[keep], tz[keep]
    if perspective:
        zt = 1.0 / zt
    # Barycentric weight of vertex i as an affine function of the pixel offset (dx, dy) from
    # the bbox origin: lam_i = L_i + A_i dx + B_i dy (relative offsets keep float32 exact).
    org = lo.astype(np.float64)
    A = np.empty((keep.size, 3))
    B = np.empty((keep.size, 3))
    L = np.empty((keep.size, 3))
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        A[:, i] = (p[:, j, 1] - p[:, k, 1]) / area
        B[:, i] = (p[:, k, 0] - p[:, j, 0]) / area
        pj, pk = p[:, j] - org, p[:, k] - org
        L[:, i] = (pj[:, 0] * pk[:, 1] - pk[:, 0] * pj[:, 1]) / area
    zc = np.stack([np.sum(L * zt, 1), np.sum(A * zt, 1), np.sum(B * zt, 1)], axis=1)
    coef = np.concatenate([L[:, :2], A[:, :2], B[:, :2], zc], axis=1).astype(np.float32)
    base = lo[:, 1] * W + lo[:, 0]
    bins = _size_bins(size)  # (n, 2) padded (bx, by)
    key = bins[:, 1] * 4096 + bins[:, 0]
    order = np.argsort(key, kind="stable")
    starts = np.flatnonzero(np.r_[True, key[order][1:] != key[order][:-1]])
    for g0, g1 in zip(starts, np.r_[starts[1:], order.size], strict=True):
        bx, by = bins[order[g0]]
        step = max(1, max_candidates // int(bx * by))
        for c0 in range(g0, g1, step):
            idx = order[c0 : min(g1, c0 + step)]
            _raster_group(zbuf, W, coef[idx], base[idx], size[idx], int(bx), int(by), perspective)
    return zbuf.reshape(H, W)


def _raster_group(zbuf, W, coef, base, size, bx, by, perspective):
    """Scatter-min the depths of triangles whose bboxes fit in (by, bx) pixels."""
    dx = np.arange(bx, dtype=np.float32)[None, None, :]
    dy = np.arange(by, dtype=np.float32)[None, :, None]
    c = coef[:, :, None, None]
    l0 = c[:, 0] + c[:, 2] * dx + c[:, 4] * dy
    l1 = c[:, 1] + c[:, 3] * dx + c[:, 5] * dy
    tol = np.float32(-1e-6)
    inside = (l0 >= tol) & (l1 >= tol) & (l0 + l1 <= 1 - tol)
    inside &= (dx < size[:, 0, None, None]) & (dy < size[:, 1, None, None])
    depth = (c[:, 6] + c[:, 7] * dx + c[:, 8] * dy)[inside]
    if perspective:
        depth = 1.0 / depth
    pix = (base[:, None, None] + dy.astype(np.int64) * W + dx.astype(np.int64))[inside]
    np.minimum.at(zbuf, pix, depth)


def visible_points(camera: Camera, points: Any, zbuf: np.ndarray, eps: float = 2.0) -> np.ndarray:
    """Depth-test points against a depth buffer (ALGORITHMS §2.4).

    A point is visible iff it projects inside the image and
    ``depth <= zbuf[round(v), round(u)] + eps``. Points outside the image are not visible.

    Parameters
    ----------
    points : (..., 3) mm, frame H.
    zbuf : (height, width) mm, from :func:`head_depth_buffer`.
    eps : mm tolerance (points on the surface itself count as visible).

    Returns
    -------
    (...,) bool.
    """
    if zbuf.shape != (camera.height, camera.width):
        want = (camera.height, camera.width)
        raise ValueError(f"zbuf shape {zbuf.shape} != the camera's (height, width) {want}")
    uv, depth = camera.project(points)
    with np.errstate(invalid="ignore"):
        iu = np.rint(uv[..., 0])
        iv = np.rint(uv[..., 1])
        inside = (iu >= 0) & (iu < camera.width) & (iv >= 0) & (iv < camera.height)
    iu = np.where(inside, iu, 0).astype(np.int64)
    iv = np.where(inside, iv, 0).astype(np.int64)
    return inside & (depth <= zbuf[iv, iu] + eps)


def _chain_edges(edges: np.ndarray) -> list[np.ndarray]:
    """Join undirected edges (E, 2) into vertex-index chains (open ones first, then loops)."""
    adj: dict[int, list[int]] = defaultdict(list)
    for a, b in edges.tolist():
        adj[a].append(b)
        adj[b].append(a)
    used: set[tuple[int, int]] = set()
    chains: list[np.ndarray] = []

    def walk(start: int) -> list[int]:
        chain, cur = [start], start
        while True:
            nxt = next((n for n in adj[cur] if (min(cur, n), max(cur, n)) not in used), None)
            if nxt is None:
                return chain
            used.add((min(cur, nxt), max(cur, nxt)))
            chain.append(nxt)
            cur = nxt

    ends = [v for v, n in adj.items() if len(n) != 2]
    for v in ends + list(adj):
        while any((min(v, n), max(v, n)) not in used for n in adj[v]):
            chains.append(np.array(walk(v)))
    return chains


def project_mesh_outline(
    camera: Camera,
    vertices: Any,
    faces: Any,
    zbuf: np.ndarray | None = None,
    eps: float = 2.0,
) -> list[np.ndarray]:
    """Projected silhouette of a mesh, for overlays.

    Silhouette edges are edges between a front-facing and a back-facing triangle (by the sign
    of the projected area, so the mesh needs a consistent winding) plus open-boundary edges.
    They include inner contours (nose, ears). With ``zbuf`` given, edges whose midpoint fails
    :func:`visible_points` are dropped.

    Parameters
    ----------
    vertices : (V, 3) mm, frame H.   faces : (F, 3) int.

    Returns
    -------
    list of (k, 2) float64 px polylines (a closed loop repeats its first point at the end).
    """
    v, f = _check_mesh(vertices, faces)
    if len(f) == 0:
        return []
    uv, _ = camera.project(v)
    p = uv[f]
    area = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (
        p[:, 2, 0] - p[:, 0, 0]
    )
    front = area < 0
    e = f[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    e.sort(axis=1)
    face_of = np.repeat(np.arange(len(f)), 3)
    key = e[:, 0] * len(v) + e[:, 1]
    order = np.argsort(key, kind="stable")
    key, face_of, e = key[order], face_of[order], e[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    count = np.diff(np.r_[starts, len(key)])
    second = np.minimum(starts + 1, len(key) - 1)
    sil = (count == 1) | (front[face_of[starts]] != front[face_of[second]])
    edges = e[starts[sil]]
    if zbuf is not None and len(edges):
        mid = 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])
        edges = edges[visible_points(camera, mid, zbuf, eps)]
    return [uv[c] for c in _chain_edges(edges) if len(c) >= 2]
