"""Retrieve: per stroke, the database example and strand that match it best (ALGORITHMS §3).

The work is :mod:`hairgraph.hair.retrieval`; this node adds what a graph needs around it:

* **Per photo, once.** The coarse copy projected under the camera (``project_coarse``) is a
  memo piece named after the database and camera input keys only (shared with
  NearestExample, and kept when either node's version changes), holding
  ``ProjectedDatabase.to_arrays()`` (projected samples, boxes, roots, the sample grid) as one
  ``.npy`` per array: adding or editing a stroke re-cooks the node and memory-maps the stored
  projection (``ProjectedDatabase.from_arrays``, no per-photo work). Each example's
  full-resolution strands, projected (with their own sample grid) the first time the example
  is refined, are a memo piece of their own, so a re-cook does not read or project them
  again.
* **Only what the camera can see (§3.3, hairgraph's addition).** Strand samples hidden
  behind the database's head under the camera (the depth test of §2.4, 2 mm tolerance) are
  left out of Eq. 1 (:mod:`hairgraph.hair.occlusion`; strands with no visible sample are
  left out altogether), in the coarse copy and the full-resolution examples alike. Eq. 1 as
  printed lets a stroke drawn on the visible hair match strands on the far side of the head:
  on the fidelity benchmark a bob seen from the side matched ``shaved_side_long``'s long
  side, behind the head, and the result had almost no hair on the visible side (silhouette
  IoU 0.09; 0.96 with the visible samples only). Hair hidden by other hair still counts.
* **Stroke spacing (§3.2).** Strokes arrive resampled every 5 px by the Strokes node, the
  spacing of the full-resolution strands. The coarse pass (every 4th strand and sample) ranks
  the examples with the stroke resampled every :data:`COARSE_SPACING_PX` = 10 px, as §3.2
  advises; the best ``refine`` examples are then searched over all their full-resolution
  strands with the 5 px stroke (``retrieve(..., pin=e)``), so the pick's D (and D/m, m the
  5 px stroke's points) are full-resolution values. Runners-up that were not refined report
  their coarse D rescaled to the 5 px stroke's m (same D/m). §3.2's other advice, at most
  m = 32 points, was tried and not kept: on the 25 editor-benchmark strokes over 310 px it
  took NearestExample 24 % and the rankings 7 % less time, but it moves near-ties of
  NearestExample's sums, and on the fidelity benchmark it flipped one case's choice to an
  example with a quarter of the recall (mean recall at 2 mm -0.32 points in every variant).
* **One head.** The database's strands are projected through the camera, so the camera must
  be posed on the head the database was built on (``Camera.head`` against
  ``Database.head_id()``); another head is a one-line error on ``inputs.camera`` before
  anything is projected or stored.
* **A preferred example (not in the paper).** With the ``prefer`` input (NearestExample's
  ranking: the one example nearest all the strokes, summed Eq. 2), a stroke whose own mean
  distance to that example is within ``prefer_within`` px of its best (D_pref / m <=
  D_best / m + prefer_within) takes it instead. Near-ties then go to the example that
  explains the whole photo, so the combination is not cut into patches of examples (or of
  an example and its mirror image) that fit one stroke by a fraction of a pixel. Pinned
  strokes keep their pin.
* **Far strokes.** A stroke whose best D/m is over ``max_mean_distance`` is an error when a
  person drew it (the camera or the stroke is wrong); one the Strokes node proposed
  (``Strokes.proposed``, method auto) is dropped, said in ``warnings.txt``, and the cook
  goes on with the others (an error only when none is left). The retrieval then skips its
  stroke number.
* **Outputs.** ``retrieval`` (per stroke: example, strand, D, D/m, runners-up) and
  ``matched``, the chosen full-resolution strand of every stroke (``exampleId`` = the example,
  ``displayColor`` = the stroke's colour), plus ``overlay.png``: strokes and matched strands
  over the photo (optional ``image`` input) or a neutral canvas, labelled with name and D/m.
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import json
import os
from dataclasses import replace
from pathlib import Path

import numpy as np

from hairgraph.errors import DataError, NodeFailure
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param
from hairgraph_nodes._head import check_camera_head

#: Arc-length spacing of the stroke in the coarse pass (§3.2: ~10 px against the coarse copy).
COARSE_SPACING_PX = 10.0
#: Layout of the projection memo pieces (one ``.npy`` per array of
#: ``ProjectedDatabase.to_arrays``, read memory-mapped; 5: samples hidden behind the head
#: left out, :func:`head_occlusion`).
PROJECTION_FORMAT = 5
#: Background of the overlay without a photo (sRGB level).
CANVAS_GRAY = 235


class Retrieve(Node):
    """Find, per stroke, the database example and strand that match it best (Eq. 1-2)."""

    version = 6
    inputs = [
        Input("database", "Database", "the hairstyle database"),
        Input("camera", "Camera", "the photo's camera (HeadPose or ManualCamera), posed on "
              "the head the database was built on"),
        Input("strokes", "Strokes", "the user's root-to-tip strokes (px, the camera's image)"),
        Input("image", "Image", "the photo, drawn under the overlay (else a neutral canvas)",
              optional=True),
        Input("prefer", "Json", "NearestExample's ranking: its choice wins the strokes' "
              "near-ties (prefer_within)", optional=True),
    ]
    outputs = [
        Output("retrieval", "Retrieval", "per stroke the chosen example and strand, D and D/m "
               "(px) and the runners-up"),
        Output("matched", "Strands", "the chosen full-resolution strand of every stroke "
               "(exampleId = example, displayColor = one colour per stroke)"),
    ]
    params = [
        Param("direction", "bool", default=False,
              doc="the direction-aware distance of ALGORITHMS §3.3 (tangents and root) "
                  "instead of the paper's Eq. 1"),
        Param("pin", "strings", default=[],
              doc='force examples: a list of "k=example_name", k the 1-based stroke number '
                  '(e.g. ["2=bob_chin", "3=afro__mirror"])'),
        Param("keep", "int", default=5, minimum=1, maximum=20, unit="examples",
              doc="examples reported per stroke: the pick and keep - 1 runners-up"),
        Param("refine", "int", default=4, minimum=0, maximum=20, unit="examples",
              doc="best examples of the coarse pass searched again over all their "
                  "full-resolution strands (0: the coarse copy's strands only)"),
        Param("prefer_within", "float", default=2.0, minimum=0.0, maximum=100.0, unit="px",
              doc="with the prefer input: a stroke takes the preferred example when its "
                  "mean distance per stroke point (D/m) is at most this much above the "
                  "stroke's best (0: only exact ties)"),
        Param("max_mean_distance", "float", default=40.0, minimum=0.0, unit="px",
              doc="a stroke whose best D/m (mean distance per stroke point) exceeds this "
                  "is an error: no strand of the database comes near it (a proposed "
                  "stroke, Strokes method auto, is dropped instead, with a warning)"),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        parse_pins(params.get("pin"))

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair.retrieval import RetrievalError

        db, camera, strokes = (ctx.inputs[k] for k in ("database", "camera", "strokes"))
        _check_inputs(ctx.inputs)
        pins = resolve_pins(parse_pins(ctx.params["pin"]), db.names, len(strokes))
        full = functools.lru_cache(maxsize=8)(db.strands)
        ctx.progress(0.0, "projecting the coarse copy")
        parts = projection_parts(ctx, db, camera)
        projected = load_projection(ctx, parts, db, camera, full)
        results, far = {}, []
        for k, stroke in enumerate(strokes.strokes):
            ctx.progress(0.1 + 0.8 * k / len(strokes), f"stroke {k + 1} of {len(strokes)}")
            try:
                ranked = rank_stroke(stroke, projected, pins.get(k), ctx.params)
            except RetrievalError as exc:
                raise NodeFailure(f"stroke {k + 1}: {exc}", field="inputs.strokes") from None
            problem = far_stroke_problem(k, ranked[0], len(stroke), db.names,
                                         ctx.params["max_mean_distance"])
            if problem is None:
                results[k] = ranked
            elif strokes.proposed:  # no person drew it: a poor proposal, not a user error
                far.append(problem + "; dropped (a proposed stroke)")
            else:
                raise NodeFailure(problem + " (is the camera right?)", field="inputs.strokes")
        if not results:
            raise NodeFailure(f"no proposed stroke comes near the database: {far[0]}",
                              field="inputs.strokes")
        prefer = ranking_choice(ctx.inputs.get("prefer"), db, "inputs.prefer")
        if prefer is not None:
            results = {k: r if k in pins else prefer_near_tie(r, strokes.strokes[k], projected,
                                                              prefer, ctx.params)
                       for k, r in results.items()}
        retrieval = retrieval_of(results, strokes.strokes, db, pins)
        matched, strands_uv = _matched(results, lambda e, s: full(e)[0][s], camera)
        ctx.progress(0.95, "overlay")
        _write_overlay(ctx, strokes, strands_uv, retrieval)
        if far:
            ctx.extra_file("warnings.txt").write_text("\n".join(far) + "\n")
        return {"retrieval": retrieval, "matched": matched}


# ----------------------------------------------------------------------------------- checks


def _check_inputs(inputs: dict) -> None:
    """One-line errors for inputs retrieval cannot work with."""
    db, camera, strokes = inputs["database"], inputs["camera"], inputs["strokes"]
    if len(db) == 0:
        raise NodeFailure(f"{db.path}: the database has no examples", field="inputs.database")
    check_camera_head(camera, db)
    if len(strokes) == 0:
        raise NodeFailure("there are no strokes: draw at least one, root to tip",
                          field="inputs.strokes")
    size = tuple(camera.image_size)
    if tuple(strokes.image_size) != size:
        raise NodeFailure(f"the strokes were drawn on a {strokes.image_size[0]}x"
                          f"{strokes.image_size[1]} image but the camera's is {size[0]}x"
                          f"{size[1]}", field="inputs.strokes")
    image = inputs.get("image")
    if image is not None and (image.width, image.height) != size:
        raise NodeFailure(f"the image is {image.width}x{image.height} but the camera's is "
                          f"{size[0]}x{size[1]}", field="inputs.image")


def parse_pins(items: list[str]) -> dict[int, str]:
    """``["2=bob_chin", "3=afro"]`` -> {1: "bob_chin", 2: "afro"} (0-based strokes); syntax
    only."""
    pins: dict[int, str] = {}
    for item in items or []:
        k, sep, name = (s.strip() for s in item.partition("="))
        if not sep or not k.isdigit() or int(k) < 1 or not name:
            raise DataError(f'{item.strip()!r} is not "k=example_name" (k the 1-based stroke '
                            "number)", field="params.pin")
        if int(k) - 1 in pins:
            raise DataError(f"stroke {k} is pinned twice", field="params.pin")
        pins[int(k) - 1] = name
    return pins


def resolve_pins(pins: dict[int, str], names: list[str], strokes: int) -> dict[int, int]:
    """Pinned example names -> indices; unknown names and strokes are DataErrors."""
    out = {}
    for k, name in pins.items():
        if k >= strokes:
            raise DataError(f"stroke {k + 1} is pinned but there are {strokes} strokes",
                            field="params.pin")
        if name not in names:
            near = difflib.get_close_matches(name, names, n=5, cutoff=0.5) or names[:5]
            raise DataError(f"stroke {k + 1}: no example named {name!r} in the database "
                            f"(near: {', '.join(near)})", field="params.pin")
        out[k] = names.index(name)
    return out


def far_stroke_problem(k: int, best, m: int, names: list[str], limit: float) -> str | None:
    """What is wrong with stroke ``k`` (0-based) when its ``best`` candidate's D/m (``m``
    points) is over ``limit`` px; None when it is near enough. The editor's matcher asks the
    same, so a drawn stroke is refused on the page exactly when the graph would refuse it."""
    mean = best.distance / m
    if mean <= limit:
        return None
    return (f"stroke {k + 1}: no strand of the database comes near it: the best "
            f"({names[best.example]}) has D/m = {mean:.1f} px, over "
            f"params.max_mean_distance = {limit:g} px")


# ------------------------------------------------------------------------------- projection


def save_arrays(folder: Path, arrays: dict) -> None:
    """One uncompressed ``<name>.npy`` per array (read back memory-mapped)."""
    for name, value in arrays.items():
        np.save(folder / f"{name}.npy", np.asarray(value))


def load_arrays(folder: Path) -> dict:
    """The arrays of :func:`save_arrays`, memory-mapped (read only; plain ndarray views, as
    ``np.memmap`` results of indexing are slower).

    Each file is also handed to the kernel's read-ahead (``POSIX_FADV_WILLNEED``, where the
    system has it): the reads then run in large sequential requests in the background,
    where first touches of a memory-mapped file not in the page cache fault it in 4 KB
    pages, on the critical path (measured in the editor: a stroke's first refinement of
    examples read from disk took 65-118 ms, the same stroke later 31-70)."""
    files = sorted(folder.glob("*.npy"))
    for f in files:
        _read_ahead(f)
    return {f.stem: np.load(f, mmap_mode="r").view(np.ndarray) for f in files}


def _read_ahead(path: Path) -> None:
    """Ask the kernel to read ``path`` into the page cache in the background (a hint)."""
    if not hasattr(os, "posix_fadvise"):
        return
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_WILLNEED)
        finally:
            os.close(fd)


def head_occlusion(db, camera):
    """The database's head seen by ``camera``, as retrieval's occluder (samples behind it are
    left out of Eq. 1; :mod:`hairgraph.hair.occlusion`). The head is rasterised on first use
    only."""
    from hairgraph.hair.camera import head_depth_buffer
    from hairgraph.hair.occlusion import HeadOcclusion

    def depth_buffer():
        head = db.head_mesh()
        return head_depth_buffer(camera, head["points"], head["faces"])

    return HeadOcclusion(depth_buffer)


def _build_projection(folder: Path, db, camera, occlusion) -> None:
    from hairgraph.hair import retrieval

    coarse = db.coarse()
    pd = retrieval.project_coarse(camera, coarse.points, coarse.valid,
                                  root_index=coarse.root_index, sample_index=coarse.sample_index,
                                  occlusion=occlusion)
    w, h = camera.image_size
    u, v = pd.uv[..., 0], pd.uv[..., 1]
    inside = pd.valid[..., None] & (u >= -0.5) & (u < w - 0.5) & (v >= -0.5) & (v < h - 0.5)
    save_arrays(folder, {**pd.to_arrays(), "inside": np.int64(inside.sum())})


def projection_parts(ctx: Context, db, camera) -> dict:
    """The name of the projection memo piece: the database and camera input keys and the
    pieces' format only. The pieces are shared (:meth:`Context.memo`): Retrieve and
    NearestExample read one copy, and a new version of either node still finds the
    projections instead of building them again (3.4 GB per photo on the built-in database,
    with every example's full resolution)."""
    return {"piece": "projection", "format": PROJECTION_FORMAT,
            "database": ctx.input_keys.get("database") or str(db.path),
            "camera": ctx.input_keys.get("camera") or json.dumps(camera.to_dict(), default=str)}


def _full_parts(parts: dict, e: int) -> dict:
    """The name of example ``e``'s full-resolution memo piece."""
    return {**parts, "piece": "full_projection", "example": int(e)}


def load_projection(ctx: Context, parts: dict, db, camera, full_strands):
    """The photo's :class:`ProjectedDatabase`, from the memo piece ``parts`` (built once per
    database and camera), with ``full_strands`` for the refinement; the projected
    full-resolution examples are memo pieces too (one per example, built when first refined;
    :func:`_matched` reads the few chosen strands from the database)."""
    from hairgraph.hair import retrieval

    occlusion = head_occlusion(db, camera)
    arrays = load_arrays(ctx.memo(parts, lambda f: _build_projection(f, db, camera, occlusion),
                                  shared=True))
    if int(arrays.pop("inside")) == 0:
        raise NodeFailure(f"the camera sees no hair of the database: no projected strand "
                          f"sample falls inside its {camera.image_size[0]}x"
                          f"{camera.image_size[1]} image", field="inputs.camera")

    def full_store(e: int, make) -> dict:
        return load_arrays(ctx.memo(_full_parts(parts, e), lambda f: save_arrays(f, make()),
                                    shared=True))

    return retrieval.ProjectedDatabase.from_arrays(arrays, camera, full_strands=full_strands,
                                                   full_store=full_store, occlusion=occlusion)


# -------------------------------------------------------------------------------- retrieval


def coarse_stroke(stroke: np.ndarray) -> tuple[np.ndarray, float]:
    """The stroke (m, 2) px resampled for the coarse pass (m', 2), and m / m' (the factor
    from a coarse distance to one at the stroke's own point count)."""
    from hairgraph.hair.strokes import resample_stroke

    coarse_uv = resample_stroke(stroke, COARSE_SPACING_PX)
    return coarse_uv, len(stroke) / len(coarse_uv)


def coarse_ranking(stroke: np.ndarray, projected, p: dict) -> list:
    """The coarse pass of :func:`rank_stroke`: the exact ``max(keep, refine)`` best examples
    of the coarse copy for ``stroke`` (m, 2) px, best first: ``retrieval.Candidate``
    (example, coarse strand's full-resolution root, D scaled to the stroke's own m,
    "coarse")."""
    from hairgraph.hair.retrieval import Candidate, retrieve

    coarse_uv, scale = coarse_stroke(stroke)
    r = retrieve(coarse_uv, projected, keep=max(p["keep"], p["refine"]), refine=0,
                 direction=p["direction"])
    return [replace(c, distance=c.distance * scale)
            for c in (Candidate(r.example, r.strand, r.distance, r.level), *r.candidates)]


def rank_stroke(stroke: np.ndarray, projected, pin: int | None, p: dict,
                coarse: list | None = None) -> list:
    """The examples for one stroke, best first: ``retrieval.Candidate`` (example, strand, D at
    the stroke's own m, level); at most ``keep``; the first is the pick. ``coarse``: the
    stroke's :func:`coarse_ranking` when the caller has made it (unpinned strokes)."""
    from hairgraph.hair.retrieval import Candidate, refine_examples, retrieve

    direction, refine = p["direction"], p["refine"]
    if pin is not None:
        r = retrieve(stroke, projected, keep=1, refine=min(refine, 1), pin=pin,
                     direction=direction)
        return [Candidate(r.example, r.strand, r.distance, r.level)]
    ranked = coarse_ranking(stroke, projected, p) if coarse is None else coarse
    # Each refined example's search is seeded with its coarse pass's best strand (the result
    # is the exact best full-resolution strand whatever the seed: the same as a pinned
    # retrieve, without its own pinned coarse pass).
    full = (refine_examples(stroke, projected, [(c.example, c.strand) for c in ranked[:refine]],
                            direction=direction)
            if projected.full_strands is not None else [None] * len(ranked[:refine]))
    refined = []
    for c, f in zip(ranked[:refine], full, strict=True):
        if f is None:
            f = retrieve(stroke, projected, keep=1, refine=1, pin=c.example, direction=direction)
        refined.append(Candidate(f.example, f.strand, f.distance, f.level))
    refined.sort(key=lambda c: (c.distance, c.example))
    return (refined + ranked[refine:])[:p["keep"]]


def ranking_choice(ranking, db, field: str) -> int | None:
    """The example index of a NearestExample ranking's choice (None without a ranking); a
    choice the database lacks is a NodeFailure on ``field``."""
    if ranking is None:
        return None
    choice = ranking.get("choice") if isinstance(ranking, dict) else None
    if choice not in db.names:
        raise NodeFailure(f"the ranking's choice {choice!r} is not an example of the database "
                          f"{db.path} (a ranking made against another database?)", field=field)
    return db.names.index(choice)


def prefer_near_tie(ranked: list, stroke: np.ndarray, projected, prefer: int, p: dict,
                    rank=None) -> list:
    """``ranked`` with the example ``prefer`` first when its own D (full resolution) is within
    ``prefer_within`` px per stroke point of the best's; the others keep their order.
    ``rank`` (default :func:`rank_stroke`): the same function memoised, e.g. by the editor."""
    if ranked[0].example == prefer:
        return ranked
    own = (rank or rank_stroke)(stroke, projected, prefer, p)[0]
    if not own.distance <= ranked[0].distance + p["prefer_within"] * len(stroke):
        return ranked
    return [own, *(c for c in ranked if c.example != prefer)][:p["keep"]]


def retrieval_of(results: dict, strokes: list, db, pins):
    """The Retrieval of ``results`` {0-based stroke: its ranking} (a dropped stroke has none):
    ``strokes`` the prepared strokes (m_k, 2) px, ``pins`` the pinned strokes' numbers (any
    container of 0-based stroke numbers)."""
    from hairgraph.artifacts.retrieval import Candidate, Retrieval, StrokeMatch

    names = db.names
    matches = []
    for k, ranked in results.items():
        best, m = ranked[0], len(strokes[k])
        matches.append(StrokeMatch(
            stroke=k, example=names[best.example], example_index=best.example,
            mirrored=db.source_index(best.example)[1], strand=best.strand,
            distance_px=round(best.distance, 4), mean_distance_px=round(best.distance / m, 4),
            pinned=k in pins,
            candidates=[Candidate(names[c.example], c.example, c.strand, round(c.distance, 4))
                        for c in ranked[1:]]))
    return Retrieval(matches)


def _matched(results: dict, points, camera):
    """The chosen strand of every retrieved stroke ({stroke: ranking}) as Strands
    (``points(e, s) -> (n, 3)`` mm, coloured by stroke number), and their projections
    (K, n, 2) px."""
    from hairgraph.palette import label_colors
    from hairgraph.strands import Strands

    best = [r[0] for r in results.values()]
    x = np.stack([points(b.example, b.strand) for b in best])
    hair = Strands.from_fixed(x, primvars={
        "exampleId": np.array([b.example for b in best], np.int32),
        "rootIndex": np.array([b.strand for b in best], np.int32),
        "displayColor": label_colors(np.fromiter(results, np.int64, len(results)))})
    return hair, camera.project(x)[0]


# ---------------------------------------------------------------------------------- overlay


def _write_overlay(ctx: Context, strokes, strands_uv: np.ndarray, retrieval) -> None:
    import cv2

    from hairgraph.image_io import to_display_rgb, write_png
    from hairgraph.palette import label_colors

    w, h = strokes.image_size
    image = ctx.inputs.get("image")
    out = (np.ascontiguousarray(to_display_rgb(image)) if image is not None
           else np.full((h, w, 3), CANVAS_GRAY, np.uint8))
    colors = np.round(255 * label_colors(np.arange(len(strokes)))).astype(int).tolist()
    shift, placed = 4, []
    for uv, match in zip(strands_uv, retrieval.matches, strict=True):
        k = match.stroke
        stroke, color = strokes.strokes[k], tuple(colors[k])
        light = tuple(int(c + (255 - c) * 0.55) for c in color)  # the stroke, under ...
        dark = tuple(int(c * 0.6) for c in color)  # ... the matched strand
        strand = uv[np.all(np.isfinite(uv), axis=1) & (np.abs(uv) < 1e6).all(axis=1)]
        for poly, thick, ink in ((stroke, 5, light), (strand, 1, dark)):
            if len(poly) >= 2:
                pts = np.round(poly * (1 << shift)).astype(np.int32)
                cv2.polylines(out, [pts], False, ink, thick, cv2.LINE_AA, shift)
        root = tuple(int(c) for c in np.round(stroke[0]))
        cv2.circle(out, root, 4, color, -1, cv2.LINE_AA)
        _label(out, f"{k + 1}: {match.example} D/m {match.mean_distance_px:.1f}",
               (root[0] + 6, root[1] - 6), color, placed)
    write_png(ctx.extra_file("overlay.png"), out)


def _label(out: np.ndarray, text: str, org: tuple[int, int], color: tuple,
           placed: list) -> None:
    """Draw ``text`` near ``org`` inside the image, moved down past the labels ``placed``
    (their boxes, appended to)."""
    import cv2

    h, w = out.shape[:2]
    (tw, th), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, 0.4, 1)
    x = int(np.clip(org[0], 2, max(2, w - tw - 2)))
    y = int(np.clip(org[1], th + 2, h - 2))
    for _ in range(len(placed)):
        hit = [b for b in placed if b[0] < x + tw and x < b[2] and b[1] < y and y - th - 4 < b[3]]
        if not hit:
            break
        y = max(b[3] for b in hit) + th + 4
    placed.append((x, y - th - 2, x + tw, y + 2))
    cv2.putText(out, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1, cv2.LINE_AA)
