"""Cheap strand pictures for the editor (OpenCV polylines, no VTK): the strands projected
through the photo's camera onto a transparent layer, and orthographic side and back views
over the database's head.

A view is an orthographic projection of frame H (mm, y up, the face towards +z): ``side``
looks at the head's right side (from -x, so +z points right in the image), ``back`` from
behind (-z). Occlusion is approximate, as a preview needs: the strand points farther than
the head's centre are drawn first, then the head (shaded once per view and kept), then the
nearer points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Image axes per view: (right, down, towards the viewer) as frame-H directions.
VIEWS = {
    "front": (np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, 0, 1.0])),
    "side": (np.array([0, 0, 1.0]), np.array([0, -1.0, 0]), np.array([-1.0, 0, 0])),
    "back": (np.array([-1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, 0, -1.0])),
}
#: Background of the side and back views (sRGB).
BACKGROUND = (244, 244, 244)
#: Half the visible width of a view (mm): the head and a shoulder-length style fit.
HALF_WIDTH_MM = 190.0
#: Room above the crown in the side and back views (mm).
TOP_MARGIN_MM = 45.0
_SHIFT = 4  # sub-pixel bits of cv2's anti-aliased polylines


def srgb8(colors_linear: np.ndarray) -> np.ndarray:
    """(N, 3) linear RGB in [0, 1] -> (N, 3) uint8 sRGB."""
    from hairgraph.image_io import linear_to_srgb

    return np.round(255 * linear_to_srgb(np.clip(colors_linear, 0, 1))).astype(np.uint8)


def _polylines(out: np.ndarray, uv: np.ndarray, keep: np.ndarray, colors: np.ndarray) -> None:
    """Draw the runs of consecutive kept points of strands ``uv`` (S, n, 2) px, one colour per
    strand (S, 3) uint8, one cv2 call per colour."""
    import cv2

    s, n = keep.shape
    ok = keep & np.isfinite(uv).all(axis=2) & (np.abs(uv) < 1e5).all(axis=2)
    # Segment j joins points j and j + 1; a False column keeps runs from crossing strands.
    seg = np.c_[ok[:, 1:] & ok[:, :-1], np.zeros(s, bool)].reshape(-1)
    edge = np.diff(np.r_[False, seg, False].astype(np.int8))
    starts, stops = np.flatnonzero(edge == 1), np.flatnonzero(edge == -1)  # stops exclusive
    if starts.size == 0:
        return
    strand, first = np.divmod(starts, n)
    count = stops - starts + 1  # points in the run
    fix = np.round(np.nan_to_num(uv) * (1 << _SHIFT)).astype(np.int32)
    keys = colors[strand].astype(np.int64) @ np.array([1 << 16, 1 << 8, 1])
    extra = (255,) * (out.shape[2] - 3)
    for key in np.unique(keys):
        pick = np.flatnonzero(keys == key).tolist()
        polys = [fix[strand[i], first[i]:first[i] + count[i]] for i in pick]
        color = tuple(int(c) for c in colors[strand[pick[0]]]) + extra
        cv2.polylines(out, polys, False, color, 1, cv2.LINE_AA, _SHIFT)


def strands_layer(camera, points: np.ndarray, valid: np.ndarray,
                  colors: np.ndarray) -> np.ndarray:
    """The strands projected through ``camera`` on a transparent layer of its image size.

    Parameters
    ----------
    camera : the photo's camera.
    points : (S, n, 3) float, mm.   valid : (S,) bool.   colors : (S, 3) uint8 sRGB.

    Returns
    -------
    (H, W, 4) uint8 RGBA.
    """
    w, h = camera.image_size
    out = np.zeros((h, w, 4), np.uint8)
    if len(points):
        uv = camera.project(points.reshape(-1, 3))[0].reshape(points.shape[:2] + (2,))
        _polylines(out, uv, np.repeat(valid[:, None], points.shape[1], axis=1), colors)
    return out


@dataclass(eq=False)
class HeadViews:
    """The database's head shaded once per view, at one image size.

    Parameters
    ----------
    vertices : (V, 3) mm.   faces : (F, 3) int.   size : image side (px).
    """

    vertices: np.ndarray
    faces: np.ndarray
    size: int = 384

    def __post_init__(self) -> None:
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        self.center = 0.5 * (lo + hi)
        self.center[1] = hi[1] + TOP_MARGIN_MM - HALF_WIDTH_MM  # the crown near the top
        self.scale = 0.5 * self.size / HALF_WIDTH_MM
        self._cache: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def to_image(self, x: np.ndarray, view: str) -> tuple[np.ndarray, np.ndarray]:
        """Points (..., 3) mm -> image (..., 2) px and depth towards the viewer (..., ) mm
        relative to the head's centre."""
        right, down, toward = VIEWS[view]
        d = x - self.center
        uv = np.stack([d @ right, d @ down], axis=-1) * self.scale + 0.5 * self.size
        return uv, d @ toward

    def head(self, view: str) -> tuple[np.ndarray, np.ndarray]:
        """(size, size, 3) uint8 shaded head over the background, and its (size, size) mask."""
        if view not in self._cache:
            self._cache[view] = self._shade(view)
        return self._cache[view]

    def _shade(self, view: str) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        uv, depth = self.to_image(self.vertices, view)
        tri = self.vertices[self.faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
        facing = normal @ VIEWS[view][2]
        order = np.argsort(depth[self.faces].mean(axis=1))  # far first (painter's)
        order = order[facing[order] > 0]
        shade = (120 + 110 * facing[order]).astype(int)
        img = np.full((self.size, self.size, 3), BACKGROUND, np.uint8)
        mask = np.zeros((self.size, self.size), np.uint8)
        pts = np.round(uv[self.faces[order]] * (1 << _SHIFT)).astype(np.int32)
        for poly, g in zip(pts, shade.tolist(), strict=True):
            cv2.fillConvexPoly(img, poly, (g, int(g * 0.93), int(g * 0.86)), cv2.LINE_AA,
                               _SHIFT)
            cv2.fillConvexPoly(mask, poly, 255, cv2.LINE_8, _SHIFT)
        return img, mask > 0

    def render(self, view: str, points: np.ndarray, valid: np.ndarray,
               colors: np.ndarray) -> np.ndarray:
        """(size, size, 3) uint8: strands (S, n, 3) mm coloured (S, 3) uint8 over the head."""
        head, mask = self.head(view)
        out = np.full_like(head, BACKGROUND)
        if len(points) == 0:
            return head.copy()
        uv, depth = self.to_image(points, view)
        keep = valid[:, None] & np.ones(points.shape[:2], bool)
        _polylines(out, uv, keep & (depth <= 0), colors)
        out[mask] = head[mask]
        _polylines(out, uv, keep & (depth > 0), colors)
        return out


def encode_png(image: np.ndarray) -> bytes:
    """PNG bytes of an RGB or RGBA uint8 image (fast compression: previews are transient)."""
    import cv2

    code = cv2.COLOR_RGBA2BGRA if image.shape[2] == 4 else cv2.COLOR_RGB2BGR
    ok, buf = cv2.imencode(".png", cv2.cvtColor(image, code), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()
