"""Automatic hair masks (OpenCV GrabCut seeded by the strokes and the head) and their overlay.

The paper uses a hand-drawn hair mask (ALGORITHMS §5); these are conveniences for running the
pipeline without one. Two seedings share one GrabCut:

* :func:`pose_hair_mask` (the head pose is known): the posed standard head says where the
  face, the clothes and the scalp are and how far from the head hair can be;
* :func:`grabcut_hair_mask` (no pose): the strokes' hull and an optional face box only; rough,
  it leaks into busy backgrounds.

Both boundaries follow colour edges, so they can miss wisps and low-contrast hair. A
user-drawn mask is always better.

Images are (H, W, 3) RGB; 2D points are pixels (u right, v down, pixel centres at integers);
3D points are frame-H millimetres.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from scipy import ndimage

from hairgraph.hair.camera import Camera

from ..errors import DataError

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
_SHIFT = 4  # sub-pixel bits for cv2 drawing


class HairMaskError(DataError):
    """The image, strokes or head given to an automatic hair mask are unusable."""


def _as_uint8_rgb(image: Any) -> np.ndarray:
    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or min(img.shape[:2]) < 8:
        raise HairMaskError(f"image must be (H, W, 3) RGB with H, W >= 8, got shape {img.shape}")
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    if not np.issubdtype(img.dtype, np.floating):
        raise HairMaskError(f"image must be uint8 or float in [0, 1], got dtype {img.dtype}")
    if not np.all(np.isfinite(img)):
        raise HairMaskError("image contains NaN or inf")
    return np.round(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)


def _check_strokes(strokes: Any, width: int, height: int) -> list[np.ndarray]:
    out = []
    for k, s in enumerate(strokes, start=1):
        p = np.asarray(s, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0 or not np.all(np.isfinite(p)):
            raise HairMaskError(f"stroke {k}: must be a non-empty finite (m, 2) array of px")
        out.append(p)
    if not out:
        raise HairMaskError("strokes: GrabCut needs at least one stroke inside the hair as a seed")
    allp = np.vstack(out)
    inside = (allp[:, 0] >= -0.5) & (allp[:, 0] <= width - 0.5)
    inside &= (allp[:, 1] >= -0.5) & (allp[:, 1] <= height - 0.5)
    if not inside.any():
        raise HairMaskError(f"strokes: no stroke point lies inside the {width}x{height} image")
    return out


def _disk(radius: int) -> np.ndarray:
    r = max(int(radius), 0)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def _seed_masks(shape, strokes, face_box, scale):
    """Definite-hair, probable-hair and definite-background masks at work resolution."""
    h, w = shape
    long_side = max(h, w)
    fg = _stroke_mask(shape, strokes, scale)
    hull = np.zeros((h, w), np.uint8)
    allp = np.vstack([np.round(s * scale * (1 << _SHIFT)).astype(np.int32) for s in strokes])
    cv2.fillConvexPoly(hull, cv2.convexHull(allp), 1, cv2.LINE_8, _SHIFT)
    hull = np.maximum(hull, fg)
    grow = max(2, round(HULL_GROW_FRACTION * long_side))
    pr_fg = cv2.dilate(hull, _disk(grow)).astype(bool)
    bg = _border(shape) & ~pr_fg
    if face_box is not None:
        x, y, bw, bh = (float(c) * scale for c in face_box)
        # The whole face box starts as probable background, so the hair colour model is not
        # initialised on skin; bangs over the forehead can still flip to hair.
        pr_fg[_rows(y, y + bh), _rows(x, x + bw)] = False
        u0, u1 = (x + f * bw for f in FACE_INNER_U)
        v0, v1 = (y + f * bh for f in FACE_INNER_V)
        bg[_rows(v0, v1), _rows(u0, u1)] = True
    return fg, pr_fg, bg


def _stroke_mask(shape, strokes, scale, width_px: int = STROKE_WIDTH_PX) -> np.ndarray:
    """(h, w) bool: the stroke polylines drawn ``width_px`` wide at work scale."""
    fg = np.zeros(shape, np.uint8)
    for s in strokes:
        p = np.round(s * scale * (1 << _SHIFT)).astype(np.int32)
        if len(p) == 1:
            c = (int(p[0, 0]), int(p[0, 1]))
            cv2.circle(fg, c, max(1, width_px // 2) << _SHIFT, 1, -1, cv2.LINE_8, _SHIFT)
        else:
            cv2.polylines(fg, [p], False, 1, width_px, cv2.LINE_8, _SHIFT)
    return fg.astype(bool)


def _rows(a: float, b: float) -> slice:
    """Pixel-centre index range [round(a), round(b)) clamped at 0 (numpy clips the end)."""
    return slice(max(int(round(a)), 0), max(int(round(b)), 0))


def _check_face_box(face_box: Any) -> np.ndarray | None:
    if face_box is None:
        return None
    box = np.asarray(face_box, dtype=np.float64).reshape(-1)
    if box.shape != (4,) or not np.all(np.isfinite(box)) or box[2] <= 0 or box[3] <= 0:
        raise HairMaskError(f"face_box must be (x, y, w, h) px with w, h > 0, got {face_box!r}")
    return box


def _clean(hair: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """Keep components touching the strokes, fill holes, close lightly, respect definite bg."""
    out = ndimage.binary_fill_holes(_keep_stroke_components(hair, fg))
    out = cv2.morphologyEx(out.astype(np.uint8), cv2.MORPH_CLOSE, _disk(CLOSE_RADIUS_PX))
    return out.astype(bool) & ~bg


def _keep_stroke_components(hair: np.ndarray, fg: np.ndarray) -> np.ndarray:
    n, labels = cv2.connectedComponents(hair.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[fg & hair])] = True
    keep[0] = False
    return keep[labels]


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
    img, lines, small, scale = _prepare(image_rgb, strokes, iterations)
    box = _check_face_box(face_box)
    fg, pr_fg, bg = _seed_masks(small.shape[:2], lines, box, scale)
    bg &= ~fg  # the user's strokes win over every automatic seed
    hair = _grabcut(small, fg, pr_fg, bg, iterations)
    hair = _clean(hair, fg, bg)
    return _upsample(hair, img) if scale < 1.0 else hair


def _prepare(image_rgb: Any, strokes: Any, iterations: Any):
    """Checked inputs of both GrabCut masks: the uint8 photo, the strokes as int polylines,
    and the work copy GrabCut runs on with its u scale."""
    img = _as_uint8_rgb(image_rgb)
    lines = _check_strokes(strokes, img.shape[1], img.shape[0])
    _check_iterations(iterations)
    small, scale = _work_copy(img)
    return img, lines, small, scale


def _check_iterations(iterations: Any) -> None:
    if int(iterations) != iterations or iterations < 1:
        raise HairMaskError(f"iterations must be a positive integer, got {iterations!r}")


def _work_copy(img: np.ndarray) -> tuple[np.ndarray, float]:
    """The image resized to long side <= ``WORK_LONG_SIDE_PX`` and the exact u scale."""
    H, W = img.shape[:2]
    scale = min(1.0, WORK_LONG_SIDE_PX / max(H, W))
    if scale >= 1.0:
        return img, 1.0
    size = (max(8, round(W * scale)), max(8, round(H * scale)))
    small = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    return small, size[0] / W  # the exact u scale; v differs by < 1 px


def _grabcut(small, fg, pr_fg, bg, iterations) -> np.ndarray:
    """``cv2.grabCut`` in mask mode from the seeds; (h, w) bool, True = hair."""
    if not fg.any():
        raise HairMaskError("strokes: no stroke pixel is left inside the image as a hair seed")
    gc = np.full(small.shape[:2], cv2.GC_PR_BGD, np.uint8)
    gc[pr_fg] = cv2.GC_PR_FGD
    gc[bg] = cv2.GC_BGD
    gc[fg] = cv2.GC_FGD
    if not np.isin(gc, (cv2.GC_BGD, cv2.GC_PR_BGD)).any():
        raise HairMaskError("strokes cover the whole image: GrabCut needs background pixels")
    bgd, fgd = np.zeros((1, 65), np.float64), np.zeros((1, 65), np.float64)
    cv2.setRNGSeed(0)  # GrabCut's GMM initialisation (k-means) draws from OpenCV's RNG
    cv2.grabCut(small, gc, None, bgd, fgd, int(iterations), cv2.GC_INIT_WITH_MASK)
    return (gc == cv2.GC_FGD) | (gc == cv2.GC_PR_FGD)


# --------------------------------------------------------------------------------------------
# Pose-aware seeds: the posed standard head says where face, clothes and scalp are
# --------------------------------------------------------------------------------------------

#: Lengths below are in head units: the standard head's vertex-to-chin height (about 230 mm)
#: at the camera's scale, so they follow the subject's size in the photo.
#: Hair may lie at most this far outside the projected head-and-neck silhouette (the volume of
#: an afro is ~0.4) ...
HAIR_REACH = 0.5
#: ... or below it in the head's down direction (long hair down the back and chest).
HAIR_REACH_DOWN = 1.6
#: Probable hair: a band this wide outside the outline of the head above the ears.
HAIR_BAND = 0.06
#: The face (definite background) is the polygon of the iBUG jaw contour (points 0-16) closed
#: along the brows (17-26) lowered by ``FACE_BELOW_BROWS_MM`` (a fringe may reach the brows),
#: shrunk by ``FACE_SHRINK``.
FACE_SHRINK = 0.03
FACE_BELOW_BROWS_MM = 8.0
#: Clothes (definite background): a strip below the chin on the plane z = ``CLOTHES_Z_MM``
#: from ``CLOTHES_GAP`` to ``CLOTHES_END`` below the chin, its half-width at both ends (the
#: throat and the top of the chest; long hair hangs beside it, or behind it in a photo).
CLOTHES_HALF_WIDTH = (0.13, 0.2)
CLOTHES_GAP = 0.12
CLOTHES_END = 0.45
CLOTHES_Z_MM = 40.0
#: Head triangles whose three vertices lie above this frame-H height (mm, about the ears'
#: centre and iBUG points 1 and 15) form the upper head, whose outline gets the hair band.
EAR_LEVEL_Y_MM = 0.0
#: Probable hair on the visible scalp only this far inside its edge (the hairline, where thin
#: or pulled-back hair shows skin).
HAIRLINE_MARGIN = 0.04
#: Definite hair: the strokes drawn this wide (px at work resolution); probable hair on a
#: ``STROKE_WIDTH_PX`` band around them (strokes drawn near the hair's edge stray onto skin).
POSE_STROKE_WIDTH_PX = 1
#: RGB histogram bins per channel of :func:`_colour_vote`.
COLOUR_BINS = 16
#: Holes in the GrabCut result smaller than this (head units squared) are filled.
MAX_HOLE = 0.02


def _check_head(head: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    try:
        v = np.asarray(head.vertices, dtype=np.float64)
        f = np.asarray(head.faces, dtype=np.int64)
        lm = np.asarray(head.landmarks, dtype=np.float64)
        scalp = np.asarray(head.scalp_faces, dtype=bool)
    except AttributeError as exc:
        raise HairMaskError(f"head needs vertices, faces, landmarks, scalp_faces: {exc}") from exc
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise HairMaskError(f"head mesh must be (V, 3) mm and (F, 3) int, got {v.shape} {f.shape}")
    if lm.shape != (68, 3) or scalp.shape != (len(f),):
        raise HairMaskError(f"head landmarks must be (68, 3), scalp_faces (F,): {lm.shape}")
    if f.min() < 0 or f.max() >= len(v) or not np.all(np.isfinite(v)):
        raise HairMaskError("head mesh has out-of-range face indices or non-finite vertices")
    return v, f, lm, scalp


class _Posed:
    """The camera at work resolution: frame-H mm -> work px, and the head unit in work px."""

    def __init__(self, camera: Camera, scale: float, shape: tuple[int, int], head_mm: float):
        self.camera, self.scale, self.shape = camera, scale, shape
        depth = float(camera.to_camera(np.zeros(3))[2])
        px_per_mm = float(np.asarray(camera.px_per_mm(depth)).reshape(-1)[0]) * scale
        self.px_per_mm = px_per_mm
        self.unit = head_mm * px_per_mm

    def uv(self, points: np.ndarray) -> np.ndarray:
        uv, _ = self.camera.project(np.asarray(points, dtype=np.float64))
        return (uv + 0.5) * self.scale - 0.5

    def fill(self, polygons: np.ndarray) -> np.ndarray:
        """(P, k, 2) work px polygons -> (h, w) bool of their union (non-finite ones skipped)."""
        out = np.zeros(self.shape, np.uint8)
        p = polygons[np.all(np.isfinite(polygons), axis=(1, 2))]
        # One call per polygon: cv2.fillPoly with several polygons fills by parity, so pixels
        # that an even number of overlapping triangles cover would stay empty.
        pts = np.round(p * (1 << _SHIFT)).astype(np.int32)
        if len(pts) == 1:
            cv2.fillPoly(out, [pts[0]], 1, cv2.LINE_8, _SHIFT)  # any simple polygon
        for q in pts if len(pts) > 1 else ():
            cv2.fillConvexPoly(out, q, 1, cv2.LINE_8, _SHIFT)
        return out.astype(bool)


def _grow(mask: np.ndarray, radius_px: float) -> np.ndarray:
    """Dilate by a disk of ``radius_px`` (through a distance transform; any size is cheap)."""
    if radius_px <= 0:
        return mask.copy()
    dist = cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)
    return dist <= radius_px


def _shrink(mask: np.ndarray, radius_px: float) -> np.ndarray:
    return ~_grow(~mask, radius_px)


def _sweep(mask: np.ndarray, step: np.ndarray, count: int) -> np.ndarray:
    """Union of ``mask`` translated by 0, 1, ..., count times ``step`` (2,) px."""
    out = mask.copy()
    src = mask.astype(np.uint8)
    h, w = mask.shape
    for k in range(1, count + 1):
        m = np.float32([[1, 0, k * step[0]], [0, 1, k * step[1]]])
        out |= cv2.warpAffine(src, m, (w, h), flags=cv2.INTER_NEAREST).astype(bool)
    return out


def _regions(posed: _Posed, v, f, lm, scalp) -> dict[str, np.ndarray]:
    """Work-resolution region masks of the posed head (see :func:`pose_hair_mask`)."""
    uv = posed.uv(v)
    tri = uv[f]
    area = (tri[:, 1, 0] - tri[:, 0, 0]) * (tri[:, 2, 1] - tri[:, 0, 1]) - (
        tri[:, 1, 1] - tri[:, 0, 1]
    ) * (tri[:, 2, 0] - tri[:, 0, 0])
    front = area < 0  # outward winding: front faces are clockwise on screen (v down)
    unit = posed.unit
    silhouette = posed.fill(tri)
    upper = posed.fill(tri[np.all(v[f][:, :, 1] > EAR_LEVEL_Y_MM, axis=1)])
    scalp_seen = _shrink(posed.fill(tri[scalp & front]), HAIRLINE_MARGIN * unit)
    outline = np.vstack([lm[0:17], lm[26:16:-1] - [0.0, FACE_BELOW_BROWS_MM, 0.0]])
    face = _shrink(posed.fill(posed.uv(outline)[None]), FACE_SHRINK * unit)
    chin = lm[8]
    down = posed.uv(chin - [0.0, 1.0, 0.0]) - posed.uv(chin)  # px per mm down
    down = down / max(np.linalg.norm(down), 1e-9)
    steps = max(1, int(np.ceil(HAIR_REACH_DOWN * unit / 8.0)))
    swept = _sweep(silhouette, down * HAIR_REACH_DOWN * unit / steps, steps)
    allowed = _grow(swept, HAIR_REACH * unit)
    head_mm = unit / posed.px_per_mm
    y0, y1 = chin[1] - CLOTHES_GAP * head_mm, chin[1] - CLOTHES_END * head_mm
    w0, w1 = (c * head_mm for c in CLOTHES_HALF_WIDTH)
    quad = np.array([[-w0, y0, CLOTHES_Z_MM], [w0, y0, CLOTHES_Z_MM],
                     [w1, y1, CLOTHES_Z_MM], [-w1, y1, CLOTHES_Z_MM]])
    clothes = posed.fill(posed.uv(quad)[None])
    band = _grow(upper, HAIR_BAND * unit) & ~silhouette
    h, w = posed.shape
    vv, uu = np.mgrid[0:h, 0:w]
    chin_uv = posed.uv(chin)
    below_chin = (uu - chin_uv[0]) * down[0] + (vv - chin_uv[1]) * down[1] > 0
    return {"below_chin": below_chin, "scalp": scalp_seen, "band": band, "face": face,
            "clothes": clothes, "allowed": allowed}


def _pose_seeds(shape, lines, scale, regions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Definite-hair, probable-hair and definite-background masks from the posed head."""
    fg = _stroke_mask(shape, lines, scale, POSE_STROKE_WIDTH_PX)
    near_strokes = _stroke_mask(shape, lines, scale)
    allowed = regions["allowed"] | near_strokes
    skin = regions["face"] | regions["clothes"]
    pr_fg = (regions["scalp"] | regions["band"] | near_strokes) & allowed & ~skin
    bg = _border(shape) & ~(pr_fg | near_strokes | regions["below_chin"])
    bg |= ~allowed | skin
    return fg, pr_fg, bg & ~fg


def _colour_vote(small: np.ndarray, fg: np.ndarray, bg: np.ndarray) -> np.ndarray:
    """(h, w) bool: colours likelier among the stroke pixels than among the definite
    background, by smoothed ``COLOUR_BINS``-per-channel RGB histograms (a quick naive
    Bayes test that keeps skin and backdrop out of GrabCut's initial hair colour model)."""
    q = (small.astype(np.int32) * COLOUR_BINS) // 256
    idx = (q[..., 0] * COLOUR_BINS + q[..., 1]) * COLOUR_BINS + q[..., 2]
    n = COLOUR_BINS**3

    def density(where):
        hist = np.bincount(idx[where], minlength=n).astype(np.float64).reshape((COLOUR_BINS,) * 3)
        hist = ndimage.gaussian_filter(hist, 1.0, mode="constant")
        return hist.reshape(-1) / max(hist.sum(), 1e-12)

    return density(fg)[idx] > density(bg)[idx]


def _border(shape: tuple[int, int]) -> np.ndarray:
    h, w = shape
    bg = np.zeros((h, w), bool)
    b = max(2, round(BORDER_FRACTION * max(h, w)))
    bg[:b], bg[-b:], bg[:, :b], bg[:, -b:] = True, True, True, True
    return bg


def _fill_small_holes(hair: np.ndarray, max_area_px: float) -> np.ndarray:
    holes = ndimage.binary_fill_holes(hair) & ~hair
    n, labels, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), 8)
    small = stats[:, cv2.CC_STAT_AREA] <= max_area_px
    small[0] = False
    return hair | small[labels]


def pose_hair_mask(
    image_rgb: Any,
    strokes: Any,
    camera: Camera,
    head: Any,
    iterations: int = 5,
) -> np.ndarray:
    """Automatic hair mask from the head pose and the strokes (OpenCV GrabCut).

    The standard head, projected with ``camera``, seeds GrabCut (``cv2.grabCut`` in mask
    mode). Lengths are in head units (the head's vertex-to-chin height at the camera's scale):

    * definite hair: the stroke polylines, ``POSE_STROKE_WIDTH_PX`` wide;
    * probable hair: a ``STROKE_WIDTH_PX`` band around the strokes, the visible
      (front-facing) scalp triangles shrunk by ``HAIRLINE_MARGIN``, and a band ``HAIR_BAND``
      wide outside the outline of the head above the ears (``EAR_LEVEL_Y_MM``); of these,
      only pixels whose colour is likelier among the strokes than among the definite
      background (:func:`_colour_vote`), so skin and backdrop do not start as hair;
    * definite background: the face (jaw contour closed below the brows, ``FACE_*``), the
      clothes (a strip below the chin, ``CLOTHES_*``), the image border above the chin
      (``BORDER_FRACTION``; not in the probable hair: hair cropped by the frame below the chin
      stays possible) and everything the pose rules out: farther than ``HAIR_REACH`` from the
      head-and-neck silhouette swept ``HAIR_REACH_DOWN`` down the head's vertical (next to a
      stroke is always allowed);
    * probable background: the rest.

    The result keeps the components touching the strokes or the probable scalp hair, fills
    holes smaller than ``MAX_HOLE`` and closes lightly (definite background stays background);
    like :func:`grabcut_hair_mask` it runs at long side <= ``WORK_LONG_SIDE_PX`` and is
    upsampled with a guided filter. Deterministic.

    Measured (tests/test_hair_mask_pose.py): IoU 0.90-0.95 against the exact masks of rendered
    bob, long, afro, half-up and curly styles at yaw -25 to 25 degrees; lower (0.70-0.83) on
    tight ponytails, crew cuts and pixies, whose small masks are mostly wispy edge, and on
    shoulder-length hair at yaw 35 (skin of the turned face taken for hair).

    Parameters
    ----------
    image_rgb : (H, W, 3) uint8, or float in [0, 1]; the camera's image size.
    strokes : sequence of (m, 2) px polylines drawn inside the hair (at least one).
    camera : the head pose (frame H -> photo px), e.g. HeadPose's.
    head : the standard head (``vertices`` (V, 3) mm, ``faces`` (F, 3) with outward winding,
        ``landmarks`` (68, 3) mm in iBUG order, ``scalp_faces`` (F,) bool): a ``StandardHead``.
    iterations : GrabCut iterations (>= 1).

    Returns
    -------
    (H, W) bool, True = hair.
    """
    img, lines, small, scale = _prepare(image_rgb, strokes, iterations)
    H, W = img.shape[:2]
    if (camera.width, camera.height) != (W, H):
        raise HairMaskError(f"camera image size {camera.width}x{camera.height} != photo {W}x{H}")
    v, f, lm, scalp = _check_head(head)
    posed = _Posed(camera, scale, small.shape[:2], float(v[:, 1].max() - lm[8, 1]))
    regions = _regions(posed, v, f, lm, scalp)
    fg, pr_fg, bg = _pose_seeds(small.shape[:2], lines, scale, regions)
    pr_fg &= _colour_vote(small, fg, bg)
    hair = _grabcut(small, fg, pr_fg, bg, iterations)
    hair = _keep_stroke_components(hair, fg | (pr_fg & ~regions["band"]))
    hair = _fill_small_holes(hair, MAX_HOLE * posed.unit**2)
    hair = cv2.morphologyEx(hair.astype(np.uint8), cv2.MORPH_CLOSE, _disk(CLOSE_RADIUS_PX))
    hair = hair.astype(bool) & ~bg
    return _upsample(hair, img) if scale < 1.0 else hair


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
        raise HairMaskError(f"mask shape {m.shape} != image (H, W) {img.shape[:2]}")
    m = m.astype(bool)
    out = img.copy()
    tint = np.asarray(color, dtype=np.float32)
    out[m] = np.round((1.0 - alpha) * out[m] + alpha * tint).astype(np.uint8)
    contours, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    thickness = max(1, round(max(img.shape[:2]) / 500))
    cv2.drawContours(out, contours, -1, tuple(int(c) for c in color), thickness, cv2.LINE_AA)
    return out
