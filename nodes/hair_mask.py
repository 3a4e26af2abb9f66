"""HairMask: the hair region of the photo, from a mask file or an automatic rough GrabCut."""

from hairgraph.errors import NodeFailure
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


class HairMask(Node):
    """The photo's hair mask: a user's mask file, or a rough automatic GrabCut from the strokes."""

    version = 1
    inputs = [
        Input("image", "Image", "the photo (the mask must match its size)"),
        Input("strokes", "Strokes", "user strokes, seeds for method grabcut", optional=True),
    ]
    outputs = [Output("mask", "Mask", "hair mask, the photo's size (PNG)")]
    params = [
        Param("method", "enum", default="file", choices=("file", "grabcut"),
              doc="file: read `path`; grabcut: a rough automatic mask seeded from the strokes "
                  "and the detected face (a drawn mask is better)"),
        Param("path", "path", default=None, optional=True,
              doc="mask image in any OpenImageIO format (white or alpha = hair)"),
        Param("iterations", "int", default=5, minimum=1, maximum=50,
              doc="GrabCut iterations (method grabcut)"),
    ]

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.image_io import read_mask, to_display_rgb, write_png

        image = ctx.inputs["image"]
        p = ctx.params
        if p["method"] == "file":
            if p["path"] is None:
                raise NodeFailure("method file needs params.path (or use method: grabcut)",
                                  field="params.path")
            mask = read_mask(p["path"], expected_size=(image.width, image.height))
        else:
            strokes = ctx.inputs.get("strokes")
            if strokes is None:
                raise NodeFailure("method grabcut needs the strokes input (its seeds)",
                                  field="inputs.strokes")
            from hairgraph.hair.hair_mask import grabcut_hair_mask
            from hairgraph.hair.pose import detect_face_and_eyes

            rgb = to_display_rgb(image)
            gray = rgb.mean(axis=2).astype(np.uint8)
            face_box, _ = detect_face_and_eyes(gray)
            mask = grabcut_hair_mask(rgb, strokes["strokes"], face_box,
                                     iterations=p["iterations"])
        if not mask.any():
            raise NodeFailure("the hair mask is empty", field="params.path")
        from hairgraph.hair.hair_mask import mask_overlay

        write_png(ctx.extra_file("overlay.png"),
                  mask_overlay(to_display_rgb(image), mask))
        return {"mask": mask}

