"""A rough automatic hair mask (OpenCV GrabCut seeded by the user's strokes) and its overlay.

The paper uses a hand-drawn hair mask (ALGORITHMS §5). :func:`grabcut_hair_mask` is only a
convenience for trying the pipeline without one: its boundary follows colour edges, so it can
miss wisps and low-contrast hair, and leak into dark backgrounds, eyebrows or clothing. A
user-drawn mask is always better.

Images are (H, W, 3) RGB; 2D points are pixels (u right, v down, pixel centres at integers).
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from scipy import ndimage

#: GrabCut runs on a copy whose long side is at most this many pixels.
WORK_LONG_SIDE_PX = 512
#: Definite hair: stroke polylines drawn this wide (px at work resolution).
STROKE_WIDTH_PX = 5
#: Probable hair: the strokes' convex hull grown by this fraction of the image's long side.
HULL_GROW_FRACTION = 0.06
#: Definite background: an image border band this fraction of the long side wide (min 2 px),
#: except where the probable-hair band reaches the border (cropped hair).
BORDER_FRACTION = 0.01
#: Definite background inside the face box (x, y, w, h), as fractions of w and h: the eyes,
#: nose and mouth (below the eyebrows, inside the cheeks) are never hair.
FACE_INNER_U = (0.2, 0.8)
FACE_INNER_V = (0.3, 1.0)
#: Guided-filter regularisation (variance, guide in [0, 1]) for the upsampling refinement.
GUIDED_EPS = 0.01
#: Closing radius (px at work resolution) of the final morphological clean-up.
CLOSE_RADIUS_PX = 2


def _as_uint8_rgb(image: Any) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or min(img.shape[:2]) < 8:
        raise ValueError(f"image must be (H, W, 3) RGB with H, W >= 8, got shape {img.shape}")
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if not np.issubdtype(img.dtype, np.floating):
        raise ValueError(f"image must be uint8 or float in [0, 1], got dtype {img.dtype}")
    if not np.all(np.isfinite(img)):
        raise ValueError("image contains NaN or inf")
    return np.round(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)


def _check_strokes(strokes: Any, width: int, height: int) -> list[np.ndarray]:
    out = []
    for k, s in enumerate(strokes, start=1):
        p = np.asarray(s, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise ValueError(f"stroke {k}: must be a non-empty finite (m, 2) array of px")
        out.append(p)
    if not out:
        raise ValueError("strokes: GrabCut needs at least one stroke inside the hair as a seed")
    allp = np.vstack(out)
    inside = (allp[:, 0] >= -0.5) & (allp[:, 0] <= width - 0.5)
    inside &= (allp[:, 1] >= -0.5) & (allp[:, 1] <= height - 0.5)
    if not inside.any():
        raise ValueError(f"strokes: no stroke point lies inside the {width}x{height} image")
    return out


def _disk(radius: int) -> np.ndarray:
    r = max(int(radius), 0)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _seed_masks(shape, strokes, face_box, scale):
    """Definite-hair, probable-hair and definite-background masks at work resolution."""
    h, w = shape
    long_side = max(h, w)
    shift = 4
    fg = np.zeros((h, w), np.uint8)
    pts = [np.round(s * scale * (1 << shift)).astype(np.int32) for s in strokes]
    for p in pts:
        if len(p) == 1:
            c = (int(p[0, 0]), int(p[0, 1]))
            cv2.circle(fg, c, STROKE_WIDTH_PX << shift, 1, -1, cv2.LINE_8, shift)
        else:
            cv2.polylines(fg, [p], False, 1, STROKE_WIDTH_PX, cv2.LINE_8, shift)
    hull = np.zeros((h, w), np.uint8)
    allp = np.vstack(pts)
    cv2.fillConvexPoly(hull, cv2.convexHull(allp), 1, cv2.LINE_8, shift)
    hull = np.maximum(hull, fg)
    grow = max(2, round(HULL_GROW_FRACTION * long_side))
    pr_fg = cv2.dilate(hull, _disk(grow)).astype(bool)

    bg = np.zeros((h, w), bool)
    b = max(2, round(BORDER_FRACTION * long_side))
    bg[:b], bg[-b:], bg[:, :b], bg[:, -b:] = True, True, True, True
    bg &= ~pr_fg
    if face_box is not None:
        x, y, bw, bh = (float(c) * scale for c in face_box)
        # The whole face box starts as probable background, so the hair colour model is not
        # initialised on skin; bangs over the forehead can still flip to hair.
        pr_fg[_rows(y, y + bh), _rows(x, x + bw)] = False
        u0, u1 = (x + f * bw for f in FACE_INNER_U)
        v0, v1 = (y + f * bh for f in FACE_INNER_V)
        bg[_rows(v0, v1), _rows(u0, u1)] = True
    return fg.astype(bool), pr_fg, bg


def _rows(a: float, b: float) -> slice:
    """Pixel-centre index range [round(a), round(b)) clamped at 0 (numpy clips the end)."""
    return slice(max(int(round(a)), 0), max(int(round(b)), 0))


def _check_face_box(face_box: Any) -> np.ndarray | None:
    if face_box is None:
        return None
    box = np.asarray(face_box, dtype=np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise ValueError(f"face_box must be (x, y, w, h) px with w, h > 0, got {face_box!r}")
    return box


def _clean(hair: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """Keep components touching the strokes, fill holes, close lightly, respect definite bg."""
    n, labels = cv2.connectedComponents(hair.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[fg & hair])] = True
    keep[0] = False
    out = keep[labels]
    out = ndimage.binary_fill_holes(out)
    out = cv2.morphologyEx(out.astype(np.uint8), cv2.MORPH_CLOSE, _disk(CLOSE_RADIUS_PX))
    return out.astype(bool) & ~bg


def _upsample(mask: np.ndarray, guide: np.ndarray) -> np.ndarray:
    """Bilinear upsampling + threshold, refined near the boundary by a guided filter."""
    h, w = guide.shape[:2]
    factor = max(h, w) / max(mask.shape)
    soft = cv2.resize(mask.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    hard = soft > 0.5
    radius = max(2, int(round(2 * factor)))
    edge = hard ^ cv2.erode(hard.astype(np.uint8), _disk(1)).astype(bool)
    band = cv2.dilate(edge.astype(np.uint8), _disk(radius)).astype(bool)
    if not band.any():
        return hard
    g = guide.astype(np.float32) / 255.0
    guided = cv2.ximgproc.guidedFilter(g, soft, radius, GUIDED_EPS)
    return np.where(band, guided > 0.5, hard)


def grabcut_hair_mask(
    image_rgb: Any,
    strokes: Any,
    face_box: Any = None,
    iterations: int = 5,
) -> np.ndarray:
    """ROUGH automatic hair mask: OpenCV GrabCut seeded by the strokes (a drawn mask is better).

    GrabCut (``cv2.grabCut`` in mask mode) fits colour GMMs to hair and background and cuts a
    graph between them. The seeds:

    * definite hair: the stroke polylines, ``STROKE_WIDTH_PX`` wide;
    * probable hair: the strokes' convex hull grown by ``HULL_GROW_FRACTION`` of the long side;
    * definite background: an image border band (not where the probable-hair band reaches the
      border) and, with ``face_box``, the inner face below the eyebrows
      (``FACE_INNER_U`` x ``FACE_INNER_V`` of the box: eyes, nose, mouth are never hair);
    * probable background: everything else.

    The result keeps the components touching the strokes, fills their holes and closes them
    lightly (the definite background stays background). GrabCut runs on a copy with long side
    <= ``WORK_LONG_SIDE_PX``; the mask is upsampled bilinearly and thresholded, with a guided
    filter (``cv2.ximgproc``) refining the boundary band on the full-resolution image.

    This is ROUGH: the boundary follows colour edges, so it misses thin wisps and
    low-contrast hair and can leak into dark backgrounds, brows or clothing. A user mask drawn
    by hand is better. Deterministic (OpenCV's RNG is seeded before GrabCut).

    Parameters
    ----------
    image_rgb : (H, W, 3) uint8, or float in [0, 1].
    strokes : sequence of (m, 2) px polylines drawn inside the hair (at least one).
    face_box : (x, y, w, h) px (e.g. from ``pose.detect_face_and_eyes``) or None.
    iterations : GrabCut iterations (>= 1).

    Returns
    -------
    (H, W) bool, True = hair.
    """
    img = _as_uint8_rgb(image_rgb)
    H, W = img.shape[:2]
    lines = _check_strokes(strokes, W, H)
    box = _check_face_box(face_box)
    if int(iterations) != iterations or iterations < 1:
        raise ValueError(f"iterations must be a positive integer, got {iterations!r}")

    scale = min(1.0, WORK_LONG_SIDE_PX / max(H, W))
    small = img
    if scale < 1.0:
        size = (max(8, round(W * scale)), max(8, round(H * scale)))
        small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        scale = size[0] / W  # the exact u scale; v differs by < 1 px
    fg, pr_fg, bg = _seed_masks(small.shape[:2], lines, box, scale)
    bg &= ~fg  # the user's strokes win over every automatic seed
    if not fg.any():
        raise ValueError("strokes: no stroke pixel is left inside the image as a hair seed")

    gc = np.full(small.shape[:2], cv2.GC_PR_BGD, np.uint8)
    gc[pr_fg] = cv2.GC_PR_FGD
    gc[bg] = cv2.GC_BGD
    gc[fg] = cv2.GC_FGD
    if not np.isin(gc, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        raise ValueError("strokes cover the whole image: GrabCut needs background pixels")
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # GrabCut's GMM initialisation (k-means) draws from OpenCV's RNG
    cv2.grabCut(small, gc, None, bgd, fgd, int(iterations), cv2.GC_INIT_WITH_MASK)
    hair = (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)
    hair = _clean(hair, fg, bg)
    if scale < 1.0:
        hair = _upsample(hair, img)
    return hair


def mask_overlay(
    image: Any,
    mask: Any,
    color: tuple[int, int, int] = (255, 40, 160),
    alpha: float = 0.4,
) -> np.ndarray:
    """The image with the hair region tinted and its contour drawn, for a PNG beside the mask.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB (or (H, W) gray, or float in [0, 1]).
    mask : (H, W) bool.
    color : tint and contour colour, RGB.
    alpha : tint opacity in [0, 1].

    Returns
    -------
    (H, W, 3) uint8 RGB.
    """
    img = np.asarray(image)
    if img.ndim == 2:
        img = np.dstack([img] * 3)
    img = _as_uint8_rgb(img)
    m = np.asarray(mask)
    if m.shape != img.shape[:2]:
        raise ValueError(f"mask shape {m.shape} != image (H, W) {img.shape[:2]}")
    m = m.astype(bool)
    out = img.copy()
    tint = np.asarray(color, dtype=np.float32)
    out[m] = np.round((1.0 - alpha) * out[m] + alpha * tint).astype(np.uint8)
    contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    thickness = max(1, round(max(img.shape[:2]) / 500))
    cv2.drawContours(out, contours, -1, tuple(int(c) for c in color), thickness, cv2.LINE_AA)
    return out
