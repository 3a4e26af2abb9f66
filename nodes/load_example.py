"""LoadExample: real hairstyles from files, aligned to the standard head."""

from hairgraph.formats import supported_formats
from hairgraph.node import Context, Node, Output
from hairgraph.params import Param
from hairgraph_nodes._head import head_param

#: The files LoadExample reads from a folder or glob (and so the files its key digests).
HAIR_SUFFIXES = tuple(sorted(supported_formats()))


class LoadExample(Node):
    """Read hairstyles from files (any supported format) and align them to the standard head."""

    version = 1
    outputs = [Output("examples", "Examples", "the hairstyles in frame H (mm), one per file")]
    params = [
        Param("path", "path", path_kind="glob", suffixes=HAIR_SUFFIXES,
              doc="one hair file, a folder (every supported file in it) or a glob pattern"),
        Param("up_axis", "enum", default="y", choices=("y", "z"),
              doc="the file's up axis; z-up files are turned to hairgraph's y-up"),
        Param("scale", "float", default=1.0, minimum=1e-6,
              doc="multiply coordinates by this first (e.g. 1000 for metres); "
                  "align auto refines it"),
        Param("rotate", "floats", default=[0.0, 0.0, 0.0], length=3, unit="deg",
              doc="rotation about x, then y, then z, after the scale"),
        Param("translate", "floats", default=[0.0, 0.0, 0.0], length=3, unit="mm",
              doc="translation after the rotation"),
        Param("align", "enum", default="none", choices=("none", "auto", "auto_scale"),
              doc="auto: move the example so its roots sit on the standard scalp (ICP from "
                  "the explicit transform; scale kept); auto_scale: also fit the scale (full "
                  "grooms only: a partial groom's scale cannot be told from its roots)"),
        Param("align_rotation", "bool", default=False,
              doc="align auto may also rotate (off: scale and translation only)"),
        head_param(),
    ]

    @classmethod
    def validate(cls, params: dict, inputs: dict) -> None:
        from hairgraph.cache import expand_path
        from hairgraph.errors import NodeFailure

        if not expand_path(params["path"], HAIR_SUFFIXES):
            raise NodeFailure(f"no supported hair file in {params['path']} (readable: "
                              f"{', '.join(HAIR_SUFFIXES)})", field="params.path")

    def compute(self, ctx: Context) -> dict:
        import numpy as np

        from hairgraph.cache import expand_path
        from hairgraph.errors import NodeFailure
        from hairgraph.examples import ExampleSetWriter
        from hairgraph.formats import read_hair
        from hairgraph.hair.align import Z_UP_TO_Y_UP, euler_xyz, fit_roots_to_scalp

        p = ctx.params
        files = expand_path(p["path"], HAIR_SUFFIXES)
        if not files:
            raise NodeFailure(f"no supported hair file in {p['path']}", field="params.path")
        base = euler_xyz(p["rotate"]) @ (Z_UP_TO_Y_UP if p["up_axis"] == "z" else np.eye(3))
        scalp = None
        if p["align"] != "none":
            from hairgraph.standard import load_standard, standard_geometry

            _, roots, _ = load_standard(standard_geometry(ctx, head=p["head"]))
            scalp = roots.positions
        writer = ExampleSetWriter(ctx.workdir / "examples")
        for k, path in enumerate(files):
            ctx.progress(k / len(files), path.name)
            hair = read_hair(path)
            s, r, t = p["scale"], base, np.asarray(p["translate"], dtype=np.float64)
            rms = None
            if scalp is not None:
                roots_here = hair.points[hair.offsets[:-1]]
                s, r, t, rms = fit_roots_to_scalp(
                    roots_here, scalp, rotation=p["align_rotation"],
                    scale=p["align"] == "auto_scale",
                    init=None if p["align"] == "auto_scale" else (s, r, t))
                if p["align"] == "auto_scale" and not 0.02 < s / _spread_scale(
                        roots_here, scalp) < 50:
                    raise NodeFailure(f"{path.name}: could not fit the scale (the roots "
                                      "collapse onto the scalp); give params.scale and use "
                                      "align: auto", field="params.align")
            hair.points = (s * hair.points.astype(np.float64) @ r.T + t).astype(np.float32)
            if hair.widths is not None:
                hair.widths = hair.widths * np.float32(s)
            source = {"file": str(path), "format": hair.metadata.get("source_format"),
                      "scale": float(s), "rotation": r.tolist(), "translation": list(map(float, t)),
                      "align_rms_mm": rms}
            hair.metadata = {**hair.metadata, "alignment": source}
            writer.add(path.stem, hair, source=source, on_standard_roots=False)
        return {"examples": writer.close()}


def _spread_scale(roots, scalp) -> float:
    """Scale that matches the RMS spread of the example's roots to the scalp's."""
    import numpy as np

    spread = lambda x: float(np.sqrt(((x - x.mean(0)) ** 2).sum(1).mean()))  # noqa: E731
    return spread(scalp) / max(spread(roots), 1e-9)
