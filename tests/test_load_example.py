"""LoadExample on real grooms from other tools: explicit transforms and automatic alignment."""

import json

import numpy as np

from hairgraph.cook import Cooker
from hairgraph.examples import ExampleSet
from hairgraph.graph import load_graph
from hairgraph.standard import load_standard, standard_geometry

from helpers import fixture_registry, write


def run(tmp_path, text):
    g = write(tmp_path / "g.yaml", text)
    out = tmp_path / "out"
    Cooker(load_graph(g, registry=fixture_registry()), cache_dir=tmp_path / "c").run(out)
    return out


def test_sintel_groom_is_fitted_onto_the_standard_scalp(tmp_path, shared_data):
    out = run(tmp_path, f"""
        hairgraph: 1
        nodes:
          sintel:
            type: LoadExample
            params: {{path: {shared_data}/sintel/sintel_hair.tfx, align: auto_scale}}
    """)
    examples = ExampleSet.open(out / "sintel.examples")
    assert examples.names == ["sintel_hair"]
    hair = examples.strands(0)
    assert hair.num_strands == 228
    source = examples.entries[0]["source"]
    assert source["align_rms_mm"] < 5.0  # roots within a few mm of the standard scalp
    # The groom now has a human head's size: a cranium-wide root region, metres-ish to mm.
    roots = hair.points[hair.offsets[:-1]]
    width = roots[:, 0].max() - roots[:, 0].min()
    assert 100.0 < width < 220.0, width
    from hairgraph.node import Context

    ctx = Context(node="x", inputs={}, params={}, workdir=tmp_path)
    head, _, sdf = load_standard(standard_geometry(ctx, 10000, 0))
    d, _ = sdf.sample(roots.astype(np.float64))
    assert np.median(np.abs(d)) < 5.0


def test_explicit_transform_and_folder_glob(tmp_path, shared_data):
    out = run(tmp_path, f"""
        hairgraph: 1
        nodes:
          tails:
            type: LoadExample
            params: {{path: "{shared_data}/formats/ponytail_*.tfx", scale: 2.0,
                      translate: [0, -100, 0]}}
    """)
    examples = ExampleSet.open(out / "tails.examples")
    assert examples.names == ["ponytail_back", "ponytail_front_top", "ponytail_side",
                              "ponytail_tail"]
    assert [e["strands"] for e in examples.entries] == [517, 876, 3066, 474]
    from hairgraph.formats import read_hair

    raw = read_hair(shared_data / "formats" / "ponytail_back.tfx").points
    assert np.allclose(examples.strands(0).points, raw * 2.0 + [0, -100, 0], atol=1e-3)
    index = json.loads((out / "tails.examples" / "examples.json").read_text())
    assert index["examples"][0]["source"]["scale"] == 2.0
