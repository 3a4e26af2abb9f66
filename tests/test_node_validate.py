"""Node.validate: combinations that cannot cook fail at `hairgraph check`, before any cook."""

from __future__ import annotations

from textwrap import dedent

import numpy as np
import pytest

from hairgraph import cli
from hairgraph.image_io import write_png

from helpers import write

CASES = [
    ("orient_even_kernel", """
        photo: {type: Photo, params: {path: p.png}}
        mask: {type: HairMask, inputs: {image: photo}, params: {path: p.png}}
        orient: {type: OrientationMap, inputs: {image: photo, mask: mask},
                 params: {kernel_size: 16}}
     """, "node 'orient': params.kernel_size: kernel_size must be odd"),
    ("unknown_builtin_database", """
        db: {type: OpenDatabase, params: {path: "builtin:nope"}}
     """, "node 'db': params.path: unknown built-in database builtin:nope"),
    ("not_a_database", """
        db: {type: OpenDatabase, params: {path: "."}}
     """, "not a hairgraph database"),
    ("no_hair_files", """
        ex: {type: LoadExample, params: {path: "."}}
     """, "node 'ex': params.path: no supported hair file"),
]


@pytest.mark.parametrize("name,nodes,message", CASES, ids=[c[0] for c in CASES])
def test_check_fails_before_cooking(tmp_path, capsys, name, nodes, message):
    write_png(tmp_path / "p.png", np.zeros((8, 8), np.uint8))
    graph = write(tmp_path / "g.yaml", "hairgraph: 1\nnodes:\n" + _indent(nodes))
    code = cli.main(["check", str(graph)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    assert message in err[0] and "g.yaml:" in err[0]
    assert not (tmp_path / ".hairgraph").exists()  # nothing cooked, no cache made


def _indent(nodes: str) -> str:
    return "".join("  " + line + "\n" for line in dedent(nodes).strip().splitlines())
