"""The Inspect node's statistics and the strand statistics they come from."""

import numpy as np

from hairgraph.cook import Cooker
from hairgraph.graph import load_graph
from hairgraph.hair.stats import strand_statistics

from helpers import fixture_registry, write


def test_statistics_of_known_strands():
    # Two strands: a 3-point polyline of length 10 + 20, and a 2-point one of length 5.
    points = np.array([[0, 0, 0], [10, 0, 0], [10, 20, 0], [1, 1, 1], [1, 1, 6]], float)
    stats = strand_statistics(points, np.array([3, 2]))
    assert stats["strands"] == 2 and stats["points"] == 5
    assert stats["length_mm"]["max"] == 30.0 and stats["length_mm"]["mean"] == 17.5
    assert stats["bounds_mm"] == {"min": [0.0, 0.0, 0.0], "max": [10.0, 20.0, 6.0]}
    assert stats["points_per_strand"] == {"min": 2, "max": 3}
    points[1, 0] = np.nan
    assert strand_statistics(points, np.array([3, 2]))["non_finite_points"] == 1


def test_inspect_node_writes_stats_and_preview(tmp_path):
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          make: {type: MakeStrands, params: {count: 7, points: 4}}
          look: {type: Inspect, inputs: {hair: make}, params: {size: 96}}
    """)
    out = tmp_path / "out"
    Cooker(load_graph(g, registry=fixture_registry()), cache_dir=tmp_path / "c").run(out)
    import json

    stats = json.loads((out / "look.stats.json").read_text())["value"]
    assert stats["strands"] == 7 and abs(stats["length_mm"]["mean"] - 10.0) < 1e-4
    from PIL import Image  # noqa: F401  (pyvista brings pillow)

    img = Image.open(out / "look.preview.png")
    assert img.size == (192, 96)  # front and side, 96 px each
