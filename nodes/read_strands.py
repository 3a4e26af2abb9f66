"""ReadStrands: read a hair file (USD BasisCurves or any supported hair format)."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class ReadStrands(Node):
    """Read strands from a hair file: USD, .data, .hair, .tfx, .ply or .obj hair cards."""

    version = 1
    outputs = [Output("hair", "Strands", "the strands as stored in the file (USD: in mm)")]
    params = [
        Param("path", "path", doc="the hair file to read; `hairgraph formats` lists the "
              "supported extensions"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.formats import read_hair

        return {"hair": read_hair(ctx.params["path"])}
