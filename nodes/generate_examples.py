"""GenerateExamples: procedural hairstyles grown from the standard roots (the database source)."""

from hairgraph.node import Context, Node, Output, Resources
from hairgraph.params import Param
from hairgraph_nodes._catalogue import catalogue_files
from hairgraph_nodes._head import head_param


class GenerateExamples(Node):
    """Grow procedural hairstyles from the catalogue on the standard head (`hairgraph styles`)."""

    version = 2
    resources = Resources(memory_mb=2048)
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

    @classmethod
    def fan_out(cls, params: dict, inputs: dict) -> int:
        """One piece per style (grown by ``ctx.memo_map``)."""
        return len(style_names(params))

    def compute(self, ctx: Context) -> dict:
        from hairgraph.examples import generate_examples

        p = ctx.params
        names = style_names(p)
        examples = generate_examples(ctx, ctx.workdir / "examples", names, p["roots"],
                                     p["root_seed"], p["samples"], p["workers"], p["head"])
        return {"examples": examples}


def style_names(params: dict) -> list[str]:
    """The catalogue styles the ``styles`` param names, in order (``all``: the catalogue)."""
    from hairgraph.hair.styles import CATALOGUE

    text = params["styles"].strip()
    return list(CATALOGUE) if text == "all" else [n.strip() for n in text.split(",")
                                                  if n.strip()]
