"""Label colours shared by the USD writer (``displayColor``) and the preview renderer.

One fixed colour per integer label (e.g. a strand's ``exampleId``), so a database example keeps
its colour in every layer and every render, as in the paper's Figure 3c.
"""

from __future__ import annotations

import numpy as np

#: 20 hand-picked, mutually distinct colours (Tableau 10 without grey, then Kelly's colours of
#: maximum contrast), linear RGB in [0, 1]. Label ``i`` gets ``PALETTE[i]`` for ``i < 20``.
PALETTE = np.array(
    [
        (0.122, 0.467, 0.706),  # blue
        (1.000, 0.498, 0.055),  # orange
        (0.173, 0.627, 0.173),  # green
        (0.839, 0.153, 0.157),  # red
        (0.580, 0.404, 0.741),  # purple
        (0.549, 0.337, 0.294),  # brown
        (0.890, 0.467, 0.761),  # pink
        (0.737, 0.741, 0.133),  # olive
        (0.090, 0.745, 0.812),  # cyan
        (1.000, 0.702, 0.000),  # vivid yellow
        (0.502, 0.243, 0.459),  # strong purple
        (0.651, 0.741, 0.843),  # very light blue
        (0.000, 0.490, 0.204),  # vivid green
        (0.965, 0.463, 0.557),  # purplish pink
        (0.000, 0.325, 0.541),  # strong blue
        (0.325, 0.216, 0.478),  # strong violet
        (0.702, 0.157, 0.318),  # purplish red
        (0.576, 0.667, 0.000),  # yellowish green
        (0.498, 0.094, 0.051),  # reddish brown
        (0.808, 0.635, 0.384),  # greyish yellow
    ],
    dtype=np.float32,
)

#: Colour of strands without a label (and of negative labels): a neutral grey.
UNLABELLED = np.array((0.5, 0.5, 0.5), dtype=np.float32)

#: A plain brown hair colour, for strands shown without any label.
HAIR_COLOR = np.array((0.36, 0.23, 0.13), dtype=np.float32)

_GOLDEN = 0.6180339887498949


def _hsv_to_rgb(h: np.ndarray, s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(N,) hue, saturation, value in [0, 1] -> (N, 3) float32 RGB."""
    i = np.floor(h * 6.0).astype(np.int64) % 6
    f = h * 6.0 - np.floor(h * 6.0)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = np.stack(
        [
            np.stack([v, t, p], -1),
            np.stack([q, v, p], -1),
            np.stack([p, v, t], -1),
            np.stack([p, q, v], -1),
            np.stack([t, p, v], -1),
            np.stack([v, p, q], -1),
        ],
        axis=1,
    )
    return table[np.arange(h.shape[0]), i].astype(np.float32)


def label_colors(labels: np.ndarray) -> np.ndarray:
    """One deterministic colour per integer label.

    Parameters
    ----------
    labels : (S,) int
        Labels such as ``exampleId``. Labels 0..19 use :data:`PALETTE`; larger labels get
        golden-ratio-spaced hues; negative labels get :data:`UNLABELLED` grey.

    Returns
    -------
    (S, 3) float32 RGB in [0, 1]; equal labels give equal colours.
    """
    labels = np.asarray(labels).reshape(-1).astype(np.int64)
    out = np.empty((labels.shape[0], 3), dtype=np.float32)
    n = PALETTE.shape[0]
    small = (labels >= 0) & (labels < n)
    out[small] = PALETTE[labels[small]]
    big = labels >= n
    if big.any():
        k = labels[big].astype(np.float64)
        hue = (k * _GOLDEN) % 1.0
        sat = 0.55 + 0.35 * ((k * 0.37) % 1.0)
        val = 0.65 + 0.3 * ((k * 0.71) % 1.0)
        out[big] = _hsv_to_rgb(hue, sat, val)
    out[labels < 0] = UNLABELLED
    return out
