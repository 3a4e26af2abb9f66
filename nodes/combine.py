"""Combine: the retrieved examples merged into one directed 3D field by the multi-label MRF
of Eq. 3-5 (ALGORITHMS §4), solved coarse-to-fine; the solver is
:func:`hairgraph.hair.combine.combine_fields`, this node gathers its inputs and reports.

* **Labels (§4.1).** One label per stroke: the (example, strand) the stroke retrieved. Two
  strokes that retrieved the same example stay separate labels (with their own strands for
  the data term); they share the example's field in memory.
* **Common grid.** Every example's field lives on its own box of the database lattice
  (corners on multiples of ``coarse_factor x grid_mm``, symmetric about x = 0; mirrored
  examples are flipped on load), so the fields are pasted without resampling into the union
  of the boxes: the database grid (2 mm), or its 8 mm preview lattice with ``preview``.
* **Data term (Eq. 4).** Distance to the label's strand, ``Database.strands(example)`` at the
  retrieved root index (the database's ``samples`` points, 100 by default).
* **Head interior.** Removed from the sites: the voxel centres where the signed distance of
  the head the database was built with is negative: its SDF comes from
  :meth:`hairgraph.database.Database.standard_geometry` (the memo piece the build made, or
  rebuilt from the recorded root count, seed and custom head); it is the head the database
  stores as ``head.usdc``.
* **Schedule (§4.5).** The coarse level is the database's preview grid (block factor
  ``coarse_factor``, 4: 8 mm), then a band of ``band`` coarse voxels around the coarse label
  boundaries is re-solved at 2 mm. A label is allowed in the band only within ``band`` coarse
  voxels of its coarse region; each level stops when a cycle gains less than 1e-4 of the
  energy. With ``grid_scale``, E_d is multiplied by h / grid_mm (4
  at 8 mm). ``preview`` solves the 8 mm fields by the same schedule one level down
  (:data:`PREVIEW_FACTOR`: 16 mm blocks, then the band at 8 mm; sites dilated by one 8 mm
  voxel, the 2 mm schedule's 2-voxel dilation rounded up) and outputs the 8 mm field.
* **Edge reading of Eq. 3.** ``pair_factor`` 1 counts each unordered neighbour pair once
  (costs 0 / 5 / 100 per edge); 2 is the literal sum over ordered pairs (0 / 10 / 200).
* **Fallback label (not in the paper).** With the ``fallback`` input (NearestExample's
  ranking), its choice -- the one example nearest all the strokes (summed Eq. 2) -- is one
  more label, whose E_d is the constant ``fallback_mm`` at every site: it takes the hair that
  no stroke's strand comes near (the back and sides a photo does not show), which the
  paper's data term otherwise hands to whichever retrieved strand happens to lie nearest.
  Its row in the label table has stroke and strand -1.
* **Outputs (§4.6).** ``field``: F_c and occ_c on the common grid (known = occ_c,
  coherence 1 inside occ_c, 0 elsewhere); ``labels``: the label volume (-1 off the sites),
  the label table and the energy report. Extras: ``report.json`` (sizes, per-level cycle
  energies, moves, seconds) and ``labels_front.png``, ``labels_side.png``, ``labels_top.png``
  (slices through the middle of the occupied box in label colours; hair volume bright, sites
  outside it dimmed).
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from hairgraph.errors import DataError, NodeFailure
from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param

#: Target size of the longer side of the PNG slices (nearest-neighbour upscaling), px.
SLICE_PX = 512
#: Brightness of sites outside the combined hair volume in the slices.
DIM_OUTSIDE = 0.45
#: Background of the slices (linear grey), off the sites.
BACKGROUND = 0.02
#: Bytes per voxel per distinct example (direction float32 x 3, occupancy) plus the outputs.
#: ``preview``'s block factor on the 8 mm fields: solved at 16 mm, then the band at 8 mm.
#: On the editor's 12- and 13-stroke previews (built-in database) that takes 0.14-0.19 s
#: against 0.47-0.66 s for the 8 mm grid solved directly, at an Eq. 3 energy 0.008 % and
#: 0.10 % higher (0.4 % and 2 % of the labels differ).
PREVIEW_FACTOR = 2
#: ``preview``'s site dilation, in 8 mm voxels.
PREVIEW_DILATE_VOX = 1.0
BYTES_PER_VOXEL_EXAMPLE = 13
BYTES_PER_VOXEL_COMMON = 40
#: Threads reading the examples' fields.
LOAD_THREADS = 2


class Combine(Node):
    """Combine the retrieved examples into one directed 3D field by the MRF of Eq. 3-5."""

    version = 8  # 7: dominated labels pruned; 8: preview from 16 mm blocks
    resources = Resources(memory_mb=2560)
    inputs = [
        Input("retrieval", "Retrieval", "per stroke the retrieved example and strand (the "
              "labels)"),
        Input("database", "Database", "the database the retrieval searched"),
        Input("fallback", "Json", "NearestExample's ranking: its choice becomes the fallback "
              "label of the hair no stroke reaches", optional=True),
    ]
    outputs = [
        Output("field", "Field3D", "the combined directed field F_c and hair volume occ_c on "
               "the common grid (2 mm; 8 mm with preview)"),
        Output("labels", "Labels", "the label volume, the label table (one label per stroke) "
               "and the energy report"),
    ]
    params = [
        Param("costs", "ints", default=[0, 5, 100], length=3, minimum=0,
              doc="Eq. 5 smoothness costs: same label, compatible (dot > tau), incompatible"),
        Param("tau", "float", default=0.7, minimum=-1.0, maximum=1.0,
              doc="Eq. 5 compatibility threshold on the dot of the two labels' directions"),
        Param("signed", "bool", default=True,
              doc="the signed dot (directed fields, opposite flows incompatible); false: "
                  "|dot|, the line-field reading"),
        Param("pair_factor", "int", default=1, minimum=1, maximum=2,
              doc="edge reading of Eq. 3: 1 counts each neighbour pair once, 2 is the "
                  "literal sum over ordered pairs (doubles the smoothness costs)"),
        Param("grid_scale", "bool", default=True,
              doc="multiply E_d by h / grid_mm (x4 at 8 mm) so coarse solves weigh data "
                  "against smoothness as the 2 mm solve does"),
        Param("max_cycles", "int", default=20, minimum=1, maximum=1000, unit="cycles",
              doc="alpha-expansion cycle cap per level (it stops earlier at convergence)"),
        Param("band", "float", default=1.5, minimum=0.0, maximum=64.0, unit="coarse voxels",
              doc="half-width of the 2 mm re-solve band around the coarse label boundaries"),
        Param("preview", "bool", default=False,
              doc="solve the 8 mm fields only, from 16 mm blocks (the interactive mode); the "
                  "field is 8 mm"),
        Param("fallback_mm", "float", default=20.0, minimum=0.0, maximum=300.0, unit="mm",
              doc="with the fallback input: E_d of the fallback label at every site (the "
                  "hair farther than this from every stroke's strand goes to it)"),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        c_same, c_compatible, c_incompatible = params.get("costs", (0, 5, 100))
        if not c_same <= c_compatible <= c_incompatible:
            raise DataError(f"costs must not decrease (same <= compatible <= incompatible), "
                            f"got {[c_same, c_compatible, c_incompatible]}",
                            field="params.costs")

    def compute(self, ctx: Context) -> dict:
        from hairgraph.artifacts.labels import Label, Labels
        from hairgraph.hair.combine import combine_fields
        from hairgraph.hair.field import OrientationField

        p = ctx.params
        retrieval, db = ctx.inputs["retrieval"], ctx.inputs["database"]
        check_retrieval(retrieval, db)
        build = db.manifest["build"]
        ctx.progress(0.0, "example fields")
        table = [Label(m.example, m.example_index, m.strand, m.stroke)
                 for m in retrieval.matches]
        strands = label_strands(db, retrieval)
        if ctx.inputs.get("fallback") is not None:
            table.append(fallback_label(ctx.inputs["fallback"], db))
            strands.append(float(p["fallback_mm"]))
        grid, directions, occupancies = common_fields(
            db, retrieval, p["preview"], ctx.node,
            extra=[t.example_index for t in table[len(retrieval.matches):]])
        head_inside = head_interior(ctx, db, grid)
        ctx.progress(0.1, f"MRF: {len(strands)} labels on {grid.shape} voxels")
        result = combine_fields(directions, occupancies, strands, grid,
                                head_inside=head_inside, **solver_options(p, build))
        report = json_report(result.report, grid, p)
        ctx.extra_file("report.json").write_text(json.dumps(report, indent=1) + "\n")
        write_slices(ctx, result.labels, result.occupancy)
        occ = result.occupancy
        field = OrientationField(grid, result.direction, occ, occ.copy(),
                                 occ.astype(np.float32))
        ctx.progress(1.0, f"energy {report.get('energy', float('nan')):.6g}")
        return {"field": field, "labels": Labels(grid, result.labels, table, report)}


def solver_options(p: dict, build: dict) -> dict:
    """The keyword arguments of :func:`~hairgraph.hair.combine.combine_fields` for Combine's
    params ``p`` (``preview`` included) and a database's ``build`` manifest: Eq. 5's
    smoothness and the coarse-to-fine schedule (the editor's preview solves with these too)."""
    from hairgraph.hair.mrf import Smoothness

    smooth = Smoothness(costs=tuple(float(c) for c in p["costs"]), tau=p["tau"],
                        signed=p["signed"], pair_factor=float(p["pair_factor"]))
    preview = bool(p["preview"])
    return dict(smooth=smooth, band_coarse_vox=float(p["band"]),
                factor=PREVIEW_FACTOR if preview else int(build["coarse_factor"]),
                dilate_vox=PREVIEW_DILATE_VOX if preview else 2.0,
                grid_scale=bool(p["grid_scale"]), reference_mm=float(build["grid_mm"]),
                max_cycles=int(p["max_cycles"]))


# ----------------------------------------------------------------------------- inputs


def check_retrieval(retrieval, db) -> None:
    """DataError (inputs.retrieval) for an empty retrieval or one naming an example, index or
    strand this database does not have (e.g. a retrieval against another database)."""
    if not retrieval.matches:
        raise NodeFailure("the retrieval is empty: no strokes, nothing to combine",
                          field="inputs.retrieval")
    names, roots = db.names, int(db.manifest["build"]["root_count"])
    for m in retrieval.matches:
        i = m.example_index
        if not (0 <= i < len(names)) or names[i] != m.example:
            has = f"'{names[i]}' at index {i}" if 0 <= i < len(names) else f"{len(names)} examples"
            raise NodeFailure(
                f"stroke {m.stroke + 1} retrieved example '{m.example}' (index {i}) but the "
                f"database {db.path} has {has}: was the retrieval made against another "
                "database?", field="inputs.retrieval")
        if not 0 <= m.strand < roots:
            raise NodeFailure(f"stroke {m.stroke + 1}: strand {m.strand} is not one of the "
                              f"database's {roots} standard roots", field="inputs.retrieval")


def _union_box(grids):
    """The grid covering every grid of ``grids`` (one spacing, one lattice)."""
    from hairgraph.hair.grid import Grid

    h = grids[0].spacing
    lo = np.min([g.origin for g in grids], axis=0)
    hi = np.max([g.upper for g in grids], axis=0)
    return Grid(origin=lo, spacing=h, dims=np.rint((hi - lo) / h).astype(np.int64) + 1)


def _offset(grid, common) -> np.ndarray:
    """Integer voxel offset of ``grid`` in ``common``; DataError off the lattice."""
    off = (grid.origin - common.origin) / common.spacing
    index = np.rint(off).astype(np.int64)
    if grid.spacing != common.spacing or np.abs(off - index).max() > 1e-3:
        raise NodeFailure("the database's example fields are not on one lattice "
                          f"({grid.spacing} mm at {grid.origin.tolist()}); rebuild it",
                          field="inputs.database")
    return index


def fallback_label(ranking, db):
    """The fallback Label (stroke and strand -1): the choice of a NearestExample ranking."""
    from hairgraph.artifacts.labels import Label
    from hairgraph_nodes.retrieve import ranking_choice

    best = ranking_choice(ranking, db, "inputs.fallback")
    return Label(db.names[best], best, -1, -1)


def common_fields(db, retrieval, coarse: bool, node: str = "", extra=()):
    """The common grid (union of the examples' boxes) and, per label -- the retrieval's, then
    the example indices ``extra`` -- the example's direction and occupancy pasted into it
    (labels of one example share the arrays)."""
    from hairgraph.limits import check_allocation

    label_examples = [m.example_index for m in retrieval.matches] + list(extra)
    examples = sorted(set(label_examples))
    with ThreadPoolExecutor(LOAD_THREADS) as pool:  # decompression and numpy drop the GIL
        fields = dict(zip(examples, pool.map(lambda i: db.field(i, coarse=coarse), examples),
                          strict=True))
    grid = _union_box([f.grid for f in fields.values()])
    check_allocation(grid.size * (BYTES_PER_VOXEL_EXAMPLE * len(examples)
                                  + BYTES_PER_VOXEL_COMMON), "Combine", "inputs.retrieval",
                     detail=f"{len(examples)} examples on {grid.shape} voxels", node=node)
    pasted = {i: _paste(fields.pop(i), grid) for i in examples}
    directions = [pasted[i][0] for i in label_examples]
    occupancies = [pasted[i][1] for i in label_examples]
    return grid, directions, occupancies


def _paste(f, grid) -> tuple[np.ndarray, np.ndarray]:
    """An example's direction and occupancy on ``grid``: its own arrays when its box is the
    grid, else slice-assigned into zeros at its voxel offset."""
    if f.grid == grid:
        return np.asarray(f.direction, dtype=np.float32), f.occupancy
    lo = _offset(f.grid, grid)
    sl = tuple(slice(int(a), int(a + n)) for a, n in zip(lo, f.grid.dims, strict=True))
    direction = np.zeros(grid.shape + (3,), dtype=np.float32)
    occupancy = np.zeros(grid.shape, dtype=bool)
    direction[sl], occupancy[sl] = f.direction, f.occupancy
    return direction, occupancy


def label_strands(db, retrieval) -> list[np.ndarray]:
    """Each label's strand samples (n, 3) mm; NodeFailure for a strand the example lacks."""
    loaded, out = {}, []
    for m in retrieval.matches:
        if m.example_index not in loaded:
            loaded[m.example_index] = db.strands(m.example_index)
        x, valid = loaded[m.example_index]
        if not valid[m.strand]:
            raise NodeFailure(f"stroke {m.stroke + 1}: example '{m.example}' has no strand at "
                              f"root {m.strand}", field="inputs.retrieval")
        out.append(np.asarray(x[m.strand], dtype=np.float64))
    return out


def head_interior(ctx: Context, db, grid) -> np.ndarray:
    """(Nx, Ny, Nz) bool: voxel centres inside the database's head (SDF < 0)."""
    from hairgraph.database import head_inside

    head, _, sdf = db.standard_geometry(ctx)
    return head_inside(sdf, grid, head.vertices)


# ----------------------------------------------------------------------------- report


def _level(rep) -> dict | None:
    """An ExpansionReport as JSON."""
    if rep is None:
        return None
    return {"initial_energy": rep.initial_energy, "cycle_energies": list(rep.cycle_energies),
            "cycles": rep.cycles, "moves_accepted": rep.moves_accepted,
            "moves_tried": rep.moves_tried, "seconds": rep.seconds,
            "phase_seconds": {k: float(v) for k, v in rep.phases.items()}}


def json_report(rep: dict, grid, params: dict) -> dict:
    """The solver's report, JSON-able: sizes, per-level energies and moves, seconds."""
    out = {"grid": {"origin": grid.origin.tolist(), "spacing": grid.spacing,
                    "dims": [int(d) for d in grid.dims]},
           "preview": bool(params["preview"])}
    for key, value in rep.items():
        if key in ("coarse", "band"):
            out[key] = _level(value)
        elif key == "seconds":
            out[key] = {k: float(v) for k, v in value.items()}
        else:
            out[key] = value if isinstance(value, int) else float(value)
    return out


def _slice_image(labels2d: np.ndarray, occ2d: np.ndarray) -> np.ndarray:
    """(H, W, 3) sRGB float: label colours, dimmed off the hair volume, upscaled."""
    from hairgraph.image_io import linear_to_srgb
    from hairgraph.palette import label_colors

    rgb = label_colors(labels2d.ravel()).reshape(labels2d.shape + (3,))
    rgb = np.where(occ2d[..., None], rgb, rgb * DIM_OUTSIDE)
    rgb[labels2d < 0] = BACKGROUND
    scale = max(1, int(round(SLICE_PX / max(labels2d.shape))))
    rgb = np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1)
    return linear_to_srgb(rgb.astype(np.float32))


def write_slices(ctx: Context, labels: np.ndarray, occupancy: np.ndarray) -> None:
    """labels_front.png (x right, y up; through the middle z), labels_side.png (z right, y up;
    middle x) and labels_top.png (x right, z down; middle y) of the occupied box (the sites'
    box when the hair volume is empty)."""
    from hairgraph.image_io import write_png

    mask = occupancy if occupancy.any() else labels >= 0
    if mask.any():
        ijk = np.argwhere(mask)
        mid = (ijk.min(axis=0) + ijk.max(axis=0)) // 2
    else:
        mid = np.array(labels.shape) // 2
    i, j, k = (int(v) for v in mid)
    views = {
        "front": (labels[:, :, k].T[::-1], occupancy[:, :, k].T[::-1]),
        "side": (labels[i, :, :][::-1], occupancy[i, :, :][::-1]),
        "top": (labels[:, j, :].T, occupancy[:, j, :].T),
    }
    for name, (lab, occ) in views.items():
        write_png(ctx.extra_file(f"labels_{name}.png"), _slice_image(lab, occ))
