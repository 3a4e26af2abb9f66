"""Strand samples hidden behind the head, left out of retrieval's Eq. 1 (ALGORITHMS §3.3).

§3.3 notes that Eq. 1 has no visibility: a strand on the far side of the head projects over
the visible hair, and a stroke drawn there can match it. Seen from the side, an example with
one side shaved and the other long then explains strokes drawn on a bob by the long side's
strands behind the head, and the combination keeps almost no hair on the visible side.

A sample is *hidden* when it projects inside the image at a camera depth more than ``eps``
behind the head's depth buffer there (the depth test of §2.4, rounded to the nearest pixel).
Samples outside the image are kept (strokes may leave the image, §3.2). Hair hidden by other
hair is not modelled: only the head occludes.

:func:`hide_occluded_samples` replaces each hidden sample by a visible sample of the same
strand (the nearest one before it, else the first one after it). Eq. 1's ``min_j`` then runs
over the visible samples exactly, since a repeated sample cannot lower a minimum, and the
retrieval's boxes, grids and bounds need no other change. A strand with no visible sample
is reported, so the caller can mark it invalid. (The direction-aware variant of §3.3, off by
default, is not exact in the same way: its tangents next to and at a replaced sample are
those of the repeated positions.)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

#: Depth tolerance of the test (mm): samples on the head's surface count as visible (§2.4).
HIDDEN_TOLERANCE_MM = 2.0


def hidden_samples(uv: np.ndarray, depth: np.ndarray, zbuf: np.ndarray,
                   eps: float = HIDDEN_TOLERANCE_MM) -> np.ndarray:
    """Which samples the head hides.

    Parameters
    ----------
    uv : (..., 2) float px, projected samples (NaN where the projection failed).
    depth : (...) float mm, their camera depths.
    zbuf : (H, W) float32 mm, the head's depth buffer (``inf`` where no head).
    eps : mm, depth tolerance.

    Returns
    -------
    (...) bool: inside the image and more than ``eps`` behind ``zbuf``.
    """
    h, w = zbuf.shape
    with np.errstate(invalid="ignore"):
        iu, iv = np.rint(uv[..., 0]), np.rint(uv[..., 1])
        inside = (iu >= 0) & (iu < w) & (iv >= 0) & (iv < h)
    iu = np.where(inside, iu, 0).astype(np.intp)
    iv = np.where(inside, iv, 0).astype(np.intp)
    with np.errstate(invalid="ignore"):
        return inside & (depth > zbuf[iv, iu] + eps)


def hide_occluded_samples(uv: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    """In place: every hidden sample of ``uv`` becomes a visible sample of its strand.

    Parameters
    ----------
    uv : (N, n, 2) float, px, strands root first; written in place.
    hidden : (N, n) bool, from :func:`hidden_samples`.

    Returns
    -------
    (N,) bool: strands with at least one visible sample (the others are left as they were).
    """
    seen = ~hidden.all(axis=1)
    rows = np.flatnonzero(hidden.any(axis=1) & seen)
    if rows.size == 0:
        return seen
    sub = hidden[rows]
    n = sub.shape[1]
    before = np.maximum.accumulate(np.where(sub, -1, np.arange(n)), axis=1)
    first = np.argmax(~sub, axis=1)
    source = np.where(before < 0, first[:, None], before)
    uv[rows] = np.take_along_axis(uv[rows], source[..., None], axis=1)
    return seen


@dataclass
class HeadOcclusion:
    """The head seen through one camera, as retrieval's occluder.

    Parameters
    ----------
    depth_buffer : zero-argument callable giving the (H, W) float32 mm depth buffer
        (e.g. ``lambda: head_depth_buffer(camera, vertices, faces)``); called once, on first
        use, so a re-cook that finds its projections stored never rasterises the head.
    eps : mm, depth tolerance.
    """

    depth_buffer: Callable[[], np.ndarray]
    eps: float = HIDDEN_TOLERANCE_MM
    _zbuf: np.ndarray | None = field(default=None, repr=False)

    @property
    def zbuf(self) -> np.ndarray:
        if self._zbuf is None:
            self._zbuf = np.asarray(self.depth_buffer(), dtype=np.float32)
        return self._zbuf

    def apply(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """In place on ``uv`` (N, n, 2) px with ``depth`` (N, n) mm: hidden samples replaced
        (:func:`hide_occluded_samples`); returns (N,) bool, strands with a visible sample."""
        return hide_occluded_samples(uv, hidden_samples(uv, depth, self.zbuf, self.eps))
