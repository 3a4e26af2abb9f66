"""Strokes: the user's root-to-tip strokes over the photo (SVG or JSON, pixels), or strokes
proposed automatically from the photo's orientation map (method auto)."""

from pathlib import Path

from hairgraph.errors import DataError, NodeFailure
from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param
from hairgraph_nodes._head import head_param

#: A ``path`` whose file name is this word, naming no file, selects method auto, so a graph
#: can pass ``-p strokes=auto`` through a path graph parameter.
AUTO_WORD = "auto"
#: The inputs method auto reads (``mask`` optional: the map's own mask by default).
AUTO_INPUTS = ("map", "mask", "camera")


def stroke_method(params: dict) -> str:
    """``file`` or ``auto``: params.method, or auto when params.path is the word ``auto``."""
    path = params.get("path")
    if path is not None and Path(path).name == AUTO_WORD and not Path(path).exists():
        return "auto"
    return params.get("method") or "file"


class Strokes(Node):
    """Load the user's strokes (SVG/JSON, root to tip), or propose them from the orientation map.

    Method file reads SVG paths or JSON in photo pixels, drawn root to tip; method auto
    (``path: auto``) traces them through the map (:mod:`hairgraph.hair.auto_strokes`)."""

    version = 3  # 3: automatic strokes are marked proposed
    resources = Resources(cheap=True)
    inputs = [
        Input("image", "Image", "the photo: strokes are checked against its size and drawn "
              "over it", optional=True),
        Input("map", "OrientationMap", "method auto: the photo's orientation map the strokes "
              "are traced through", optional=True),
        Input("mask", "Mask", "method auto: the hair region strokes stay in (default: the "
              "map's own mask)", optional=True),
        Input("camera", "Camera", "method auto: the head pose; a stroke's root is the end "
              "nearer the projected scalp", optional=True),
    ]
    outputs = [Output("strokes", "Strokes", "smoothed strokes, resampled uniformly (px)")]
    params = [
        Param("method", "enum", default="file", choices=("file", "auto"),
              doc="file: read `path`; auto: trace streamlines through the orientation map "
                  "(inputs map, camera; `path: auto` selects it too)"),
        Param("path", "path", default=None, optional=True, path_kind="any",
              doc="SVG (path, polyline, line; transforms) or JSON "
                  '{"image": {"width", "height"}, "strokes": [{"points": [[u, v], ...]}]}; '
                  "the word auto selects method auto"),
        Param("spacing", "float", default=5.0, minimum=0.5, maximum=100.0, unit="px",
              doc="arc-length spacing of the resampled stroke points"),
        Param("count", "int", default=8, minimum=1, maximum=200, unit="strokes",
              doc="method auto: at most this many strokes, longest and most confident first"),
        Param("min_length", "float", default=60.0, minimum=2.0, unit="px",
              doc="method auto: shorter streamlines are dropped"),
        Param("max_length", "float", default=800.0, minimum=10.0, maximum=20_000.0, unit="px",
              doc="method auto: streamlines stop at this length"),
        Param("min_confidence", "float", default=0.05, minimum=0.0, maximum=1.0,
              doc="method auto: a streamline stops where the smoothed confidence (which also "
                  "falls where orientations disagree) is below this"),
        Param("min_mean_confidence", "float", default=0.25, minimum=0.0, maximum=1.0,
              doc="method auto: streamlines of lower mean confidence are dropped"),
        Param("max_turn", "float", default=20.0, minimum=1.0, maximum=90.0, unit="deg",
              doc="method auto: a streamline stops at a sharper turn between two steps"),
        Param("step", "float", default=2.0, minimum=0.25, maximum=20.0, unit="px",
              doc="method auto: tracing step (RK2)"),
        Param("smoothing", "float", default=4.0, minimum=0.0, maximum=50.0, unit="px",
              doc="method auto: Gaussian sigma of the orientation field before tracing"),
        Param("separation", "float", default=40.0, minimum=0.0, maximum=500.0, unit="px",
              doc="method auto: a streamline running within this of a chosen one for more "
                  "than a fifth of its points is skipped"),
        Param("gravity", "float", default=0.6, minimum=0.0, maximum=10.0,
              doc="method auto: weight of a prior pulling the field toward the head's down "
                  "direction away from the projected scalp (0: the map alone; the map's "
                  "confidence is about 0.3-0.6 on hair)"),
        Param("seed_spacing", "float", default=16.0, minimum=1.0, maximum=500.0, unit="px",
              doc="method auto: one seed per cell of this size (projected scalp roots first)"),
        head_param(),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        if stroke_method(params) == "auto":
            for port in ("map", "camera"):
                if inputs.get(port) is None:
                    raise DataError(f"method auto needs the {port} input (connect "
                                    f"{'an OrientationMap' if port == 'map' else 'HeadPose'}"
                                    f" to inputs.{port})", field=f"inputs.{port}")
            return
        path = params.get("path")
        if path is None:
            raise DataError("method file needs params.path (or use method: auto)",
                            field="params.path")
        if not Path(path).is_file():
            raise DataError(f"file not found: {path}" if not Path(path).exists()
                            else f"not a file: {path}", field="params.path")

    @classmethod
    def unused_inputs(cls, params: dict) -> set[str]:
        return set() if stroke_method(params) == "auto" else set(AUTO_INPUTS)

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.artifacts.strokes import Strokes as StrokesValue
        from hairgraph.hair.strokes import strokes_overlay
        from hairgraph.image_io import write_png

        image = ctx.inputs.get("image")
        if stroke_method(ctx.params) == "auto":
            strokes, size, warnings = _auto(ctx)
        else:
            strokes, size, warnings = _from_file(ctx)
        if image is not None:
            from hairgraph.image_io import to_display_rgb

            canvas = to_display_rgb(image)
        else:
            canvas = np.full((size[1], size[0], 3), 255, dtype=np.uint8)
        write_png(ctx.extra_file("overlay.png"), strokes_overlay(canvas, strokes))
        if warnings:
            (ctx.extra_file("warnings.txt")).write_text("\n".join(warnings) + "\n")
        return {"strokes": StrokesValue(strokes=strokes, image_size=size,
                                        proposed=stroke_method(ctx.params) == "auto")}


def _from_file(ctx: Context):
    """(strokes, (width, height), warnings) from the SVG or JSON file params.path."""
    from hairgraph.hair.strokes import (
        MAX_TEXT_CHARS,
        StrokeError,
        parse_json_strokes,
        parse_svg_strokes,
        prepare_strokes,
        svg_image_size,
        validate_strokes,
    )

    path = Path(ctx.params["path"])
    if path.stat().st_size > MAX_TEXT_CHARS:  # checked before reading it
        raise StrokeError(f"{path.name}: file has {path.stat().st_size:,} bytes, over the "
                          f"limit of {MAX_TEXT_CHARS:,} for a strokes file")
    text = path.read_text(encoding="utf-8", errors="replace")
    image = ctx.inputs.get("image")
    size = None if image is None else (image.width, image.height)
    if path.suffix.lower() == ".json":
        raw, declared = parse_json_strokes(text, source=path.name)
        if size is not None and declared is not None and tuple(declared) != size:
            raise NodeFailure(f"{path.name}: strokes were drawn on a {declared[0]}x"
                              f"{declared[1]} image but the photo is {size[0]}x{size[1]}",
                              field="params.path")
        size = size or declared
    else:
        size = size or svg_image_size(text, source=path.name)
        raw = parse_svg_strokes(text, source=path.name, image_size=size)
    if size is None:
        raise NodeFailure(f"{path.name}: no image size (connect the photo to input "
                          "'image', or declare it: JSON 'image', SVG width/height)",
                          field="inputs.image")
    warnings = validate_strokes(raw, size, source=path.name)
    return prepare_strokes(raw, spacing_px=ctx.params["spacing"], source=path.name), size, warnings


def _auto(ctx: Context):
    """(strokes, (width, height), []) traced through the orientation map; ``auto.json``
    reports each stroke's length and mean confidence."""
    import json

    from hairgraph.hair.auto_strokes import propose_strokes
    from hairgraph.hair.strokes import prepare_strokes

    omap, camera = ctx.inputs["map"], ctx.inputs["camera"]
    mask = ctx.inputs.get("mask")
    mask = omap.mask if mask is None else mask
    h, w = omap.theta.shape
    for name, (ww, hh) in (("mask", mask.shape[::-1]), ("camera", camera.image_size),
                           *((("image", (i.width, i.height)),)
                             if (i := ctx.inputs.get("image")) is not None else ())):
        if (ww, hh) != (w, h):
            raise NodeFailure(f"the {name} is {ww}x{hh} px but the orientation map is "
                              f"{w}x{h} px", field=f"inputs.{name}")
    ctx.progress(0.1, "tracing streamlines")
    result = propose_strokes(omap.theta, omap.confidence, mask, _guide(ctx, camera),
                             _trace_params(ctx.params))
    if not result.strokes:
        raise NodeFailure(
            f"no streamline survived: {result.seeds} seeds traced, the longest "
            f"{result.longest_px:.0f} px (params.min_length = {ctx.params['min_length']:g} "
            f"px); lower params.min_length, params.min_confidence or "
            f"params.min_mean_confidence, or check the mask and the map", field="inputs.map")
    strokes = prepare_strokes(result.strokes, spacing_px=ctx.params["spacing"],
                              source="auto strokes")
    report = {"seeds": result.seeds, "candidates": result.candidates,
              "strokes": [{"length_px": round(float(n), 1), "mean_confidence":
                           round(float(c), 3), "root": [round(float(x), 1) for x in s[0]],
                           "tip": [round(float(x), 1) for x in s[-1]]}
                          for n, c, s in zip(result.length_px, result.mean_confidence,
                                             strokes, strict=True)]}
    ctx.extra_file("auto.json").write_text(json.dumps(report, indent=1) + "\n")
    return strokes, (w, h), []


def _trace_params(p: dict):
    from hairgraph.hair.auto_strokes import TraceParams

    return TraceParams(count=p["count"], step_px=p["step"], smoothing_px=p["smoothing"],
                       min_confidence=p["min_confidence"],
                       min_mean_confidence=p["min_mean_confidence"],
                       min_length_px=p["min_length"], max_length_px=p["max_length"],
                       max_turn_deg=p["max_turn"], separation_px=p["separation"],
                       seed_spacing_px=p["seed_spacing"], gravity=p["gravity"])


def _guide(ctx: Context, camera):
    """The standard (or params.head) scalp projected through ``camera``."""
    from hairgraph.hair.auto_strokes import scalp_guide
    from hairgraph.standard import load_standard, standard_geometry
    from hairgraph_nodes._head import head_identity

    head, roots, _ = load_standard(standard_geometry(ctx, head=ctx.params["head"]))
    if camera.head != head_identity(ctx.params["head"], head):
        raise NodeFailure(f"the camera was posed on head '{camera.head}', not on the head "
                          "the strokes' scalp comes from (params.head)", field="inputs.camera")
    return scalp_guide(camera, roots.positions, roots.normals, roots.uv)
