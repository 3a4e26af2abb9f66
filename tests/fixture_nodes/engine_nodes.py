"""Node types used only by the engine tests (loaded through HAIRGRAPH_NODE_PATH)."""

import os
import time

import numpy as np

from hairgraph.errors import NodeFailure
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param
from hairgraph.strands import Strands


def _line_strands(count: int, points: int, value: float) -> Strands:
    t = np.linspace(0.0, 1.0, points, dtype=np.float32)
    x = np.zeros((count, points, 3), dtype=np.float32)
    x[..., 0] = np.arange(count, dtype=np.float32)[:, None]
    x[..., 1] = value + 10.0 * t[None, :]
    return Strands.from_fixed(x)


class MakeStrands(Node):
    """Make `count` straight strands whose y starts at `value` (test data)."""

    version = 1
    outputs = [Output("hair", "Strands", "straight strands")]
    params = [
        Param("count", "int", default=4, minimum=1, doc="number of strands"),
        Param("points", "int", default=5, minimum=2, doc="points per strand"),
        Param("value", "float", default=0.0, doc="y of the roots", unit="mm"),
        Param("sleep", "float", default=0.0, minimum=0.0, doc="seconds to wait first", unit="s"),
    ]

    def compute(self, ctx: Context) -> dict:
        steps = 10
        for i in range(steps):
            time.sleep(ctx.params["sleep"] / steps)
            ctx.progress((i + 1) / steps, f"step {i + 1}/{steps}")
        counter = os.environ.get("HAIRGRAPH_TEST_COUNTER")
        if counter:
            with open(counter, "a") as f:
                f.write(f"{ctx.node}\n")
        p = ctx.params
        return {"hair": _line_strands(p["count"], p["points"], p["value"])}


class Offset(Node):
    """Move strands by `dy` along y (test data)."""

    version = 1
    inputs = [Input("hair", "Strands", "strands to move")]
    outputs = [Output("hair", "Strands", "moved strands")]
    params = [Param("dy", "float", default=1.0, doc="offset along y", unit="mm")]

    def compute(self, ctx: Context) -> dict:
        counter = os.environ.get("HAIRGRAPH_TEST_COUNTER")
        if counter:
            with open(counter, "a") as f:
                f.write(f"{ctx.node}\n")
        hair = ctx.inputs["hair"]
        pts = hair.points.copy()
        pts[:, 1] += ctx.params["dy"]
        (ctx.workdir / "note.txt").write_text(f"moved by {ctx.params['dy']}\n")
        return {"hair": Strands(points=pts, counts=hair.counts, primvars=hair.primvars)}


class CountLines(Node):
    """Count the lines of a text file (a node that reads a file named by a path param)."""

    version = 1
    outputs = [Output("count", "Json", "number of lines")]
    params = [Param("path", "path", doc="the text file")]

    def compute(self, ctx: Context) -> dict:
        text = open(ctx.params["path"]).read()
        if "bad" in text:
            raise NodeFailure("the file says bad", field="params.path")
        return {"count": len(text.splitlines())}


class Explode(Node):
    """Fail with an internal error (tests the exit code 1 path)."""

    version = 1
    outputs = [Output("count", "Json", "never produced")]

    def compute(self, ctx: Context) -> dict:
        raise ZeroDivisionError("boom")


class Pair(Node):
    """Two outputs (tests 'node.output' references)."""

    version = 1
    inputs = [Input("a", "Strands", "first"), Input("b", "Strands", "second", optional=True)]
    outputs = [Output("left", "Strands", "a"), Output("right", "Strands", "a again")]

    def compute(self, ctx: Context) -> dict:
        return {"left": ctx.inputs["a"], "right": ctx.inputs["a"]}


class Pieces(Node):
    """Build `count` pieces through ctx.memo, failing at piece `fail_at` (tests resuming)."""

    version = 1
    outputs = [Output("count", "Json", "number of pieces")]
    params = [
        Param("count", "int", default=4, minimum=1, doc="pieces to build"),
        Param("fail_at", "int", default=-1, doc="raise while building this piece (-1: never)"),
    ]

    def compute(self, ctx: Context) -> dict:
        total = 0
        for i in range(ctx.params["count"]):
            def build(folder, i=i):
                if i == ctx.params["fail_at"]:
                    raise NodeFailure(f"piece {i} failed")
                with open(os.environ["HAIRGRAPH_TEST_COUNTER"], "a") as f:
                    f.write(f"built {i}\n")
                (folder / "piece.txt").write_text(str(i * i))

            total += int((ctx.memo({"i": i}, build) / "piece.txt").read_text())
        return {"count": total}
