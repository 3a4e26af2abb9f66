"""ChooseStrokes: a prefix of the given strokes, or the automatic ones whole."""

import numpy as np
import pytest

from hairgraph.artifacts.strokes import Strokes
from hairgraph.errors import NodeFailure
from hairgraph.node import Context
from hairgraph.testing import check_node_type
from hairgraph_nodes.choose_strokes import ChooseStrokes


def _strokes(n: int, offset: float = 0.0) -> Strokes:
    return Strokes(strokes=[np.array([[10.0 + k, 5.0 + offset], [10.0 + k, 40.0]], np.float32)
                            for k in range(n)], image_size=(64, 64))


def _choose(tmp_path, inputs: dict, **params):
    ctx = Context(node="strokes", inputs=inputs,
                  params={p.name: p.default for p in ChooseStrokes.params} | params,
                  workdir=tmp_path)
    return ChooseStrokes().compute(ctx)["strokes"]


def test_contract_and_unused_inputs():
    assert check_node_type(ChooseStrokes) == []
    assert ChooseStrokes.unused_inputs({"auto": False}) == {"auto"}
    assert ChooseStrokes.unused_inputs({"auto": True}) == set()


def test_a_prefix_in_order_or_all_when_fewer(tmp_path):
    given = _strokes(5)
    first = _choose(tmp_path, {"strokes": given}, count=3)
    assert len(first.strokes) == 3 and first.image_size == (64, 64)
    assert all(np.array_equal(a, b) for a, b in zip(first.strokes, given.strokes[:3], strict=True))
    assert len(_choose(tmp_path, {"strokes": given}, count=12).strokes) == 5


def test_auto_passes_the_automatic_strokes_whole(tmp_path):
    auto = _strokes(8, offset=1.0)
    out = _choose(tmp_path, {"strokes": _strokes(5), "auto": auto}, count=3, auto=True)
    assert out is auto
    with pytest.raises(NodeFailure, match="nothing feeds input 'auto'") as err:
        _choose(tmp_path, {"strokes": _strokes(5)}, auto=True)
    assert err.value.field == "inputs.auto"
