"""68-point landmarks (optional dlib extra), the pose they give, and the Haar auto pose.

Errors against the detected landmarks are the mean point-to-point distance over the 51 rigid
points (IBUG_RIGID) divided by the photo's face width |p16 - p0| (the normalised mean error,
NME, of face-alignment benchmarks).
"""

import sys

import cv2
import numpy as np
import pytest

from hairgraph.hair import landmarks as lmk
from hairgraph.hair.head import build_standard_head
from hairgraph.hair.pose import (
    IBUG_RIGID,
    PoseError,
    detect_face_and_eyes,
    manual_camera,
)
from hairgraph.hair.pose_overlay import pose_overlay

RIGID = list(IBUG_RIGID)
DLIB_SKIP = "optional extra hairgraph[landmarks] not installed"


@pytest.fixture(scope="module")
def head():
    return build_standard_head()


def nme(uv, detected):
    face_width = np.linalg.norm(detected[16] - detected[0])
    return np.linalg.norm(uv[RIGID] - detected[RIGID], axis=1).mean() / face_width


# --------------------------------------------------------------------------------------------
# Without dlib
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["weak", "pinhole"])
def test_pose_from_landmarks_recovers_a_known_pose(head, model):
    truth = manual_camera((800, 600), yaw=18, pitch=-9, roll=4, scale_px_per_mm=1.7,
                          head_origin_px=(410, 280), model=model)  # fmt: skip
    uv, _ = truth.project(head.landmarks)
    uv = uv.astype(np.float64)
    uv[:17] += np.random.default_rng(0).normal(0, 25, (17, 2))  # the jaw is not used
    cam, rms = lmk.pose_from_landmarks((800, 600), uv, head, model=model)
    assert cam.model == model and rms < 1e-3
    np.testing.assert_allclose(cam.yaw_pitch_roll, (18, -9, 4), atol=1e-3)


def test_pose_from_landmarks_without_mouth_ignores_a_smile(head):
    truth = manual_camera((800, 600), yaw=-12, pitch=6, scale_px_per_mm=1.5)
    uv, _ = truth.project(head.landmarks)
    uv = uv.astype(np.float64)
    mouth = uv[48:68]  # a smile: the lips curve up toward the corners and widen
    du = (mouth[:, 0] - mouth[:, 0].mean()) / np.ptp(mouth[:, 0])
    uv[48:68] += np.c_[8.0 * du, -14.0 * (2 * du) ** 2]
    rigid, _ = lmk.pose_from_landmarks((800, 600), uv, head, points=IBUG_RIGID)
    no_mouth, rms = lmk.pose_from_landmarks((800, 600), uv, head)  # the default: no mouth
    assert rms < 1e-3
    np.testing.assert_allclose(no_mouth.yaw_pitch_roll, (-12, 6, 0), atol=1e-3)
    assert np.abs(np.subtract(rigid.yaw_pitch_roll, (-12, 6, 0))).max() > 0.5


def test_pose_from_landmarks_rejects_bad_input(head):
    with pytest.raises(PoseError, match="68, 2"):
        lmk.pose_from_landmarks((640, 480), np.zeros((51, 2)), head)
    with pytest.raises(PoseError, match="camera model"):
        lmk.pose_from_landmarks((640, 480), np.zeros((68, 2)), head, model="ortho")
    with pytest.raises(PoseError, match="iBUG indices"):
        lmk.pose_from_landmarks((640, 480), np.zeros((68, 2)), head, points=[1, 2, 70, 3])


def test_missing_dlib_raises_landmarks_unavailable(monkeypatch):
    monkeypatch.setitem(sys.modules, "dlib", None)  # makes `import dlib` fail
    monkeypatch.setattr(lmk, "_MODELS", {})
    assert not lmk.landmarks_available()
    with pytest.raises(lmk.LandmarksUnavailable) as err:
        lmk.detect_landmarks(np.zeros((64, 64), np.uint8))
    assert 'pip install "hairgraph[landmarks]"' in str(err.value)
    assert isinstance(err.value, ValueError) and "\n" not in str(err.value)


def test_missing_model_raises_landmarks_unavailable(monkeypatch):
    monkeypatch.setattr(lmk, "_dlib", lambda: object())  # dlib present (or not: no matter)
    monkeypatch.setattr(lmk, "_model_path", lambda: None)
    monkeypatch.setattr(lmk, "_MODELS", {})
    assert not lmk.landmarks_available()
    with pytest.raises(lmk.LandmarksUnavailable, match="face_recognition_models"):
        lmk.detect_landmarks(np.zeros((64, 64), np.uint8))


def test_auto_pose_from_haar_applies_its_constants(head):
    eyes = np.array([[300.0, 200.0], [360.0, 200.0]])
    cam = lmk.auto_pose_from_haar((640, 480), (270, 150, 120, 120), eyes, head)
    e3 = head.eye_centers.astype(np.float64)
    uv, _ = cam.project(e3)
    spread = np.linalg.norm(uv[1] - uv[0]) * lmk.HAAR_EYE_SPREAD
    assert spread == pytest.approx(60.0)  # Haar eyes sit HAAR_EYE_SPREAD wider apart
    np.testing.assert_allclose(uv.mean(axis=0), [330.0, 200.0 + lmk.HAAR_EYE_DROP * 60.0])
    box_only = lmk.auto_pose_from_haar((640, 480), (270, 150, 120, 120), None, head)
    cfg = lmk.HAAR_FACE_BOX_TO_HEAD
    assert box_only.scale == pytest.approx(120.0 / (cfg.width_ratio * head.face_width_mm))


def test_gray_must_be_uint8():
    with pytest.raises(ValueError, match="uint8"):
        lmk.detect_landmarks(np.zeros((64, 64), np.float32))


# --------------------------------------------------------------------------------------------
# With dlib (the optional extra): scikit-image's astronaut
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def astronaut():
    pytest.importorskip("dlib", reason=DLIB_SKIP)
    from skimage import data

    rgb = data.astronaut()
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
    face, eyes = detect_face_and_eyes(gray)
    assert face is not None and eyes is not None
    return {"rgb": rgb, "gray": gray, "size": (rgb.shape[1], rgb.shape[0]), "face": face,
            "eyes": eyes, "landmarks": lmk.detect_landmarks(gray)}  # fmt: skip


def test_astronaut_landmarks_are_on_the_face(astronaut):
    lm = astronaut["landmarks"]
    assert lm.shape == (68, 2) and lm.dtype == np.float64 and np.all(np.isfinite(lm))
    x, y, w, h = astronaut["face"]
    inner = lm[17:]  # brows, nose, eyes, mouth: inside the Haar face box
    assert np.all((inner >= [x, y]) & (inner <= [x + w - 1, y + h - 1]))
    m = 0.25 * w  # the jaw contour reaches a little outside it
    assert np.all((lm >= [x - m, y - m]) & (lm <= [x + w + m, y + h + m]))


def test_astronaut_eye_landmarks_match_haar_eyes(astronaut):
    lm, eyes = astronaut["landmarks"], astronaut["eyes"]
    centroids = np.stack([lm[36:42].mean(axis=0), lm[42:48].mean(axis=0)])
    assert np.all(np.linalg.norm(centroids - eyes, axis=1) < 8.0)  # measured 3.4 and 1.6 px


def test_haar_box_fallback_gives_the_same_landmarks(astronaut, monkeypatch):
    lm = astronaut["landmarks"]
    lmk._load()

    class NoFaces:
        def run(self, *args):
            return [], [], []

    monkeypatch.setitem(lmk._MODELS, "detector", NoFaces())
    fallback = lmk.detect_landmarks(astronaut["gray"])
    assert fallback is not None
    assert np.linalg.norm(fallback - lm, axis=1).mean() < 2.0  # measured 0.37 px


def test_no_face_gives_none(astronaut):
    assert lmk.detect_landmarks(np.full((200, 200), 128, np.uint8)) is None


@pytest.mark.parametrize("model", ["weak", "pinhole"])
def test_landmark_pose_fits_rigid_points_within_5_percent(astronaut, head, model):
    lm = astronaut["landmarks"]
    cam, rms = lmk.pose_from_landmarks(astronaut["size"], lm, head, model=model)
    uv, _ = cam.project(head.landmarks)
    assert nme(uv, lm) < 0.05  # measured 3.2 % (weak and pinhole)
    assert rms < 0.05 * np.linalg.norm(lm[16] - lm[0])


@pytest.mark.parametrize("model", ["weak", "pinhole"])
def test_landmark_pose_is_near_frontal(astronaut, head, model):
    cam, _ = lmk.pose_from_landmarks(astronaut["size"], astronaut["landmarks"], head, model=model)
    yaw, pitch, _ = cam.yaw_pitch_roll
    assert abs(yaw) < 25 and abs(pitch) < 25


@pytest.mark.parametrize("with_eyes", [True, False])
def test_auto_pose_fits_dlib_landmarks_within_5_percent(astronaut, head, with_eyes):
    eyes = astronaut["eyes"] if with_eyes else None
    cam = lmk.auto_pose_from_haar(astronaut["size"], astronaut["face"], eyes, head)
    uv, _ = cam.project(head.landmarks)
    assert nme(uv, astronaut["landmarks"]) < 0.05  # measured 4.7 % (eyes), 4.7 % (box only)


def _poses(astronaut, head):
    a = astronaut
    return {
        "landmarks": lmk.pose_from_landmarks(a["size"], a["landmarks"], head)[0],
        "auto": lmk.auto_pose_from_haar(a["size"], a["face"], a["eyes"], head),
    }


@pytest.mark.parametrize("method", ["landmarks", "auto"])
def test_overlay_head_sits_on_the_face(astronaut, head, tmp_path, method):
    a = astronaut
    cam = _poses(a, head)[method]
    out = pose_overlay(a["rgb"], cam, head.vertices, head.faces, head.landmarks,
                       a["landmarks"], a["face"])  # fmt: skip
    assert out.shape == a["rgb"].shape
    cv2.imwrite(str(tmp_path / f"astronaut_pose_{method}.png"), out[:, :, ::-1])
    # The skull top sits under the astronaut's hair (hair top v ~ 15 px, brows v ~ 87 px), and
    # the chin (landmark 8) near her chin.
    uv, _ = cam.project(head.vertices)
    assert 15.0 < uv[:, 1].min() < 60.0
    chin, _ = cam.project(head.landmarks[8])
    lm = a["landmarks"]
    # Only brows, nose and eyes are fitted: where the chin lands then depends on how long the
    # subject's face is against the standard head's (the astronaut's is shorter).
    assert np.linalg.norm(chin - lm[8]) < 0.15 * np.linalg.norm(lm[16] - lm[0])
