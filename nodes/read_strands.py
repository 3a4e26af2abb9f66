"""ReadStrands: read a hair file (USD BasisCurves or any supported hair format)."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class ReadStrands(Node):
    """Read strands from a hair file: USD BasisCurves, or any format `hairgraph convert` reads."""

    version = 1
    outputs = [Output("hair", "Strands", "the strands as stored in the file (mm if USD)")]
    params = [
        Param("path", "path", doc="the hair file to read (.usd/.usda/.usdc, and the other "
              "registered hair formats)"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair_files import read_hair_file

        return {"hair": read_hair_file(ctx.params["path"])}
