"""GenerateCurves: a procedural tuft of curly strands on a sphere, for demos and tests."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param


class GenerateCurves(Node):
    """Generate curly strands growing from a spherical cap (demo data, no database needed)."""

    version = 1
    outputs = [Output("hair", "Strands", "the generated strands")]
    params = [
        Param("count", "int", default=10000, minimum=1, maximum=1_000_000, unit="strands",
              doc="number of strands"),
        Param("points", "int", default=60, minimum=2, maximum=10_000, unit="points",
              doc="points per strand as generated (unevenly spaced on purpose)"),
        Param("length", "float", default=150.0, minimum=1.0, unit="mm",
              doc="mean length of the centreline (curls add to the arc length)"),
        Param("curl_radius", "float", default=6.0, minimum=0.0, unit="mm",
              doc="radius of the curls (0 for straight strands)"),
        Param("seed", "int", default=0, minimum=0, doc="random seed"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair.tuft import curly_tuft
        from hairgraph.strands import Strands

        p = ctx.params
        points, roots = curly_tuft(p["count"], p["points"], p["length"], p["curl_radius"],
                                   p["seed"])
        return {"hair": Strands.from_fixed(
            points, primvars={"rootIndex": roots},
            metadata={"generator": "GenerateCurves", "params": dict(p)})}
