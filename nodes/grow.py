"""Grow: the combined hairstyle H_c, grown from the database's standard roots through a 3D
orientation field (ALGORITHMS §1.5 growth, §4.6)."""

from dataclasses import dataclass

from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param

#: Preview mode grows every PREVIEW_STRIDE-th standard root (about 2,000 of 10,000).
PREVIEW_STRIDE = 5
#: ALGORITHMS §1.5: a strand grows at most 5 % longer than its example's (L_max).
LENGTH_SLACK = 1.05
#: An own prefix (``own_strands: prefixes``) is kept when it holds at least this many samples.
MIN_PREFIX_SAMPLES = 2


class Grow(Node):
    """Grow strands from the database's standard roots through a 3D orientation field (H_c).

    The growth is the database build's own routine (:func:`hairgraph.hair.grow.grow_strands`:
    RK2 steps of 1 mm, the §1.5 stopping rules, the §4.6 nearest-corner fallback where
    interpolated vectors cancel), with the signed distance field of the database's head mesh
    keeping strands outside the head. With ``labels``, each strand's ``exampleId`` is the
    example of the label at its root (the nearest site voxel of the label volume), its
    ``labelId`` that label, and ``displayColor`` the example's colour; without, ``exampleId``
    is -1 and every strand gets the plain hair colour.

    Length (``length_limit: examples``, with labels): every example holds a strand on the same
    standard roots, so a strand grows at most 5 % longer than the strand its label's example
    has at its root. A combined field's hair volume is the examples' volumes diffused and
    blended, so without this limit a short cut's strands follow the field on along the
    shell, past the example's tips (on the fidelity benchmark's held-out crew cut, 29 mm
    strands against the example's 19.5 mm, and a 3D occupancy IoU of 0.73 instead of 0.82).

    Own strands (``own_strands: examples``, with labels): where every sample of the label's
    example's strand at a root lies in voxels labelled with that example (or off the sites,
    which it leaves only next to the scalp), the field along it is the example's own, and the
    strand is the example's, its exact integral curve, instead of a regrowth through the
    diffused field (:func:`hairgraph.hair.own_strands.runs_in_own_label`). With
    ``own_strands: prefixes`` (the default), a strand whose example's own strand crosses into
    another example's label is that own strand up to the last sample before it does (the
    field is the example's there too), and from there is grown on through the combined field
    along its last segment, within the strand's length limit (the turn and stopping rules of
    the growth counting from that segment); a prefix of fewer than 2 samples, or a strand
    whose example has no strand at the root, is grown from the root as before.
    """

    version = 6  # 6: the tails of own prefixes grown with the strands from the root
    resources = Resources(memory_mb=2048)
    inputs = [
        Input("field", "Field3D", "the orientation field and hair volume to grow through "
              "(Combine's combined field F_c, or one example's field)"),
        Input("database", "Database", "the database: its standard roots and head"),
        Input("labels", "Labels", "the combination's labels: each strand's exampleId and "
              "colour come from the label at its root", optional=True),
    ]
    outputs = [Output("hair", "Strands", "the grown strands, `samples` points each, with "
                      "exampleId, rootIndex and displayColor per strand")]
    params = [
        Param("samples", "int", default=100, minimum=2, maximum=1000, unit="points",
              doc="points per strand, uniform in arc length (the paper's n = 100)"),
        Param("max_length_mm", "float", default=1000.0, minimum=1.0, maximum=1000.0, unit="mm",
              doc="longest strand grown (L_max of ALGORITHMS §1.5, capped at 1000 mm)"),
        Param("length_limit", "enum", default="examples", choices=("examples", "fixed"),
              doc="examples: with labels, each strand at most 5 % longer than the strand its "
                  "label's example has at the same standard root, or than that example's "
                  "longest strand where it has none there (ALGORITHMS §1.5 L_max), and never "
                  "over max_length_mm; fixed: max_length_mm for every strand (also what "
                  "examples means without labels)"),
        Param("own_strands", "enum", default="prefixes",
              choices=("prefixes", "examples", "regrow"),
              doc="prefixes: with labels, a strand whose example's own strand at its root runs "
                  "through that example's labels all the way is that strand, and one whose "
                  "own strand leaves them is its part in them grown on through the field; "
                  "examples: the first rule only, the others grown through the field from the "
                  "root; regrow: every strand grown through the field (the paper's H_c)"),
        Param("preview", "bool", default=False,
              doc=f"grow every {PREVIEW_STRIDE}th standard root only (about 2,000 strands of "
                  "10,000), for the interactive mode"),
    ]

    def compute(self, ctx: Context) -> dict:
        import functools
        import time

        import numpy as np

        from hairgraph.hair.resample import fixed_strand_lengths
        from hairgraph.strands import Strands

        t0 = time.time()
        p = ctx.params
        db = ctx.inputs["database"]
        strands_of = functools.lru_cache(maxsize=None)(db.strands)  # lengths and own strands
        roots = db.roots()
        index = np.arange(len(roots.positions))
        if p["preview"]:
            index = index[::PREVIEW_STRIDE]
        ctx.progress(0.05, "head distance field")
        _, _, sdf = db.standard_geometry(ctx)  # the SDF the database's own regrowth used
        labels = ctx.inputs.get("labels")
        primvars = _strand_labels(labels, roots.positions[index])
        limit = p["max_length_mm"]
        by_length = labels is not None and p["length_limit"] == "examples"
        own = labels is not None and p["own_strands"] != "regrow"
        if by_length or own:  # both read the labels' examples' strands
            _check_examples(labels, db)
        if by_length:
            limit = example_length_limits(lambda e: fixed_strand_lengths(*strands_of(e)),
                                          primvars["exampleId"], index,
                                          p["max_length_mm"])
        ctx.progress(0.1, f"growing {index.size:,} strands")
        mode = p["own_strands"] if own else "regrow"
        owners = (None if not own else
                  LabelledRoots(labels.volume, labels.grid,
                                np.array([t.example_index for t in labels.table], np.int64),
                                strands_of, primvars["exampleId"], index))
        grown, kept, spliced = grow_hair(
            ctx.inputs["field"], roots.positions[index], roots.normals[index], limit,
            samples=p["samples"], sdf=sdf.sample, own_strands=mode, owners=owners)
        if not grown.valid.any():
            from hairgraph.errors import NodeFailure

            raise NodeFailure(f"no strand grew from the {index.size:,} roots: the field's hair "
                              "volume does not reach the scalp", field="inputs.field")
        ctx.progress(0.9, "writing")
        primvars["rootIndex"] = index.astype(np.int32)
        hair = Strands.from_fixed(grown.points, grown.valid, primvars=primvars,
                                  metadata={"grow": {"preview": bool(p["preview"])}})
        _write_report(ctx, grown, index.size, labels is not None, kept, spliced,
                      time.time() - t0)
        return {"hair": hair}


@dataclass(frozen=True)
class LabelledRoots:
    """Whose own strands the roots may keep: the label ``volume`` (label index, -1 off the
    sites) on ``grid``, each label's example ``label_example`` (K,), ``strands_of`` (``e ->
    (X (R, n, 3) mm, valid (R,))``, example e on the standard roots), each root's ``example``
    (R',) (-1: none) and its standard root ``index`` (R',)."""

    volume: object
    grid: object
    label_example: object
    strands_of: object
    example: object
    index: object


def grow_hair(field, positions, normals, limit, *, samples: int, sdf, step_mm: float = 1.0,
              own_strands: str = "regrow", owners: LabelledRoots | None = None):
    """Grow's strands (and the editor preview's): one per root ``positions`` (R', 3) mm with
    ``normals``, through ``field`` with head ``sdf``, each at most ``limit`` mm (a number or
    (R',)); with ``owners`` and ``own_strands`` ``examples`` or ``prefixes``, the examples'
    own strands and prefixes kept (:func:`grow_keeping_own_strands`), ``regrow``: all grown.
    Returns (GrownStrands, strands that are their own, own prefixes grown on)."""
    import numpy as np

    from hairgraph.hair.grow import MIN_LENGTH_MM, grow_strands

    limits = np.broadcast_to(np.asarray(limit, np.float64), (len(positions),))

    no_tails = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    def grow(rows, tails=None):
        # the tails in the same call: one step loop for both, which is most of their cost
        # when they are few (the editor's preview: 0.4 -> 0.25 s for 199 strands)
        t_points, t_dirs, t_limits = no_tails if tails is None else tails
        along = np.r_[np.zeros(len(rows), bool), np.ones(len(t_points), bool)]
        both = grow_strands(field, np.r_[positions[rows], t_points],
                            np.r_[normals[rows], t_dirs], samples=samples, step_mm=step_mm,
                            sdf=sdf, max_length_mm=np.r_[limits[rows], t_limits],
                            min_length_mm=np.where(along, 0.0, MIN_LENGTH_MM), start=along)
        return both.take(~along), (both.take(along) if tails is not None else None)

    if own_strands == "regrow" or owners is None:
        return grow(np.arange(len(positions)))[0], 0, 0
    o = owners
    return grow_keeping_own_strands(grow, samples, o.volume, o.grid, o.label_example,
                                    o.strands_of, o.example, o.index,
                                    own_strands == "prefixes", limits)


def grow_keeping_own_strands(grow, samples: int, volume, grid, label_example, strands_of,
                             example, index, prefixes: bool = False, limit=None):
    """The strands at roots ``index``: each whose example's own strand at its root runs in
    that example's labels all the way is that strand (resampled to ``samples``); with
    ``prefixes``, each other one whose example's own strand starts in them is that strand's
    part in them (its own prefix) grown on through the field from where it leaves; the rest
    are grown from the root. Only the rest and the tails are grown (growth is per strand, so
    a strand grows the same in any subset, to float32 rounding): most strands are their own
    (``own_strands: examples`` / ``prefixes``; also the editor's preview).

    Parameters
    ----------
    grow : ``(rows (T,) int, tails) -> (GrownStrands (T, samples), GrownStrands (U, samples)
        or None)``: the strands of those rows of ``index`` grown from the root and, with
        ``tails`` = (points (U, 3) mm, directions (U, 3), limits (U,) mm), strands grown on
        through the field from those points along those directions (``grow_strands(...,
        start="along")``, any length up to the limits), in one growth (``grow_hair``'s).
    samples : points per strand.
    volume, grid : the label volume (label index, -1 off the sites) and its grid.
    label_example : (K,) int, the example of each label.
    strands_of : ``e -> (X (R, n, 3) mm, valid (R,))``, example e on the standard roots
        (:meth:`hairgraph.database.Database.strands`).
    example : (R',) int, each strand's example (-1: none).  index : (R',) its standard root.
    prefixes : keep own prefixes and grow them on; False: strands that leave their label are
        grown from the root.
    limit : (R',) mm, each strand's length limit (Grow's), for the tails; with ``prefixes``.

    Returns
    -------
    (GrownStrands (R', samples), strands that are their own, strands of an own prefix and a
    grown tail).
    """
    import numpy as np

    from hairgraph.hair.grow import GrownStrands
    from hairgraph.hair.own_strands import own_label_prefix
    from hairgraph.hair.resample import fixed_strand_lengths, resample_fixed

    n = len(index)
    grown = GrownStrands(np.zeros((n, samples, 3), np.float32), np.zeros(n, bool),
                         np.zeros(n, np.float32), np.zeros(n, np.int8))
    from_root = np.ones(n, bool)
    kept = 0
    parts = []  # (rows of grown, their example's strands, prefix sample counts)
    for e in np.unique(example[example >= 0]):
        rows = np.flatnonzero(example == e)
        x, valid = strands_of(int(e))
        x, valid = x[index[rows]], valid[index[rows]]
        prefix, on_site = own_label_prefix(x, valid, np.full(rows.size, e), volume, grid,
                                           label_example)
        own = (prefix == x.shape[1]) & on_site
        if own.any():
            pts = x[own] if x.shape[1] == samples else resample_fixed(x[own], samples)
            target = rows[own]
            grown.points[target] = pts
            grown.valid[target] = True
            grown.length_mm[target] = fixed_strand_lengths(pts, np.ones(len(pts), bool))
            from_root[target] = False
            kept += int(own.sum())
        part = ~own & (prefix >= MIN_PREFIX_SAMPLES)
        if prefixes and part.any():
            parts.append((rows[part], x[part], prefix[part]))
            from_root[rows[part]] = False
    rows = np.flatnonzero(from_root)
    heads = _OwnPrefixes.of(parts, np.asarray(limit, np.float64)) if parts else None
    if rows.size == 0 and heads is None:
        return grown, kept, 0
    rest, tails = grow(rows, None if heads is None else heads.tail_starts)
    grown.points[rows], grown.valid[rows] = rest.points, rest.valid
    grown.length_mm[rows], grown.stop_reason[rows] = rest.length_mm, rest.stop_reason
    if heads is None:
        return grown, kept, 0
    heads.splice(grown, tails)
    return grown, kept, len(heads.rows)


@dataclass(eq=False)
class _OwnPrefixes:
    """Own prefixes to grow on: the strands ``rows`` (T,) of Grow's result, their own strands
    ``own`` (T, n, 3) float64 mm, the prefix sample counts ``k`` (T,), the prefixes' arc
    lengths ``head_mm`` (T,) and where their tails start: ``tail_starts`` = (last prefix
    samples (T, 3) mm, last segments' directions (T, 3), the rest of each strand's length
    limit (T,) mm)."""

    rows: object
    own: object
    k: object
    head_mm: object
    tail_starts: tuple

    @classmethod
    def of(cls, parts, limit) -> "_OwnPrefixes":
        """From [(rows (T,), own strands (T, n, 3), prefix sample counts (T,))] and the
        strands' length limits ``limit`` (R',) mm."""
        import numpy as np

        from hairgraph.hair.resample import arc_lengths

        rows = np.concatenate([p[0] for p in parts])
        k = np.concatenate([p[2] for p in parts])
        own = np.concatenate([p[1] for p in parts]).astype(np.float64)
        t = np.arange(len(rows))
        last, before = own[t, k - 1], own[t, k - 2]
        head_mm = np.take_along_axis(arc_lengths(own), (k - 1)[:, None], axis=1)[:, 0]
        return cls(rows, own, k, head_mm,
                   (last, last - before, np.maximum(limit[rows] - head_mm, 1e-3)))

    def splice(self, grown, tails) -> None:
        """Replace the strands ``rows`` of ``grown`` by their own prefix and their tail
        (``tails``, grown from ``tail_starts``), resampled to ``grown``'s samples."""
        import numpy as np

        from hairgraph.hair.resample import resample_ragged

        k, own, t = self.k, self.own, np.arange(len(self.rows))
        tail_n = np.where(tails.valid, tails.points.shape[1] - 1, 0)  # its first is `last`
        keep_own = np.arange(own.shape[1])[None, :] < k[:, None]
        keep_tail = np.arange(1, tails.points.shape[1])[None, :] <= tail_n[:, None]
        flat = np.concatenate([own[keep_own].reshape(-1, 3),
                               tails.points[:, 1:][keep_tail].reshape(-1, 3)])
        # row-major masks keep each strand's points together only strand by strand: interleave
        order = np.argsort(np.r_[np.repeat(t, k), np.repeat(t, tail_n)], kind="stable")
        pts = resample_ragged(flat[order], k + tail_n, grown.points.shape[1])
        grown.points[self.rows] = pts
        grown.valid[self.rows] = True
        grown.length_mm[self.rows] = self.head_mm + np.where(tails.valid, tails.length_mm, 0.0)
        grown.stop_reason[self.rows] = np.where(tails.valid, tails.stop_reason, 0)


def _check_examples(labels, db) -> None:
    """A NodeFailure on ``inputs.labels`` when a label names an example ``db`` lacks."""
    from hairgraph.errors import NodeFailure

    for t in labels.table:
        if not 0 <= t.example_index < len(db):
            raise NodeFailure(f"label {t.example!r} names example {t.example_index}, and the "
                              f"database {db.path} has {len(db)} (labels combined against "
                              "another database?)", field="inputs.labels")


def example_length_limits(lengths_of, example, index, cap_mm: float):
    """(R',) float64 mm: the longest each strand may grow (``length_limit: examples``).

    Parameters
    ----------
    lengths_of : ``e -> (R,) float64 mm``, example ``e``'s strand length at every standard
        root, 0 where it has none (:func:`hairgraph.hair.resample.fixed_strand_lengths` of
        :meth:`hairgraph.database.Database.strands`).
    example : (R',) int, the example of each strand's label (-1: none).
    index : (R',) int, each strand's standard root.
    cap_mm : the limit of every strand (Grow's ``max_length_mm``).

    Returns
    -------
    ``LENGTH_SLACK`` times the example's strand at the root, or times the example's longest
    strand where it has none at the root; ``cap_mm`` where there is no label; never above
    ``cap_mm``, and at least 1 um (grow_strands needs a positive limit; a strand that short
    is dropped as too short).
    """
    import numpy as np

    out = np.full(len(example), float(cap_mm))
    for e in np.unique(example[example >= 0]):
        own = example == e
        lengths = lengths_of(int(e))
        at_root = lengths[index[own]]
        longest = lengths.max() if lengths.size else 0.0
        out[own] = LENGTH_SLACK * np.where(at_root > 0, at_root, longest)
    return np.clip(out, 1e-3, float(cap_mm))


def _strand_labels(labels, positions) -> dict:
    """``exampleId``, ``labelId`` and ``displayColor`` (R,) for roots at ``positions (R, 3)``.

    The label of a root is the label of the nearest site voxel (by voxel index) of the label
    volume; without labels (or without any site) every strand is unlabelled (-1).
    """
    import numpy as np

    from hairgraph.palette import HAIR_COLOR, label_colors

    r = len(positions)
    label = None if labels is None else root_labels(labels.volume, labels.grid, positions)
    if label is None:
        return {"exampleId": np.full(r, -1, np.int32),
                "displayColor": np.broadcast_to(HAIR_COLOR, (r, 3)).copy()}
    example = np.array([t.example_index for t in labels.table], np.int32)[label]
    return {"exampleId": example, "labelId": label, "displayColor": label_colors(example)}


def root_labels(volume, grid, positions):
    """(R,) int32: the label of the site voxel (by voxel index) nearest each root at
    ``positions`` (R, 3) mm, in the label ``volume`` (label index, -1 off the sites) on
    ``grid``; None when the volume has no site. Grow's rule, shared with the editor's
    preview."""
    import numpy as np

    if not (volume >= 0).any():
        return None
    site = nearest_sites(volume >= 0, grid.world_to_index(positions))
    return volume[tuple(site.T)].astype(np.int32)


def nearest_sites(is_site, voxel, margin: int = 8):
    """(R, 3) int64 index of the site voxel nearest to each continuous voxel position.

    Parameters
    ----------
    is_site : (Nx, Ny, Nz) bool, with at least one True.
    voxel : (R, 3) float, continuous voxel coordinates (integers are voxel centres).
    margin : voxels around the roots searched first; roots farther than that from every
        site in the box are searched against all sites (the answer is exact either way).
    """
    import numpy as np
    from scipy.spatial import cKDTree

    shape = np.array(is_site.shape)
    out = np.clip(np.rint(voxel), 0, shape - 1).astype(np.int64)
    inside = np.all((voxel > -0.5) & (voxel < shape - 0.5), axis=1)
    todo = np.flatnonzero(~(inside & is_site[tuple(out.T)]))
    if todo.size == 0:
        return out
    lo = np.clip(np.floor(voxel[todo].min(axis=0)).astype(np.int64) - margin, 0, shape)
    hi = np.clip(np.ceil(voxel[todo].max(axis=0)).astype(np.int64) + margin + 1, 0, shape)
    box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
    sites = np.argwhere(is_site[box]) + lo
    dist = np.full(todo.size, np.inf)
    if len(sites):
        dist, k = cKDTree(sites).query(voxel[todo], k=1)
        out[todo[np.isfinite(dist)]] = sites[k[np.isfinite(dist)]]
    far = todo[dist > margin]
    if far.size:
        sites = np.argwhere(is_site)
        out[far] = sites[cKDTree(sites).query(voxel[far], k=1)[1]]
    return out


def _write_report(ctx: Context, grown, attempted: int, labelled: bool, own: int,
                  spliced: int, seconds: float) -> None:
    import json

    import numpy as np

    from hairgraph.hair import grow as g

    reasons = {"occupancy": g.STOP_OCCUPANCY, "grid": g.STOP_GRID, "length": g.STOP_LENGTH,
               "head": g.STOP_HEAD, "turn": g.STOP_TURN, "weak_field": g.STOP_WEAK}
    lengths = grown.length_mm[grown.valid]
    report = {
        "strands_grown": int(attempted),
        "valid": int(grown.valid.sum()),
        "mean_length_mm": float(lengths.mean()) if lengths.size else 0.0,
        "max_length_mm": float(lengths.max()) if lengths.size else 0.0,
        "stop_reasons": {k: int(np.sum(grown.stop_reason == v)) for k, v in reasons.items()},
        "labelled": labelled,
        "own_strands_kept": int(own),
        "own_prefixes_grown_on": int(spliced),
        "seconds": round(seconds, 3),
    }
    ctx.extra_file("report.json").write_text(json.dumps(report, indent=1) + "\n")
