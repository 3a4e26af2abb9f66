"""GenerateExamples: procedural hairstyles grown from the standard roots (the database source)."""

from hairgraph.node import Context, Node, Output
from hairgraph.params import Param
from hairgraph_nodes._catalogue import catalogue_files
from hairgraph_nodes._head import head_param


class GenerateExamples(Node):
    """Grow procedural hairstyles from the catalogue on the standard head (`hairgraph styles`)."""

    version = 1
    outputs = [Output("examples", "Examples", "one strand layer per style, on the standard "
                      "roots")]
    params = [
        Param("styles", "string", default="all",
              doc="comma-separated catalogue style names, or 'all'"),
        Param("roots", "int", default=10000, minimum=100, maximum=100000, unit="roots",
              doc="standard roots on the scalp (the paper: 10,000)"),
        Param("root_seed", "int", default=0, minimum=0, doc="seed of the root distribution"),
        Param("samples", "int", default=100, minimum=2, maximum=1000, unit="points",
              doc="points per strand"),
        Param("workers", "int", default=2, minimum=1, maximum=64, unit="processes",
              doc="styles grown in parallel (scheduling only: not in the cache key)",
              affects_result=False),
        head_param(),
    ]

    @classmethod
    def data_files(cls, params: dict) -> list:
        """The style catalogue's source: editing a style re-cooks."""
        return catalogue_files()

    def compute(self, ctx: Context) -> dict:
        from hairgraph.examples import generate_examples
        from hairgraph.hair.styles import CATALOGUE

        p = ctx.params
        names = (list(CATALOGUE) if p["styles"].strip() == "all"
                 else [n.strip() for n in p["styles"].split(",") if n.strip()])
        examples = generate_examples(ctx, ctx.workdir / "examples", names, p["roots"],
                                     p["root_seed"], p["samples"], p["workers"], p["head"])
        return {"examples": examples}
