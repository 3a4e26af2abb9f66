"""The fidelity benchmark's case matrix and its report (tables, winners, plots)."""

import math
from pathlib import Path

import yaml

from hairgraph.fidelity import report
from hairgraph.fidelity.cases import all_cases, auto_cases, quick_cases
from hairgraph.fidelity.split import held_out_names

REPO = Path(__file__).resolve().parents[1]
#: Node types of the method (what a variant's seconds and memory count); the others make the
#: case's inputs (database, style, camera, photo, strokes).
METHOD_TYPES = {"NearestExample", "Retrieve", "Combine", "Grow", "Cut", "Deform2D", "HelixFit",
                "Skin", "OrientationMap"}


def _benchmark():
    """benchmarks/fidelity.py as a module (a script, not a package)."""
    import importlib.util
    import sys

    if "fidelity_benchmark" not in sys.modules:
        spec = importlib.util.spec_from_file_location("fidelity_benchmark",
                                                      REPO / "benchmarks" / "fidelity.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclasses look their module up there
        spec.loader.exec_module(module)
    return sys.modules["fidelity_benchmark"]


def test_the_matrix_covers_every_style_view_and_stroke_count_once():
    cases = all_cases()
    assert len(cases) == len(held_out_names()) * 4 * 3
    assert len({c.id for c in cases}) == len(cases)
    assert {c.yaw for c in cases} >= {0.0, 30.0, 60.0} and {c.pitch for c in cases} != {0.0}
    assert {c.strokes for c in cases} == {3, 6, 12}
    assert len({c.color for c in cases}) > 1 and len({c.light for c in cases}) > 1
    assert len(quick_cases()) == 3 and set(quick_cases()) <= set(cases)
    auto = auto_cases()  # every view once more, with automatic strokes
    assert len(auto) == len(cases) // 3 and all(c.auto for c in auto)
    assert {(c.style, c.yaw, c.pitch) for c in auto} == {(c.style, c.yaw, c.pitch) for c in cases}
    assert not {c.id for c in auto} & {c.id for c in cases}
    assert auto[0].params("/db")["auto"] == "true" and cases[0].params("/db")["auto"] == "false"


def test_case_params_are_the_fidelity_graphs_params():
    graph = yaml.safe_load((REPO / "pipelines" / "fidelity.yaml").read_text())
    assert set(all_cases()[0].params("/db")) == set(graph["params"])


def _rows():
    """Two cases x two variants with known metrics."""
    rows = []
    for case, strokes, yaw in (("a", 3, 0.0), ("b", 12, 30.0)):
        for variant, good in (("baseline", 0.0), ("full", 1.0)):
            rows.append({"case": case, "style": case, "yaw": yaw, "pitch": 0.0,
                         "strokes": strokes, "variant": variant,
                         "orientation_deg": 30.0 - 10 * good - (strokes == 12) * 4,
                         "silhouette_iou": 0.5 + 0.3 * good, "depth_accuracy_pct": 60.0,
                         "occupancy_iou": 0.2 + 0.2 * good, "chamfer_mm": 9.0 - 3 * good,
                         "precision_pct": {"2": 20.0 + 10 * good, "5": 40.0, "10": 70.0},
                         "recall_pct": {"2": 8.0 - 2 * good, "5": 25.0, "10": 55.0},
                         "fscore_pct": {"2": 10.0, "5": 30.0 + 20 * good, "10": 60.0},
                         "seconds": 1.0 + 9 * good, "peak_mb": 500.0,
                         "depth_coverage_pct": 90.0, "depth_common_pct": 70.0 + 5 * good})
    rows[0]["depth_accuracy_pct"] = float("nan")  # a case with no covered pair
    return rows


def test_means_skip_nans_and_winners_know_which_way_is_better():
    means = report.means(_rows())
    assert means["full"]["orientation_deg"] == 18.0
    assert means["baseline"]["depth_accuracy_pct"] == 60.0  # the NaN is skipped
    assert means["full"]["fscore_5"] == 50.0
    assert means["full"]["precision_2"] == 30.0 and means["baseline"]["recall_2"] == 8.0
    win = report.winners(means)
    assert win["precision_2"] == "full" and win["recall_2"] == "baseline"
    assert win["orientation_deg"] == "full" and win["silhouette_iou"] == "full"
    assert win["chamfer_mm"] == "full" and win["seconds"] == "baseline"
    per_strokes = report.means([r for r in _rows() if r["variant"] == "full"], "strokes")
    assert per_strokes[12]["orientation_deg"] == 16.0


def test_markdown_has_the_tables_and_the_winners():
    text = report.markdown(_rows(), "Fidelity", ["note"])
    assert text.startswith("# Fidelity") and "note" in text
    assert "| full (d)" in text and "| baseline (a)" in text
    assert "orient. err. °: **full**" in text and "s: **baseline**" in text
    assert "R@2 mm %: **baseline**" in text and "P@2 mm %: **full**" in text
    assert "## Full pipeline per strokes" in text and "| a full |" in text
    assert "nan" not in text.lower()


def test_automatic_strokes_sit_beside_the_traced_counts_not_in_the_means():
    rows = _rows()
    auto = [dict(r, case="c", strokes="auto", orientation_deg=80.0) for r in rows[2:]]
    text = report.markdown(rows + auto, "Fidelity")
    assert report.means(report.traced(rows + auto)) == report.means(rows)
    per_strokes = text.split("## Full pipeline per strokes")[1].split("##")[0]
    lines = [ln for ln in per_strokes.splitlines() if ln.startswith("| ") and "strokes" not in ln]
    assert [ln.split("|")[1].strip() for ln in lines] == ["3", "12", "auto"]
    assert "| 80.0 |" in lines[-1] and "| c full |" in text


def test_plots_are_pngs(tmp_path):
    files = report.plots(_rows(), tmp_path)
    assert [f.name for f in files] == ["per_variant.png", "per_strokes.png", "per_yaw.png"]
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not math.isnan(report.means(_rows())["full"]["silhouette_iou"])


def test_each_variant_costs_every_method_node_its_layer_depends_on():
    """A variant's seconds and memory count exactly the method's nodes upstream of its layer
    in pipelines/fidelity.yaml, for traced strokes (ChooseStrokes then drops its auto input):
    the structure takes NearestExample's ranking, so it counts the baseline's node."""
    graph = yaml.safe_load((REPO / "pipelines" / "fidelity.yaml").read_text())["nodes"]

    def upstream(name: str, seen: set) -> set:
        if name not in seen:
            seen.add(name)
            for key, source in graph[name].get("inputs", {}).items():
                if not (graph[name]["type"] == "ChooseStrokes" and key == "auto"):
                    upstream(source.split(".")[0], seen)
        return seen

    layers = _benchmark().VARIANT_LAYERS
    for variant, (layer, counted) in layers.items():
        want = {n for n in upstream(layer.split(".")[0], set())
                if graph[n]["type"] in METHOD_TYPES}
        assert sorted(counted) == sorted(want), variant
    assert "baseline" in layers["structure"][1]


def test_variant_costs_sum_seconds_and_take_the_largest_memory(tmp_path):
    bench = _benchmark()
    names = {n for _, nodes in bench.VARIANT_LAYERS.values() for n in nodes}
    report = {"nodes": {n: {"status": "cooked", "seconds": 1.0 + i,
                            "peak_memory_mb": 100.0 * (i + 1)}
                        for i, n in enumerate(sorted(names))}}
    costs = bench.variant_costs(report, tmp_path)
    for variant, (_, nodes) in bench.VARIANT_LAYERS.items():
        mine = [report["nodes"][n] for n in nodes]
        assert costs[variant]["seconds"] == sum(n["seconds"] for n in mine)
        assert costs[variant]["peak_mb"] == max(n["peak_memory_mb"] for n in mine)
    assert costs["full"]["seconds"] > costs["structure"]["seconds"] > costs["baseline"]["seconds"]


def test_a_montage_camera_at_half_size_sees_what_the_photo_camera_sees():
    """scaled_camera: a point at pixel centre (u, v) of the photo lands on (u + 0.5) f - 0.5
    of the image f times the size (the same pixel, its centre), and the image is f times
    the size."""
    import numpy as np

    from hairgraph.hair.pose import manual_camera

    camera = manual_camera((768, 640), 30.0, -10.0, 5.0, 2.2, (380.0, 300.0))
    half = _benchmark().scaled_camera(camera, 0.5)
    assert half.image_size == (384, 320)
    points = np.random.default_rng(0).uniform(-120.0, 120.0, (50, 3))
    uv, depth = camera.project(points)
    uv_half, depth_half = half.project(points)
    np.testing.assert_allclose(uv_half, (uv + 0.5) * 0.5 - 0.5, atol=1e-9)
    np.testing.assert_allclose(depth_half, depth)
