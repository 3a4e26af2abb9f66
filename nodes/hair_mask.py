"""HairMask: the hair region of the photo, from a mask file or an automatic GrabCut."""

from pathlib import Path

from hairgraph.errors import DataError, NodeFailure
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param
from hairgraph_nodes._head import head_param


class HairMask(Node):
    """The photo's hair mask: a user's mask file, or an automatic GrabCut seeded by the strokes
    and the head pose (with `camera`) or the detected face (without)."""

    version = 2
    inputs = [
        Input("image", "Image", "the photo (the mask must match its size)"),
        Input("strokes", "Strokes", "user strokes, seeds for method grabcut", optional=True),
        Input("camera", "Camera", "the head pose (HeadPose): method grabcut seeds face, clothes "
              "and scalp from the posed head and keeps hair near it", optional=True),
    ]
    outputs = [Output("mask", "Mask", "hair mask, the photo's size (PNG)")]
    params = [
        Param("method", "enum", default="file", choices=("file", "grabcut"),
              doc="file: read `path`; grabcut: an automatic mask seeded from the strokes and, "
                  "with the camera input, the posed head (face, clothes, scalp, the reach of "
                  "hair); without it only the detected face box (rough). A drawn mask is better"),
        Param("path", "path", default=None, optional=True,
              doc="mask image in any OpenImageIO format (white or alpha = hair)"),
        Param("iterations", "int", default=5, minimum=1, maximum=50,
              doc="GrabCut iterations (method grabcut)"),
        head_param(),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        if params.get("method") == "file" and params.get("path") is None:
            raise DataError("method file needs params.path (or use method: grabcut)",
                            field="params.path")
        if params.get("method") == "grabcut" and inputs.get("strokes") is None:
            raise DataError("method grabcut needs the strokes input (its seeds)",
                            field="inputs.strokes")

    @classmethod
    def unused_inputs(cls, params: dict) -> set[str]:
        # method file reads neither: a mask file then does not wait for (or re-cook with)
        # the strokes, which may themselves be proposed from this mask (Strokes method auto)
        return {"strokes", "camera"} if params.get("method") == "file" else set()

    @classmethod
    def data_files(cls, params: dict) -> list[Path]:
        if params.get("method") != "grabcut":
            return []
        from hairgraph.hair.pose import haar_cascade_files

        return haar_cascade_files()  # the face detector of the no-camera fallback

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair.hair_mask import mask_overlay
        from hairgraph.image_io import read_mask, to_display_rgb, write_png

        image = ctx.inputs["image"]
        p = ctx.params
        rgb = to_display_rgb(image)
        if p["method"] == "file":
            mask = read_mask(p["path"], expected_size=(image.width, image.height))
        else:
            mask = _grabcut(ctx, rgb)
        if not mask.any():
            raise NodeFailure("the hair mask is empty",
                              field="params.path" if p["method"] == "file" else "inputs.strokes")
        write_png(ctx.extra_file("overlay.png"), mask_overlay(rgb, mask))
        return {"mask": mask}


def _grabcut(ctx: Context, rgb):
    """Pose-aware GrabCut with the camera input, else seeded by the detected face box."""
    from hairgraph.hair import hair_mask
    from hairgraph.hair.pose import detect_face_and_eyes, photo_gray

    strokes = ctx.inputs["strokes"].strokes
    camera = ctx.inputs.get("camera")
    if camera is None:
        face_box, _ = detect_face_and_eyes(photo_gray(rgb))
        return hair_mask.grabcut_hair_mask(rgb, strokes, face_box,
                                           iterations=ctx.params["iterations"])
    from hairgraph.standard import load_standard, standard_geometry

    head, _, _ = load_standard(standard_geometry(ctx, head=ctx.params["head"]))
    return hair_mask.pose_hair_mask(rgb, strokes, camera, head,
                                    iterations=ctx.params["iterations"])
