"""Rough automatic hair mask (GrabCut seeded by strokes) on a synthetic portrait."""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from hairgraph.hair.hair_mask import FACE_INNER_U, FACE_INNER_V, grabcut_hair_mask, mask_overlay


def synthetic_portrait(w=240, h=240, seed=0):
    """A dark, striped, wavy-edged hair blob over a light gradient background, a skin face
    ellipse in front of it, a neck and a navy shirt; strokes drawn inside the hair.

    Returns image (h, w, 3) uint8, hair truth (h, w) bool, strokes, face box (x, y, w, h).
    """
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    sx, sy = w / 240.0, h / 240.0
    img = np.empty((h, w, 3))
    img[:] = [200, 210, 222]
    img += (u / w * 30)[..., None] + rng.normal(0, 5, (h, w, 1))
    cu, cv = 120 * sx, 105 * sy
    ang = np.arctan2((v - cv) / sy, (u - cu) / sx)
    wob = 1 + 0.04 * np.sin(7 * ang) + 0.02 * np.sin(23 * ang + 1)
    hair = ((u - cu) / (88 * sx)) ** 2 + ((v - cv) / (92 * sy)) ** 2 <= wob**2
    stripes = np.sin((u * 0.9 + 0.25 * v) / (2.0 * sx)) * np.sin(v / (9.0 * sy))
    light = 1 + 0.5 * np.exp(-(((u - 95 * sx) / (30 * sx)) ** 2 + ((v - 45 * sy) / (15 * sy)) ** 2))
    tex = (np.array([70, 48, 30]) + (25 * stripes)[..., None]) * light[..., None]
    tex += rng.normal(0, 10, (h, w, 1))
    neck = (np.abs(u - cu) < 32 * sx) & (v > 150 * sy)
    shirt = ((u - cu) / (110 * sx)) ** 2 + ((v - 290 * sy) / (80 * sy)) ** 2 <= 1
    face = ((u - cu) / (54 * sx)) ** 2 + ((v - 140 * sy) / (70 * sy)) ** 2 <= 1
    shade = 1 - 0.25 * np.clip((v - 150 * sy) / (60 * sy), 0, 1)
    skin = np.array([228, 182, 150]) * shade[..., None] + rng.normal(0, 5, (h, w, 3))
    img[hair] = tex[hair]
    img[neck] = skin[neck] * 0.85
    img[shirt] = (np.array([40, 50, 90]) + rng.normal(0, 6, (h, w, 3)))[shirt]
    img[face] = skin[face]
    img = ndimage.gaussian_filter(img, (0.7 * sy, 0.7 * sx, 0))
    truth = hair & ~face & ~neck & ~shirt
    t = np.linspace(0, 1, 25)
    a = np.radians(200 + 140 * t)
    top = np.c_[cu + 68 * sx * np.cos(a), cv + 75 * sy * np.sin(a)]
    left = np.c_[cu - (72 - 6 * t) * sx, (70 + 70 * t) * sy]
    right = np.c_[cu + (72 - 6 * t) * sx, (70 + 70 * t) * sy]
    box = (cu - 50 * sx, 85 * sy, 100 * sx, 100 * sy)
    return np.clip(img, 0, 255).astype(np.uint8), truth, face, [top, left, right], box


@pytest.fixture(scope="module")
def portrait():
    return synthetic_portrait()


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


@pytest.mark.parametrize("size", [(240, 240), (720, 600)])  # 720: downscaled + upsampled
def test_mask_matches_synthetic_hair(size):
    img, truth, face, strokes, box = synthetic_portrait(*size)
    mask = grabcut_hair_mask(img, strokes, box)
    assert mask.shape == truth.shape and mask.dtype == bool
    assert iou(mask, truth) >= 0.8  # measured 0.998 (240) and 0.98 (720)


def test_face_interior_is_excluded(portrait):
    img, truth, face, strokes, box = portrait
    mask = grabcut_hair_mask(img, strokes, box)
    x, y, w, h = box
    inner = np.zeros_like(mask)
    inner[
        int(round(y + FACE_INNER_V[0] * h)) : int(round(y + FACE_INNER_V[1] * h)),
        int(round(x + FACE_INNER_U[0] * w)) : int(round(x + FACE_INNER_U[1] * w)),
    ] = True
    assert not (mask & inner).any()
    assert (mask & face).sum() < 0.02 * face.sum()  # the whole face, not just the inner box


def test_face_box_matters(portrait):
    """Without the face box the skin inside the strokes' hull leaks into the hair mask."""
    img, truth, face, strokes, box = portrait
    with_box = grabcut_hair_mask(img, strokes, box)
    without = grabcut_hair_mask(img, strokes, None)
    assert iou(with_box, truth) > iou(without, truth) + 0.1


def test_deterministic(portrait):
    img, truth, face, strokes, box = portrait
    a = grabcut_hair_mask(img, strokes, box)
    cv2.setRNGSeed(12345)
    cv2.randu(np.zeros((100, 100), np.float32), 0, 1)  # disturb OpenCV's global RNG
    b = grabcut_hair_mask(img, strokes, box)
    assert np.array_equal(a, b)


def test_float_image_gives_the_same_mask(portrait):
    img, truth, face, strokes, box = portrait
    a = grabcut_hair_mask(img, strokes, box, iterations=3)
    b = grabcut_hair_mask(img.astype(np.float64) / 255.0, strokes, box, iterations=3)
    assert np.array_equal(a, b)


def test_mask_keeps_only_components_touching_strokes(portrait):
    img, truth, face, strokes, box = portrait
    img = img.copy()
    img[200:230, 5:40] = img[60, 120]  # a detached hair-coloured patch, no stroke on it
    mask = grabcut_hair_mask(img, strokes, box)
    assert not mask[200:230, 5:40].any()
    assert iou(mask, truth) >= 0.8


@pytest.mark.parametrize(
    "strokes, match",
    [([], "at least one stroke"), ([np.array([[-50.0, -50.0], [-40.0, -60.0]])], "inside"),
     ([np.zeros((3, 3))], "stroke 1")],
)  # fmt: skip
def test_bad_strokes_raise(portrait, strokes, match):
    with pytest.raises(ValueError, match=match):
        grabcut_hair_mask(portrait[0], strokes, None)


def test_bad_image_and_box_raise(portrait):
    img, truth, face, strokes, box = portrait
    with pytest.raises(ValueError, match="image must be"):
        grabcut_hair_mask(img[..., 0], strokes, box)
    with pytest.raises(ValueError, match="face_box"):
        grabcut_hair_mask(img, strokes, (10, 10, 0, 5))
    with pytest.raises(ValueError, match="iterations"):
        grabcut_hair_mask(img, strokes, box, iterations=0)


def test_mask_overlay(portrait):
    img, truth, face, strokes, box = portrait
    out = mask_overlay(img, truth)
    assert out.shape == img.shape and out.dtype == np.uint8
    inside = ndimage.binary_erosion(truth, iterations=3)
    outside = ~ndimage.binary_dilation(truth, iterations=3)
    assert np.all(np.abs(out[inside].astype(int) - img[inside]).sum(axis=1) > 0)
    assert np.array_equal(out[outside], img[outside])
    edge = truth & ~ndimage.binary_erosion(truth)
    magenta = (out[..., 0] > 200) & (out[..., 1] < 120) & (out[..., 2] > 100)
    assert magenta[edge].mean() > 0.8  # the contour is drawn
    with pytest.raises(ValueError, match="mask shape"):
        mask_overlay(img, truth[:-1])


# --------------------------------------------------------------------------------------------
# The HairMask and HeadPose node contracts: cross-param checks and the data files they read
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params, inputs, field",
    [({"method": "grabcut", "path": None}, {"image": "Image", "strokes": None, "camera": None},
      "inputs.strokes"),
     ({"method": "grabcut", "path": None},
      {"image": "Image", "strokes": None, "camera": "Camera"}, "inputs.strokes"),
     ({"method": "file", "path": None}, {"image": "Image", "strokes": None, "camera": None},
      "params.path")],
)  # fmt: skip
def test_hair_mask_validate_refuses(params, inputs, field):
    from hairgraph.errors import DataError
    from hairgraph_nodes.hair_mask import HairMask

    with pytest.raises(DataError) as err:
        HairMask.validate(params, inputs)
    assert err.value.field == field


def test_hair_mask_validate_accepts():
    from hairgraph_nodes.hair_mask import HairMask

    HairMask.validate({"method": "grabcut", "path": None},
                      {"image": "Image", "strokes": "Strokes", "camera": None})
    HairMask.validate({"method": "file", "path": "mask.png"},
                      {"image": "Image", "strokes": None, "camera": None})


def test_data_files_exist():
    from hairgraph.hair.landmarks import MODEL_FILE, landmarks_available
    from hairgraph_nodes.hair_mask import HairMask
    from hairgraph_nodes.head_pose import HeadPose

    cascades = HairMask.data_files({"method": "grabcut"})
    assert [p.name for p in cascades] == ["haarcascade_frontalface_default.xml",
                                          "haarcascade_eye.xml"]
    assert HairMask.data_files({"method": "file"}) == []
    assert HeadPose.data_files({"method": "auto"}) == cascades
    assert HeadPose.data_files({"method": "manual"}) == []
    files = HeadPose.data_files({"method": "landmarks"})
    if landmarks_available():
        assert files[0].name == MODEL_FILE
    assert all(p.is_file() for p in cascades + files)
