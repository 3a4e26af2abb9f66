"""The fidelity benchmark (ALGORITHMS §10): how close the 3D hair comes to held-out styles.

    python benchmarks/fidelity.py [--quick [--auto]] [--out fidelity] [--cache DIR] [--jobs 2]
    python benchmarks/fidelity.py --rescore [--out fidelity] [--database DIR]

1. Builds the benchmark's database without the held-out styles
   (``pipelines/build_database.yaml -p exclude=...``; cached, about 3 min the first time).
2. Cooks ``pipelines/fidelity.yaml`` for every case (held-out style x yaw 0/30/60 and a
   pitched view x 3/6/12 strokes, then every view with automatic strokes; ``--quick``: 3
   cases), ``--jobs`` views at once, all through one cache, so an interrupted run resumes
   where it stopped (a scored case keeps its ``metrics.json``; its layers stay in the cache,
   ``--keep-layers`` keeps them in ``OUT/cases`` too).
3. Scores each variant -- (a) the single nearest example, (b) the structure, (c) + Deform2D,
   (d) the full pipeline -- against the case's ground truth with
   :func:`hairgraph.fidelity.evaluate.score`, and writes ``OUT/results.json``,
   ``OUT/results.md`` (means per variant with the winner of each metric, per stroke count,
   per yaw, every case), plots ``OUT/per_*.png`` and a montage per case
   (``OUT/montages/<case>.png``: photo | ground truth | baseline | full pipeline, through
   the photo's camera and from the side, at half the photo's size).

``--rescore`` cooks and scores nothing: it rebuilds the results from ``OUT/cases`` (each case's
cook report and the metrics it saved), with the times of the run in ``OUT/results.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from hairgraph.atomic import atomic_write_text  # noqa: E402

#: Variant -> (its layer in a case folder, the nodes whose seconds and memory it costs): every
#: node of the method its layer depends on in pipelines/fidelity.yaml (checked by
#: tests/test_fidelity_report.py). The structure takes NearestExample's ranking (Retrieve's
#: prefer, Combine's fallback), so it costs the baseline's node too.
STRUCTURE = ("baseline", "retrieve", "combine", "grow", "cut")
VARIANT_LAYERS = {
    "baseline": ("baseline.hair.usdc", ("baseline",)),
    "structure": ("cut.hair.usdc", STRUCTURE),
    "deformed": ("deform.hair.usdc", (*STRUCTURE, "orient", "deform")),
    "full": ("trim.hair.usdc", (*STRUCTURE, "orient", "deform", "fit", "skin", "trim")),
}


def hairgraph(*args: str, cache: Path) -> None:
    cmd = [sys.executable, "-m", "hairgraph.cli", "run", *args, "--cache", str(cache),
           "--progress", "none"]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def build_database(out: Path, cache: Path) -> Path:
    from hairgraph.fidelity.split import held_out_names

    start = time.perf_counter()
    hairgraph(str(REPO / "pipelines" / "build_database.yaml"), "-o", str(out / "db"),
              "-p", "exclude=" + ",".join(held_out_names()), cache=cache)
    print(f"held-out database: {time.perf_counter() - start:.0f} s", flush=True)
    return (out / "db" / "database.database").resolve()


def held_out_database(folder: Path) -> Path:
    """``folder``, a database whose build excluded every held-out style (else an error)."""
    from hairgraph.fidelity.split import held_out_names

    meta = folder / "database.json"
    if not meta.is_file():
        sys.exit(f"fidelity: --database {folder}: not a database folder (no database.json)")
    excluded = set(json.loads(meta.read_text()).get("build", {}).get("exclude", []))
    missing = sorted(set(held_out_names()) - excluded)
    if missing:
        sys.exit(f"fidelity: --database {folder}: holds held-out styles: {', '.join(missing)}")
    return folder.resolve()


def cook_case(case, database: Path, out: Path, cache: Path) -> tuple[Path, float]:
    """Cook ``pipelines/fidelity.yaml`` for ``case`` into ``OUT/cases/<id>`` (in this process:
    a worker cooks its view's cases one after the other through the shared cache)."""
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph
    from hairgraph.progress import make_reporter

    folder = out / "cases" / case.id
    graph = load_graph(REPO / "pipelines" / "fidelity.yaml", case.params(str(database)))
    start = time.perf_counter()
    Cooker(graph, cache_dir=cache, reporter=make_reporter("none")).run(folder)
    return folder, time.perf_counter() - start


#: (style, yaw, pitch) -> its Truth: the stroke counts of a view share one.
_TRUTHS: dict = {}
#: Digest of a variant's strands -> its metrics, within the view: a variant often comes out
#: the same for 3, 6 and 12 strokes (the nearest-example prior), and is then scored once.
_SCORED: dict = {}


#: Bumped when the scoring changes, so that a resumed run scores its cases again.
SCORING_VERSION = 2


def strands_digest(strands) -> str:
    """SHA-256 of a :class:`~hairgraph.strands.Strands`' points and counts."""
    import hashlib

    h = hashlib.sha256(strands.points.tobytes())
    h.update(strands.counts.tobytes())
    return h.hexdigest()


def node_cost(node: dict, cache: Path) -> tuple[float, float]:
    """(seconds, peak MB) a node of a cook report cost; for one taken from the cache, what
    its cache entry records of the cook that made it (so a resumed run reports real costs)."""
    from hairgraph.cache import Cache

    if node["status"] == "cached":
        entry = Cache(cache).lookup(node["key"]) or {}
        return float(entry.get("seconds", 0.0)), float(entry.get("peak_memory_mb", 0.0))
    return float(node["seconds"]), float(node["peak_memory_mb"])


def variant_costs(report: dict, cache: Path) -> dict:
    """Per variant of a case's cook report, ``{"seconds": summed over its nodes, "peak_mb": the
    largest of theirs}``."""
    out = {}
    for variant, (_, nodes) in VARIANT_LAYERS.items():
        cost = [node_cost(report["nodes"][n], cache) for n in nodes]
        out[variant] = {"seconds": sum(c[0] for c in cost), "peak_mb": max(c[1] for c in cost)}
    return out


def saved_rows(folder: Path, cache: Path) -> tuple[list[dict] | None, dict, dict]:
    """(the rows of the case folder's ``metrics.json`` if it scored this very cook, else None;
    its stamp; the cook report), the rows' seconds and memory counted afresh from the report
    (:func:`variant_costs`: how they are counted may have changed since)."""
    report = json.loads((folder / "cook.json").read_text())
    stamp = {"key": report["nodes"]["trim"]["key"], "scoring": SCORING_VERSION}
    saved = folder / "metrics.json"
    if saved.is_file():
        previous = json.loads(saved.read_text())
        if {k: previous.get(k) for k in stamp} == stamp:
            costs = variant_costs(report, cache)
            return [{**row, **costs[row["variant"]]} for row in previous["rows"]], stamp, report
    return None, stamp, report


def score_case(case, folder: Path, head: dict, cache: Path) -> tuple[list[dict], bool]:
    """The case's rows (one per variant), and whether they come from the ``metrics.json`` of
    an earlier run that scored this very cook."""
    import numpy as np

    from hairgraph.artifacts.camera import ARTIFACT as CAMERA
    from hairgraph.fidelity.evaluate import score_with_orders, truth_of
    from hairgraph.fidelity.metrics import order_accuracy
    from hairgraph.usd_io import read_strands

    rows, stamp, report = saved_rows(folder, cache)
    if rows is not None:
        return rows, True
    costs = variant_costs(report, cache)
    camera = CAMERA.read(folder / "camera.camera.usda", [])
    view = (case.style, case.yaw, case.pitch)
    if view not in _TRUTHS:
        _TRUTHS.clear()  # cases come view by view: keep one
        _SCORED.clear()
        _TRUTHS[view] = truth_of(camera, read_strands(folder / "hair.hair.usdc"), head)
    truth = _TRUTHS[view]
    rows, orders = [], []
    for variant, (layer, _) in VARIANT_LAYERS.items():
        strands = read_strands(folder / layer)
        digest = strands_digest(strands)
        if digest not in _SCORED:
            _SCORED[digest] = score_with_orders(truth, camera, strands, head)
        metrics, variant_orders = _SCORED[digest]
        orders.append(variant_orders)
        rows.append({"case": case.id, "style": case.style, "yaw": case.yaw,
                     "pitch": case.pitch, "strokes": "auto" if case.auto else case.strokes,
                     "variant": variant, **metrics, **costs[variant]})
    # depth order again on the pairs every variant covers: a variant that covers more of the
    # photo is otherwise judged on more, and harder, pairs than one that covers less
    common = np.logical_and.reduce([o >= 0 for o in orders])
    for row, variant_orders in zip(rows, orders, strict=True):
        row["depth_common_pct"] = order_accuracy(variant_orders, common)[0]
    atomic_write_text(folder / "metrics.json", json.dumps({**stamp, "rows": rows}, indent=1))
    return rows, False


#: Size of a montage panel, as a fraction of the photo's (the panels are rendered at it).
MONTAGE_SCALE = 0.5
#: Where the side view puts the head's origin in a 768 px photo's frame, px.
SIDE_HEAD_PX = (383.5, 350.0)


def montage(case, folder: Path, head: dict, path: Path) -> None:
    """photo | ground truth | baseline | full, through the photo's camera and from the side,
    each panel rendered at :data:`MONTAGE_SCALE` of the photo's size."""
    import cv2
    import numpy as np

    from hairgraph.artifacts.camera import ARTIFACT as CAMERA
    from hairgraph.fidelity.evaluate import render_through
    from hairgraph.hair.pose import manual_camera
    from hairgraph.hair.render_photo import linear_to_display
    from hairgraph.image_io import read_image, write_png
    from hairgraph.usd_io import read_strands

    camera = scaled_camera(CAMERA.read(folder / "camera.camera.usda", []), MONTAGE_SCALE)
    head_px = [(c + 0.5) * MONTAGE_SCALE - 0.5 for c in SIDE_HEAD_PX]
    side = manual_camera(camera.image_size, 90.0, 0.0, 0.0, camera.scale, head_px)
    layers = ("hair.hair.usdc", VARIANT_LAYERS["baseline"][0], VARIANT_LAYERS["full"][0])
    strands = [read_strands(folder / name) for name in layers]
    photo = read_image(folder / "photo.photo.png").pixels[..., :3]
    photo = np.round(cv2.resize(photo, camera.image_size, interpolation=cv2.INTER_AREA) * 255)
    rows = []
    for cam in (camera, side):
        shots = [linear_to_display(render_through(cam, s, head).image) for s in strands]
        first = photo.astype(np.uint8) if cam is camera else np.full_like(shots[0], 255)
        rows.append(np.concatenate([first, *shots], axis=1))
    path.parent.mkdir(parents=True, exist_ok=True)
    write_png(path, np.ascontiguousarray(np.concatenate(rows, axis=0)))


def scaled_camera(camera, f: float):
    """A weak-perspective ``camera`` for an image ``f`` times its size: the same view (pixel
    centres on integers, as :class:`~hairgraph.hair.camera.WeakPerspectiveCamera` has them)."""
    from hairgraph.hair.camera import WeakPerspectiveCamera

    w, h = camera.image_size
    return WeakPerspectiveCamera(camera.R, camera.t, camera.scale * f, (camera.tu + 0.5) * f - 0.5,
                                 (camera.tv + 0.5) * f - 0.5, round(w * f), round(h * f))


#: What a scored case folder keeps without ``--keep-layers``: its reports and pictures (the
#: layers stay in the cache; a re-run re-scores nothing whose ``metrics.json`` matches).
KEPT = (".json", ".png", ".svg")


def prune(folder: Path) -> None:
    """Delete a scored case folder's layers, fields and images (100 MB a case)."""
    for f in folder.iterdir():
        if f.is_file() and f.suffix not in KEPT:
            f.unlink()


@dataclass(frozen=True)
class CaseResult:
    """One case as its worker leaves it: its rows (one per variant) and whether an earlier
    run scored them (``resumed``), or the one-line ``error`` of a cook that failed (the
    automatic strokes may propose a stroke no example explains) and no rows."""

    case: object
    seconds: float
    rows: list = field(default_factory=list)
    resumed: bool = False
    error: str | None = None


def run_view(cases, database: Path, out: Path, cache: Path, montages: bool,
             keep_layers: bool = False) -> list[CaseResult]:
    """Cook and score the cases of one view (a worker's job: they share its ground truth)."""
    from hairgraph.database import Database
    from hairgraph.errors import DataError

    head = Database(database).head_mesh()
    done = []
    for case in cases:
        try:
            folder, seconds = cook_case(case, database, out, cache)
        except DataError as exc:  # a result of the benchmark, not the end of the run
            done.append(CaseResult(case, 0.0, error=str(exc)))  # it wrote no case folder
            continue
        rows, resumed = score_case(case, folder, head, cache)
        picture = out / "montages" / f"{case.id}.png"
        if montages and not (resumed and picture.exists()):
            montage(case, folder, head, picture)
        if not keep_layers:
            prune(folder)
        done.append(CaseResult(case, seconds, rows, resumed))
    return done


def by_view(cases) -> list[list]:
    """The cases grouped by (style, yaw, pitch), in order."""
    groups: dict = {}
    for case in cases:
        groups.setdefault((case.style, case.yaw, case.pitch), []).append(case)
    return list(groups.values())


def run_cases(cases, database: Path, out: Path, cache: Path, jobs: int, montages: bool,
              keep_layers: bool = False):
    """(every case's rows, {case id: error} of the cases whose cook failed, how many were
    scored by an earlier run), the views spread over ``jobs`` worker processes (each cook is
    a process of its own, mostly on one core; a killed run's workers end with it); prints
    a line per case as it lands."""
    from concurrent.futures import as_completed

    from hairgraph.parallel import process_pool

    rows, failed, k, resumed = [], {}, 0, 0
    with process_pool(jobs) as pool:
        futures = [pool.submit(run_view, view, database, out, cache, montages, keep_layers)
                   for view in by_view(cases)]
        for future in as_completed(futures):
            for result in future.result():
                k, resumed, case = k + 1, resumed + result.resumed, result.case
                if result.error is not None:
                    failed[case.id] = result.error
                    print(f"[{k}/{len(cases)}] {case.id}: FAILED: {result.error}", flush=True)
                    continue
                rows += result.rows
                full = result.rows[-1]
                print(f"[{k}/{len(cases)}] {case.id}: cook {result.seconds:.0f} s; full: "
                      "orientation "
                      f"{full['orientation_deg']:.1f} deg, IoU {full['silhouette_iou']:.3f}, "
                      f"3D IoU {full['occupancy_iou']:.3f}", flush=True)
    order = {case.id: i for i, case in enumerate(cases)}
    return sorted(rows, key=lambda r: order[r["case"]]), failed, resumed


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 cases instead of the matrix")
    parser.add_argument("--out", type=Path, default=REPO / "fidelity")
    parser.add_argument("--cache", type=Path, default=None, help="default: OUT/cache")
    parser.add_argument("--database", type=Path, default=None,
                        help="a database built without the held-out styles (default: build "
                             "it through the cache); its build params must exclude them")
    parser.add_argument("--jobs", type=int, default=2,
                        help="views cooked and scored at once (default 2, one a core)")
    parser.add_argument("--no-montages", action="store_true")
    parser.add_argument("--keep-layers", action="store_true",
                        help="keep every case's layers in OUT/cases (100 MB a case)")
    parser.add_argument("--no-auto", action="store_true",
                        help="skip the automatic-stroke cases (one per view, after the matrix)")
    parser.add_argument("--auto", action="store_true",
                        help="with --quick: the 3 cases' automatic-stroke twins too")
    parser.add_argument("--rescore", action="store_true",
                        help="cook and score nothing: rebuild OUT/results.* from OUT/cases "
                             "(each case's cook report and saved metrics), e.g. after a "
                             "change to how a variant's seconds and memory are counted; the "
                             "times are those of the run in OUT/results.json (--database: the "
                             "one it used, for the notes, if results.json does not say)")
    args = parser.parse_args()

    from hairgraph.fidelity.cases import all_cases, auto_cases, quick_cases

    out, cache = args.out.resolve(), (args.cache or args.out / "cache").resolve()
    if args.rescore:
        return rescore(out, cache, args.database)
    out.mkdir(parents=True, exist_ok=True)
    jobs, montages = max(1, args.jobs), not args.no_montages
    start = time.perf_counter()
    database = (held_out_database(args.database) if args.database
                else build_database(out, cache))
    built = time.perf_counter() - start
    cases = quick_cases() if args.quick else all_cases()
    rows, failed, resumed = run_cases(cases, database, out, cache, jobs, montages,
                                      args.keep_layers)
    matrix = time.perf_counter() - start - built
    if args.quick:
        auto = [replace(c, auto=True) for c in cases] if args.auto else []
    else:
        auto = [] if args.no_auto else auto_cases()
    if auto:
        auto_rows, auto_failed, auto_resumed = run_cases(auto, database, out, cache, jobs,
                                                         montages, args.keep_layers)
        rows, failed = rows + auto_rows, {**failed, **auto_failed}
        resumed += auto_resumed
    wall = time.perf_counter() - start
    timing = {"wall_s": wall, "database_s": built, "matrix_s": matrix, "jobs": jobs,
              "traced_cases": len(cases), "auto_cases": len(auto), "quick": args.quick,
              "database": str(args.database) if args.database else None}
    write_results(out, rows, failed, timing, resumed)
    return 0


def write_results(out: Path, rows: list, failed: dict, timing: dict, resumed: int,
                  rescored: bool = False) -> None:
    """``OUT/results.json``, ``OUT/results.md`` and the plots, for the rows of a run whose
    times (and counts, database, jobs) ``timing`` holds."""
    from hairgraph.fidelity import report

    atomic_write_text(out / "results.json", json.dumps(
        {"rows": rows, "failed": failed, **timing}, indent=1))
    wall, built, matrix = timing["wall_s"], timing["database_s"], timing["matrix_s"]
    database_note = (f"on the database {timing['database']} built before" if timing["database"]
                     else f"the database {built / 60:.1f} min")
    database_note += " (without the held-out styles: hairgraph/fidelity/split.py)"
    notes = [f"{timing['traced_cases']} cases with traced strokes in {matrix / 60:.1f} min on "
             f"this machine ({'--quick' if timing['quick'] else 'the full matrix'}, "
             f"{timing['jobs']} at once), {timing['auto_cases']} with automatic strokes in "
             f"{(wall - built - matrix) / 60:.1f} min more, {database_note}. Seconds and peak "
             "memory per variant are the cook's own, summed (seconds) or the largest (memory) "
             "over the method's nodes its layer depends on: NearestExample's in every variant "
             "(the baseline is that node; the others take its ranking), and for a node taken "
             "from the cache, what its cache entry recorded."]
    if rescored:
        notes[0] += (" The rows were re-derived from the cases' cook reports and saved metrics "
                     "(`--rescore`, nothing cooked): the times above are those of the run that "
                     "cooked them.")
    elif resumed:
        notes[0] += (f" {resumed} of the cases were scored by an earlier run on the same "
                     "cache (their metrics.json matched the cook): the times above are this "
                     "run's, not theirs.")
    if failed:
        notes += ["", f"{len(failed)} case(s) failed to cook and are in no mean:", "",
                  *(f"* `{case}`: {error}" for case, error in failed.items())]
    atomic_write_text(out / "results.md", report.markdown(rows, "Fidelity benchmark", notes))
    report.plots(rows, out)
    print(f"results: {out / 'results.md'} ({wall / 60:.1f} min"
          + (f"; {len(failed)} case(s) failed, listed there)" if failed else ")"))


def rescore(out: Path, cache: Path, database: Path | None) -> int:
    """``--rescore``: the results of ``OUT/results.json`` rebuilt from its cases' folders (each
    case's cook report and the metrics it saved), cooking and scoring nothing; its times kept.
    An error naming the case when a folder's metrics do not belong to its cook. ``database``:
    the one the run used, for the notes (when its results.json does not record it)."""
    from hairgraph.fidelity.cases import all_cases

    if not (out / "results.json").is_file():
        sys.exit(f"fidelity: --rescore: {out / 'results.json'}: no earlier run to rebuild")
    previous = json.loads((out / "results.json").read_text())
    ids = list(dict.fromkeys(row["case"] for row in previous["rows"]))
    rows = []
    for case_id in ids:
        folder = out / "cases" / case_id
        found = saved_rows(folder, cache)[0] if (folder / "cook.json").is_file() else None
        if found is None:
            sys.exit(f"fidelity: --rescore: {folder}: no cook report, or its metrics.json is "
                     "not that cook's: run without --rescore")
        rows += found
    matrix_ids = {c.id for c in all_cases()}
    every = [*ids, *previous["failed"]]
    traced = sum(1 for i in every if i in matrix_ids)
    timing = {"traced_cases": traced, "auto_cases": len(every) - traced,
              "quick": traced < len(matrix_ids),
              **{k: v for k, v in previous.items() if k not in ("rows", "failed")}}
    timing["database"] = str(database) if database else timing.get("database")
    write_results(out, rows, previous["failed"], timing, 0, rescored=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
