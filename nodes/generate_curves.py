"""GenerateCurves: a procedural tuft of curly strands on a sphere, for demos and tests."""

from hairgraph.limits import check_allocation
from hairgraph.node import Context, Node, Output
from hairgraph.params import Param

#: Bytes per generated point beyond the generator's working memory: the Strands and its
#: USD layer (points float32, plus the write's copies).
OUTPUT_BYTES_PER_POINT = 32


class GenerateCurves(Node):
    """Generate curly strands growing from a spherical cap (demo data, no database needed)."""

    version = 1
    outputs = [Output("hair", "Strands", "the generated strands")]
    params = [
        Param("count", "int", default=10000, minimum=1, maximum=1_000_000, unit="strands",
              doc="number of strands"),
        Param("points", "int", default=60, minimum=2, maximum=10_000, unit="points",
              doc="points per strand as generated (unevenly spaced on purpose); count × "
                  "points must fit in memory (about 256 bytes a point)"),
        Param("length", "float", default=150.0, minimum=1.0, unit="mm",
              doc="mean length of the centreline (curls add to the arc length)"),
        Param("curl_radius", "float", default=6.0, minimum=0.0, unit="mm",
              doc="radius of the curls (0 for straight strands)"),
        Param("seed", "int", default=0, minimum=0, doc="random seed"),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict[str, str | None]) -> None:
        """Refuse count × points that cannot fit in memory (known from the params alone)."""
        count = params.get("count", cls.param("count").default)
        points = params.get("points", cls.param("points").default)
        cls.check_memory(count, points)

    @classmethod
    def check_memory(cls, count: int, points: int) -> None:
        from hairgraph.hair.tuft import tuft_bytes

        check_allocation(tuft_bytes(count, points) + count * points * OUTPUT_BYTES_PER_POINT,
                         "GenerateCurves", "params.points",
                         detail=f"{count:,} strands × {points:,} points")

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair.tuft import curly_tuft
        from hairgraph.strands import Strands

        p = ctx.params
        self.check_memory(p["count"], p["points"])
        points, roots = curly_tuft(p["count"], p["points"], p["length"], p["curl_radius"],
                                   p["seed"])
        return {"hair": Strands.from_fixed(
            points, primvars={"rootIndex": roots},
            metadata={"generator": "GenerateCurves", "params": dict(p)})}
