"""Node.unused_inputs: inputs a node's params do not read are disconnected at load time."""

import cv2
import numpy as np
import pytest

from hairgraph.errors import GraphError
from hairgraph.graph import load_graph
from tests.helpers import write

GRAPH = """
hairgraph: 1
params:
  mask_method: {type: string, default: file}
  loop: {type: path, default: s.svg}
nodes:
  photo: {type: Photo, params: {path: photo.png}}
  strokes: {type: Strokes, inputs: {image: photo}, params: {path: s.svg}}
  pose: {type: ManualCamera, params: {width: 64, height: 64}}
  mask:
    type: HairMask
    inputs: {image: photo, strokes: strokes, camera: pose.camera}
    params: {method: "${mask_method}", path: mask.png}
  orient: {type: OrientationMap, inputs: {image: photo, mask: mask}}
  loop:
    type: Strokes
    inputs: {image: photo, map: orient, mask: mask, camera: pose.camera}
    params: {path: "${loop}"}
"""


@pytest.fixture()
def folder(tmp_path):
    cv2.imwrite(str(tmp_path / "photo.png"), np.zeros((64, 64, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "mask.png"), np.full((64, 64), 255, np.uint8))
    write(tmp_path / "s.svg", '<svg xmlns="http://www.w3.org/2000/svg" width="64" height="64">'
          '<path d="M 10 10 L 10 50"/></svg>')
    return tmp_path


def test_a_mask_file_does_not_depend_on_the_strokes_or_the_camera(folder):
    graph = load_graph(write(folder / "g.yaml", GRAPH))
    assert set(graph.nodes["mask"].inputs) == {"image"}
    assert graph.needed_for("mask") == ["photo", "mask"]
    grab = load_graph(folder / "g.yaml", overrides={"mask_method": "grabcut"})
    assert set(grab.nodes["mask"].inputs) == {"image", "strokes", "camera"}
    assert set(grab.needed_for("mask")) == {"photo", "strokes", "pose", "mask"}


def test_a_cycle_through_a_disconnected_input_is_no_cycle(folder):
    # loop -> mask -> loop when the mask's strokes are the automatic ones: a cycle only when
    # both read their inputs (automatic strokes, a GrabCut mask)
    write(folder / "g.yaml", GRAPH.replace("strokes: strokes,", "strokes: loop,"))
    graph = load_graph(folder / "g.yaml")
    assert set(graph.nodes["loop"].inputs) == {"image"} == set(graph.nodes["mask"].inputs)
    auto = load_graph(folder / "g.yaml", overrides={"loop": "auto"})
    assert set(auto.nodes["loop"].inputs) == {"image", "map", "mask", "camera"}
    assert "loop" not in auto.needed_for("mask")
    grab = load_graph(folder / "g.yaml", overrides={"mask_method": "grabcut"})
    assert set(grab.nodes["mask"].inputs) == {"image", "strokes", "camera"}
    with pytest.raises(GraphError, match="cycle: mask -> loop -> mask"):
        load_graph(folder / "g.yaml", overrides={"mask_method": "grabcut", "loop": "auto"})
