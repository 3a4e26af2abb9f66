"""Head pose from landmarks, manual YAML fields, a face box, and the Haar detector."""

import cv2
import numpy as np
import pytest

from hairgraph.hair.camera import PinholeCamera, WeakPerspectiveCamera, camera_rotation
from hairgraph.hair.pose import (
    IBUG_RIGID,
    IBUG_RIGID_NO_MOUTH,
    FaceBoxToHead,
    PoseError,
    auto_pose_from_face_box,
    detect_face_and_eyes,
    manual_camera,
    pinhole_pose_from_landmarks,
    weak_pose_closed_form,
    weak_pose_from_landmarks,
)

SIZE = (1024, 1024)
EYES_3D = np.array([[-32.0, 35.0, 75.0], [32.0, 35.0, 75.0]])  # subject's right, left
FACE_WIDTH_MM = 140.0


def synthetic_landmarks(rng, n=51):
    """A face-shaped random 3D point set standing in for the head's rigid landmarks, mm."""
    x = rng.uniform(-60, 60, n)
    y = rng.uniform(-70, 45, n)
    z = 90 - 0.012 * x**2 - 0.004 * y**2 + rng.normal(0, 8, n)
    return np.stack([x, y, z], axis=1)


def rms(a, b):
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=-1))))


def test_ibug_rigid_indices():
    assert IBUG_RIGID == tuple(range(17, 68)) and len(IBUG_RIGID) == 51
    assert not set(range(17)) & set(IBUG_RIGID)
    assert set(IBUG_RIGID_NO_MOUTH) == set(range(17, 48))


def test_weak_closed_form_is_exact_without_noise():
    rng = np.random.default_rng(0)
    P = synthetic_landmarks(rng)
    cam = manual_camera(SIZE, 25, -12, 7, 2.4, (530, 470))
    uv, _ = cam.project(P)
    R, s, b = weak_pose_closed_form(P, uv)
    np.testing.assert_allclose(R, cam.R, atol=1e-9)
    assert s == pytest.approx(2.4) and np.allclose(b, [530, 470])


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("model", ["weak", "pinhole"])
def test_pose_recovery_from_noisy_landmarks(model, seed):
    rng = np.random.default_rng(seed)
    P = synthetic_landmarks(rng)
    ypr = rng.uniform([-35, -20, -20], [35, 20, 20])
    truth = manual_camera(
        SIZE, *ypr, rng.uniform(2.0, 3.0), rng.uniform(400, 620, 2), model=model
    )
    uv_true, _ = truth.project(P)
    noisy = uv_true + rng.normal(0, 0.5, uv_true.shape)
    fit = weak_pose_from_landmarks if model == "weak" else pinhole_pose_from_landmarks
    cam, err = fit(P, noisy, SIZE)
    assert isinstance(cam, WeakPerspectiveCamera if model == "weak" else PinholeCamera)
    np.testing.assert_allclose(cam.yaw_pitch_roll, ypr, atol=1.0)
    assert rms(cam.project(P)[0], uv_true) < 1.0
    assert 0.4 < err < 1.0  # 0.5 px per coordinate is ~0.71 px RMS per point


def test_weak_pose_huber_resists_outliers():
    rng = np.random.default_rng(3)
    P = synthetic_landmarks(rng)
    truth = manual_camera(SIZE, 20, -10, 5, 2.5, (500, 480))
    uv, _ = truth.project(P)
    uv += rng.normal(0, 0.5, uv.shape)
    uv[:3] += [40.0, -30.0]  # three mislabelled landmarks
    cam, _ = weak_pose_from_landmarks(P, uv, SIZE)
    np.testing.assert_allclose(cam.yaw_pitch_roll, [20, -10, 5], atol=0.5)


def test_weak_pose_of_a_back_facing_head_starts_from_R0_too():
    rng = np.random.default_rng(4)
    P = synthetic_landmarks(rng)
    truth = manual_camera(SIZE, 160, 5, 0, 2.5, (500, 480))
    uv, _ = truth.project(P)
    cam, err = weak_pose_from_landmarks(P, uv, SIZE)
    assert err < 1e-6
    np.testing.assert_allclose(cam.R, truth.R, atol=1e-6)


def test_pinhole_uses_the_requested_focal_length():
    rng = np.random.default_rng(5)
    P = synthetic_landmarks(rng)
    truth = manual_camera(SIZE, 10, 5, 0, 2.5, (500, 480), model="pinhole", fx=3000.0)
    uv, _ = truth.project(P)
    cam, err = pinhole_pose_from_landmarks(P, uv, SIZE, focal_px=3000.0)
    assert cam.K[0, 0] == 3000.0 and err < 1e-3
    np.testing.assert_allclose(cam.t, truth.t, atol=1e-3)
    default, _ = pinhole_pose_from_landmarks(P, uv, SIZE)
    assert default.K[0, 0] == 2 * SIZE[0]


def test_landmark_input_errors():
    P = np.zeros((3, 3))
    with pytest.raises(PoseError, match="at least 4"):
        weak_pose_from_landmarks(P, np.zeros((3, 2)), SIZE)
    with pytest.raises(PoseError, match="points_2d"):
        pinhole_pose_from_landmarks(np.zeros((6, 3)), np.zeros((5, 2)), SIZE)
    bad = np.zeros((6, 2))
    bad[0, 0] = np.nan
    with pytest.raises(PoseError, match="NaN"):
        weak_pose_from_landmarks(np.random.default_rng(0).normal(size=(6, 3)), bad, SIZE)


def test_manual_camera_yaml_fields():
    weak = manual_camera(SIZE, 25.0, -5.0, 3.0, 2.6, (512, 430))
    np.testing.assert_allclose(weak.project(np.zeros(3))[0], [512, 430])
    np.testing.assert_allclose(weak.R, camera_rotation(25, -5, 3))
    np.testing.assert_allclose(weak.yaw_pitch_roll, [25, -5, 3], atol=1e-9)
    assert weak.scale == 2.6
    # pinhole without t_mm: origin lands on head_origin_px with the same local scale
    pin = manual_camera(SIZE, 25.0, -5.0, 3.0, 2.6, (512, 430), model="pinhole", fx=2200.0)
    uv, depth = pin.project(np.zeros(3))
    np.testing.assert_allclose(uv, [512, 430], atol=1e-9)
    assert pin.px_per_mm(depth) == pytest.approx(2.6)
    explicit = manual_camera(SIZE, model="pinhole", fx=2200, cx=512, cy=512, t_mm=[0, 0, 850])
    np.testing.assert_allclose(explicit.t, [0, 0, 850])
    np.testing.assert_allclose(explicit.project(np.zeros(3))[0], [512, 512])
    # an explicit R_pose replaces the angles
    from hairgraph.hair.camera import pose_matrix

    m = manual_camera(SIZE, matrix=pose_matrix(25.0, -5.0, 3.0), scale_px_per_mm=2.6)
    np.testing.assert_allclose(m.R, weak.R, atol=1e-12)
    with pytest.raises(PoseError, match="model"):
        manual_camera(SIZE, model="fisheye")


def _auto_truth(roll, s=2.4, mid=(520.0, 455.0)):
    """A frontal weak camera whose 3D eye midpoint lands on ``mid``."""
    R = camera_rotation(0, 0, roll)
    tu, tv = np.asarray(mid) - s * (R @ EYES_3D.mean(0))[:2]
    return WeakPerspectiveCamera(R, [0, 0, 1000], s, tu, tv, *SIZE)


def _box_for(truth):
    """The face box the mapping constants predict for this camera."""
    cfg = FaceBoxToHead()
    w = cfg.width_ratio * FACE_WIDTH_MM * truth.scale
    mid = truth.project(EYES_3D.mean(0))[0]
    return [mid[0] - cfg.eye_u * w, mid[1] - cfg.eye_v * w, w, w]


def test_auto_pose_from_eyes_recovers_roll_and_landmarks():
    rng = np.random.default_rng(6)
    P = synthetic_landmarks(rng, 68)
    truth = _auto_truth(roll=8.0)
    eyes = truth.project(EYES_3D)[0][::-1]  # any order is accepted
    box = _box_for(truth)
    box[0] += 15.0  # a sloppy box does not matter when eyes are known
    cam = auto_pose_from_face_box(SIZE, box, eyes, EYES_3D[::-1], FACE_WIDTH_MM)
    face_px = FACE_WIDTH_MM * truth.scale
    err = np.linalg.norm(cam.project(P)[0] - truth.project(P)[0], axis=1)
    assert err.max() < 0.05 * face_px
    np.testing.assert_allclose(cam.yaw_pitch_roll, [0, 0, 8.0], atol=1e-6)
    # noisy eye detections (2 px) still land within 5 % of the face width
    noisy = truth.project(EYES_3D)[0] + rng.normal(0, 2.0, (2, 2))
    cam = auto_pose_from_face_box(SIZE, box, noisy, EYES_3D, FACE_WIDTH_MM)
    err = np.linalg.norm(cam.project(P)[0] - truth.project(P)[0], axis=1)
    assert err.max() < 0.05 * face_px


def test_auto_pose_from_box_only():
    rng = np.random.default_rng(7)
    P = synthetic_landmarks(rng, 68)
    truth = _auto_truth(roll=0.0, s=2.1)
    box = np.array(_box_for(truth))
    box[2:] *= 1.02  # a 2 % larger detection
    cam = auto_pose_from_face_box(SIZE, box, None, EYES_3D, FACE_WIDTH_MM)
    face_px = FACE_WIDTH_MM * truth.scale
    err = np.linalg.norm(cam.project(P)[0] - truth.project(P)[0], axis=1)
    assert err.max() < 0.05 * face_px
    # implausible eyes (5 px apart) are ignored: same answer as without eyes
    close = np.array([[500.0, 450.0], [505.0, 450.0]])
    cam2 = auto_pose_from_face_box(SIZE, box, close, EYES_3D, FACE_WIDTH_MM)
    np.testing.assert_allclose(cam2.project(P)[0], cam.project(P)[0])
    with pytest.raises(PoseError, match="face_box"):
        auto_pose_from_face_box(SIZE, [0, 0, -5, 10], None, EYES_3D, FACE_WIDTH_MM)


def test_haar_finds_the_astronaut_face_and_eyes():
    from skimage import data

    gray = cv2.cvtColor(data.astronaut(), cv2.COLOR_RGB2GRAY)
    box, eyes = detect_face_and_eyes(gray)
    assert box is not None and eyes is not None
    x, y, w, h = box
    # The astronaut's face skin spans about u 180-272, v 70-175 (checked on the image).
    assert 200 < x + w / 2 < 250 and 95 < y + h / 2 < 135 and 70 < w < 130
    assert eyes.shape == (2, 2) and eyes[0, 0] < eyes[1, 0]  # subject's right eye first
    np.testing.assert_allclose(eyes[0], [201, 100], atol=8)
    np.testing.assert_allclose(eyes[1], [247, 102], atol=8)
    # end to end: a plausible frontal camera, roll a few degrees, eyes land on the detections
    cam = auto_pose_from_face_box((512, 512), box, eyes, EYES_3D, FACE_WIDTH_MM)
    assert abs(cam.yaw_pitch_roll[2]) < 10
    np.testing.assert_allclose(cam.project(EYES_3D)[0], eyes, atol=1.0)


def test_haar_on_an_empty_image_finds_nothing():
    assert detect_face_and_eyes(np.full((240, 320), 128, np.uint8)) == (None, None)
    with pytest.raises(ValueError):
        detect_face_and_eyes(np.zeros((10, 10, 3), np.uint8))
