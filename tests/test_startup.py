"""What a command imports before it does any work (issue 8: a fully cached run in <= 1 s).

Registering node and artifact types, loading and checking a graph and computing its keys
must not import the heavy libraries (scipy ~0.3 s, numba ~0.3 s, OpenCV, OpenImageIO, USD,
VTK, OR-Tools, ...): a fully cached run reads no value, so it needs none of them. Each check
runs in a clean interpreter (a subprocess), since this test process has imported them all.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from helpers import REPO, write

#: Never imported to register types, load and check a graph or compute its keys.
HEAVY = ("scipy", "numba", "cv2", "OpenImageIO", "pyvista", "vtk", "ortools", "sklearn",
         "skimage", "pxr")

#: A fully cached run writes the run folder: the review stage needs USD when it is
#: (re)written, and a USD file named by a path param is keyed through its composition.
HEAVY_WITHOUT_USD = tuple(m for m in HEAVY if m != "pxr")

PIPELINES = sorted((REPO / "pipelines").glob("*.yaml"))


def imported_after(code: str, cwd: Path = REPO) -> set[str]:
    """The HEAVY top-level modules imported by ``code`` in a fresh interpreter."""
    script = textwrap.dedent(code) + textwrap.dedent(f"""
        import json, sys
        print(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          cwd=cwd)
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


def test_building_the_registries_imports_no_heavy_library():
    assert imported_after("""
        from hairgraph.artifacts import artifact_types
        from hairgraph.registry import build_registry

        reg = build_registry()
        assert len(reg.names()) > 10 and len(artifact_types()) > 10
    """) == set()


@pytest.mark.parametrize("pipeline", PIPELINES, ids=[p.stem for p in PIPELINES])
def test_loading_and_checking_a_shipped_graph_imports_no_heavy_library(pipeline):
    assert imported_after(f"""
        from pathlib import Path
        from hairgraph.cli import main

        assert main(["check", {str(pipeline)!r}]) == 0
    """) == set()


def test_the_keys_of_single_view_import_no_heavy_library(tmp_path):
    """Every key of single_view (the photo's, mask's and strokes' digests, the built-in
    database's catalogue source) and its cache lookup: what a fully cached run computes."""
    assert imported_after(f"""
        from pathlib import Path
        from hairgraph.cook import Cooker
        from hairgraph.graph import load_graph

        graph = load_graph(Path({str(REPO / "pipelines" / "single_view.yaml")!r}))
        cooker = Cooker(graph, cache_dir=Path({str(tmp_path / "cache")!r}))
        assert all(len(cooker.key(n)) == 64 and not cooker.is_cached(n) for n in graph.order)
    """) == set()


def test_the_value_classes_are_still_exported_by_the_artifact_modules():
    """The classes the artifact modules re-export are imported on first access only."""
    from hairgraph.artifacts import camera, field3d, image, orientation_map
    from hairgraph.hair.camera import Camera
    from hairgraph.hair.field import OrientationField
    from hairgraph.hair.orientation2d import OrientationMap
    from hairgraph.image_io import Image

    assert camera.Camera is Camera and field3d.OrientationField is OrientationField
    assert image.Image is Image and orientation_map.OrientationMap is OrientationMap
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        camera.Nope  # noqa: B018


def test_the_catalogue_files_are_found_without_importing_the_catalogue():
    from hairgraph.examples import catalogue_source_files
    from hairgraph_nodes._catalogue import catalogue_files

    assert catalogue_files() == catalogue_source_files()


GRAPH = """
    hairgraph: 1
    params:
      photo: {type: path, default: portrait.jpg}
    nodes:
      photo: {type: Photo, params: {path: "${photo}"}}
      mask:
        type: HairMask
        inputs: {image: photo.image}
        params: {method: file, path: portrait_mask.png}
      strokes: {type: Strokes, inputs: {image: photo.image}, params: {path: portrait.strokes.svg}}
"""


def test_a_fully_cached_run_imports_no_heavy_library(tmp_path):
    """The second run of a graph reading a photo, a mask and strokes (all cached) through
    the CLI: keys, lookups, the run folder, cook.json; nothing is read or written by the
    image or USD libraries."""
    for name in ("portrait.jpg", "portrait_mask.png", "portrait.strokes.svg"):
        (tmp_path / name).symlink_to(REPO / "pipelines" / "single_view" / name)
    graph = write(tmp_path / "g.yaml", GRAPH)
    args = ["run", "--progress", "none", str(graph), "-o", str(tmp_path / "out"), "--cache",
            str(tmp_path / "cache")]
    first = subprocess.run([sys.executable, "-m", "hairgraph.cli", *args],
                           capture_output=True, text=True, cwd=REPO)
    assert first.returncode == 0, first.stderr
    assert imported_after(f"""
        from hairgraph.cli import main

        assert main({args!r}) == 0
    """) == set()
    report = json.loads((tmp_path / "out" / "cook.json").read_text())
    assert report["cached"] == 3 and report["cooked"] == 0


def test_a_fully_cached_run_of_a_usd_graph_imports_only_usd(tmp_path):
    """A USD file named by a path param is keyed on every layer it composes (USD finds
    them) and the review stage is a USD layer: USD, but still none of the others."""
    from helpers import TWO_CURVES_USDA

    write(tmp_path / "g.usda", TWO_CURVES_USDA)
    graph = write(tmp_path / "rs.yaml", """
        hairgraph: 1
        nodes:
          read: {type: ReadStrands, params: {path: g.usda}}
          resample: {type: Resample, inputs: {hair: read}, params: {samples: 5}}
    """)
    args = ["run", "--progress", "none", str(graph), "-o", str(tmp_path / "out"), "--cache",
            str(tmp_path / "cache")]
    first = subprocess.run([sys.executable, "-m", "hairgraph.cli", *args],
                           capture_output=True, text=True, cwd=REPO)
    assert first.returncode == 0, first.stderr
    (tmp_path / "out" / "hair.usda").unlink()  # the review stage is written again
    assert imported_after(f"""
        from hairgraph.cli import main

        assert main({args!r}) == 0
    """) <= {"pxr"}
    assert (tmp_path / "out" / "hair.usda").is_file()
