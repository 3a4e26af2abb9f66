"""EmptyStrokes: a Strokes artifact without strokes (a test fixture for Retrieve's errors)."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class EmptyStrokes(Node):
    """Output a Strokes value with no strokes on an image of the given size."""

    version = 1
    outputs = [Output("strokes", "Strokes", "no strokes")]
    params = [
        Param("width", "int", default=256, minimum=1, doc="image width"),
        Param("height", "int", default=256, minimum=1, doc="image height"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.artifacts.strokes import Strokes

        return {"strokes": Strokes([], (ctx.params["width"], ctx.params["height"]))}
