"""ChooseStrokes: a case's strokes -- the first ``count`` given strokes, or the automatic ones."""

from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param


class ChooseStrokes(Node):
    """The first `count` of the given strokes, in order, or (`auto`) the automatic strokes
    whole. Synthetic strokes come spread by farthest-point sampling (RenderPhoto), so every
    prefix is itself spread over the hair: the fidelity benchmark traces 12 strokes once per
    photo and takes its 3- and 6-stroke cases as prefixes (the photo and its orientation map
    are shared, the smaller sets nested in the larger), and its automatic-stroke cases from a
    `Strokes {method: auto}` node on the same photo."""

    version = 1
    resources = Resources(cheap=True)
    inputs = [
        Input("strokes", "Strokes", "the given strokes, in order (traced or drawn)"),
        Input("auto", "Strokes", "the automatic strokes (read only with `auto`)",
              optional=True),
    ]
    outputs = [Output("strokes", "Strokes", "the chosen strokes")]
    params = [
        Param("count", "int", default=6, minimum=1, maximum=1000, unit="strokes",
              doc="how many of the given strokes to keep (all when there are fewer)"),
        Param("auto", "bool", default=False,
              doc="the automatic strokes instead (all of them; `count` is not used)"),
    ]

    @classmethod
    def unused_inputs(cls, params: dict) -> set[str]:
        return set() if params.get("auto") else {"auto"}

    def compute(self, ctx: Context) -> dict:
        from dataclasses import replace

        from hairgraph.errors import NodeFailure

        if ctx.params["auto"]:
            if ctx.inputs.get("auto") is None:
                raise NodeFailure("auto is true but nothing feeds input 'auto' (connect a "
                                  "Strokes {method: auto} node)", field="inputs.auto")
            return {"strokes": ctx.inputs["auto"]}
        strokes = ctx.inputs["strokes"]
        return {"strokes": replace(strokes, strokes=list(strokes.strokes[:ctx.params["count"]]))}
