"""Which grown strands may be their example's own strand (Grow's ``own_strands: examples``).

Where a combination labels every voxel along an example's strand with that example, the
combined field there *is* the example's field, and the example's strand is that field's exact
integral curve. Regrowing it through the field (2 mm trilinear samples of a diffused
volume, RK2 steps of 1 mm) can only lose detail: on the fidelity benchmark the regrown
structure ordered depth 0.13 points worse than the single nearest example it was grown from.
The same holds for the part of a strand up to where it first leaves its example's labels
(:func:`own_label_prefix`): Grow keeps that prefix and grows the rest on through the field.
"""

from __future__ import annotations

import numpy as np

from hairgraph.hair.grid import Grid


def own_label_prefix(points: np.ndarray, valid: np.ndarray, example: np.ndarray,
                     volume: np.ndarray, grid: Grid, label_example: np.ndarray) -> np.ndarray:
    """How far each strand runs in its example's labels: (prefix (R,) int64, the number of
    its leading samples that do; on_site (R,) bool, whether one of those is on a site).

    Parameters
    ----------
    points : (R, n, 3) float, mm: each strand's candidate (its example's strand at its root).
    valid : (R,) bool, False where the example has no strand at that root.
    example : (R,) int, each strand's example (-1: none; prefix 0).
    volume : (Nx, Ny, Nz) int, the label volume on ``grid``: a label index, -1 off the sites.
    grid : the label volume's grid.
    label_example : (K,) int, the example of each label.

    A sample counts in the voxel nearest to it (the label volume is piecewise constant). A
    sample off the sites is in no label and decides nothing: the sites are the combined hair
    volume outside the head, and an example's strand leaves them only next to the scalp (its
    root's nearest voxel is inside the head for about half of the roots). The prefix ends at
    the first sample on a site of another example's label, or off the grid (n when there is
    none); an invalid strand's prefix is 0.
    """
    valid = np.asarray(valid, bool) & (np.asarray(example) >= 0)
    n = np.asarray(points).shape[1]
    prefix = np.zeros(len(valid), np.int64)
    on_site = np.zeros(len(valid), bool)
    rows = np.flatnonzero(valid)
    if rows.size == 0:
        return prefix, on_site
    voxel = np.rint(grid.world_to_index(points[rows])).astype(np.int64)  # (R', n, 3)
    shape = np.array(volume.shape)
    inside = np.all((voxel >= 0) & (voxel < shape), axis=-1)
    label = np.full(inside.shape, -1, np.int64)
    label[inside] = volume[tuple(voxel[inside].T)]
    site = label >= 0
    owner = np.asarray(label_example)[np.maximum(label, 0)]
    ok = inside & ((owner == np.asarray(example)[rows, None]) | ~site)
    prefix[rows] = np.where(ok.all(axis=1), n, np.argmin(ok, axis=1))
    on_site[rows] = (site & (np.arange(n) < prefix[rows, None])).any(axis=1)
    return prefix, on_site


def runs_in_own_label(points: np.ndarray, valid: np.ndarray, example: np.ndarray,
                      volume: np.ndarray, grid: Grid, label_example: np.ndarray) -> np.ndarray:
    """(R,) bool: the strands whose every sample on the sites lies in a voxel labelled with
    their example, and at least one sample is on a site (arguments and counting rules as in
    :func:`own_label_prefix`: a strand is kept when its prefix is all of it)."""
    prefix, on_site = own_label_prefix(points, valid, example, volume, grid, label_example)
    return (prefix == np.asarray(points).shape[1]) & on_site
