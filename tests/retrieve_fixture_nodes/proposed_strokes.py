"""ProposedStrokes: a strokes JSON file marked as proposed, as Strokes {method: auto} marks
its own (a test fixture for Retrieve's handling of far proposed strokes)."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class ProposedStrokes(Node):
    """Output the strokes of a JSON strokes file, marked ``proposed``."""

    version = 1
    outputs = [Output("strokes", "Strokes", "the file's strokes, proposed")]
    params = [Param("path", "path", default=None, path_kind="file",
                    doc="a strokes JSON file (the Strokes artifact's form)")]

    def compute(self, ctx: Context) -> dict:
        from dataclasses import replace

        from hairgraph.artifacts.strokes import ARTIFACT

        return {"strokes": replace(ARTIFACT.read(ctx.params["path"], []), proposed=True)}
