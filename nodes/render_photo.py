"""RenderPhoto: a photo-like render of strands with exact mask, orientation and strokes."""

from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param
from hairgraph_nodes._head import head_param


class RenderPhoto(Node):
    """Render strands as a photo (strand shading, highlights) with exact ground truth: the
    hair mask, the orientation map and root-to-tip strokes traced from visible strands."""

    version = 2
    resources = Resources(cheap=True)
    inputs = [
        Input("hair", "Strands", "the strands to render (frame H, mm)"),
        Input("camera", "Camera", "the camera (its image size is the photo's)"),
    ]
    outputs = [
        Output("image", "Image", "the rendered photo (linear RGB)"),
        Output("mask", "Mask", "exact hair mask"),
        Output("map", "OrientationMap", "ground-truth orientation (confidence 1 in the mask)"),
        Output("strokes", "Strokes", "root-to-tip strokes traced from visible strands"),
    ]
    params = [
        Param("seed", "int", default=0, minimum=0, doc="seed of shading, noise and strokes"),
        Param("strokes", "int", default=5, minimum=1, maximum=50,
              doc="number of strokes to trace"),
        Param("min_stroke_length", "float", default=80.0, minimum=5.0, unit="px",
              doc="shortest visible strand a stroke is traced from"),
        Param("strand_width", "float", default=1.2, minimum=0.5, maximum=10.0, unit="px",
              doc="drawn strand width"),
        Param("noise", "float", default=0.02, minimum=0.0, maximum=0.5,
              doc="Gaussian noise sigma of the photo (linear units)"),
        Param("draw_head", "bool", default=True, doc="draw the head (it occludes hair)"),
        Param("hair_color", "floats", default=[0.23, 0.14, 0.08], length=3, minimum=0.0,
              maximum=1.0, doc="hair albedo, linear RGB (default a medium brown)"),
        Param("light", "floats", default=None, optional=True, length=3,
              doc="direction from the hair toward the light in the camera frame (x right, "
                  "y down, z into the picture); default upper left, near the camera"),
        head_param(),
    ]

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.artifacts.strokes import Strokes
        from hairgraph.hair.orientation2d import OrientationMap, orientation_to_rgb
        from hairgraph.hair.render_photo import linear_to_display, render_hair_photo, trace_strokes
        from hairgraph.hair.strokes import strokes_overlay, strokes_to_svg
        from hairgraph.image_io import Image, write_png

        hair, camera = ctx.inputs["hair"], ctx.inputs["camera"]
        p = ctx.params
        x, valid = hair.to_fixed()
        head_v = head_f = None
        if p["draw_head"]:
            from hairgraph.standard import load_standard, standard_geometry

            head, _, _ = load_standard(standard_geometry(ctx, head=p["head"]))
            head_v, head_f = head.vertices, head.faces
        ctx.progress(0.1, "rendering")
        light = None if p["light"] is None else camera.R.T @ np.asarray(p["light"], float)
        if light is not None and not np.linalg.norm(light) > 0:
            from hairgraph.errors import NodeFailure

            raise NodeFailure("the light direction must not be zero", field="params.light")
        shot = render_hair_photo(camera, x, valid, head_v, head_f, seed=p["seed"],
                                 strand_width_px=p["strand_width"], noise_sigma=p["noise"],
                                 light_dir=light, hair_albedo=tuple(p["hair_color"]))
        ctx.progress(0.8, "tracing strokes")
        strokes = trace_strokes(shot, camera, x, valid, count=p["strokes"], seed=p["seed"],
                                min_length_px=p["min_stroke_length"])
        if not strokes:
            from hairgraph.errors import NodeFailure

            raise NodeFailure("no visible strand is long enough to trace a stroke from; lower "
                              "min_stroke_length or frame the hair larger",
                              field="params.min_stroke_length")
        display = linear_to_display(shot.image)
        write_png(ctx.extra_file("photo.png"), display)
        write_png(ctx.extra_file("map.png"), orientation_to_rgb(shot.theta, shot.mask * 1.0))
        write_png(ctx.extra_file("strokes.png"), strokes_overlay(display, strokes))
        ctx.extra_file("strokes.svg").write_text(
            strokes_to_svg(strokes, (camera.width, camera.height)))
        image = Image(pixels=shot.image.astype(np.float32), channel_names=("R", "G", "B"),
                      colorspace="linear", alpha=None, path="RenderPhoto", bit_depth=16,
                      sample_format="half")
        truth = OrientationMap(theta=shot.theta, confidence=shot.mask.astype(np.float32),
                               mask=shot.mask)
        size = (camera.width, camera.height)
        return {"image": image, "mask": shot.mask, "map": truth,
                "strokes": Strokes(strokes=strokes, image_size=size)}
