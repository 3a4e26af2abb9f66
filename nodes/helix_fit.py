"""HelixFit: cluster the strands, give each cluster's centre strand the depth of piecewise
helices fitted to its projection, and align the fit to the centre strand (paper §5.2–5.3;
ALGORITHMS §8, §9.1–9.3). The math is in :mod:`hairgraph.hair.clusters`,
:mod:`hairgraph.hair.helix_fit` and :mod:`hairgraph.hair.icp`."""

from hairgraph.errors import DataError
from hairgraph.node import Context, Input, Node, Output
from hairgraph.params import Param


class HelixFit(Node):
    """One fitted guide per cluster of strands (the paper's 300).

    The strands are clustered by k-means on root positions and strand shapes (§9.1); each
    cluster's centre strand is a real member. The centre strand's projection through the
    camera is cut into pieces, each fitted by a helix (dictionary start with both
    handednesses, least-squares refinement, G1 joints; §8), which gives it a depth per sample;
    with `course: structure` (default) each curly piece keeps only its curl (its depth
    relative to the chord between its ends, the ends at the centre strand's depth). The
    fitted strand S_f is aligned to the centre strand S_c by non-rigid ICP (§9.3), keeping
    its curls. The guides layer holds these aligned strands (purpose guide,
    `hairgraph:clusterId`, `hairgraph:centreStrand`): an artist may override it in a DCC, and
    Skin carries whatever the guides say to their clusters. The helix parameters of every
    piece go to the `helices` JSON.
    """

    version = 3
    inputs = [
        Input("hair", "Strands", "the strands (one sample count for every strand, e.g. "
              "Deform2D's output)"),
        Input("camera", "Camera", "the photo's camera (HeadPose)"),
    ]
    outputs = [
        Output("hair", "Strands", "the same strands with hairgraph:clusterId"),
        Output("guides", "Strands", "one fitted guide per cluster (purpose guide, "
               "hairgraph:clusterId, hairgraph:centreStrand)"),
        Output("helices", "Json", "per guide the helix pieces: radius, pitch, handedness, "
               "axis, phase, span, 2D fit error"),
    ]
    params = [
        Param("clusters", "int", default=300, minimum=1, maximum=100_000,
              doc="k-means clusters, one guide each (the paper: 300); at most the strands"),
        Param("seed", "int", default=0, minimum=0, doc="seed of the k-means initialisation"),
        Param("kmeans_iterations", "int", default=10, minimum=1, maximum=1000,
              doc="Lloyd iterations of the clustering"),
        Param("icp_iterations", "int", default=40, minimum=1, maximum=1000,
              doc="iterations of the non-rigid ICP aligning a fit to its centre strand "
                  "(the paper: 40)"),
        Param("course", "enum", default="structure", choices=("structure", "helices"),
              doc="where a fitted guide runs in depth: `structure` keeps each curly "
                  "piece's depth relative to the chord between its ends and puts the ends at "
                  "the centre strand's depth (the curls from the photo, the course from the "
                  "3D structure); `helices` keeps the helices' own course (their axes' tilt "
                  "out of the image, hardly observable on a stretched piece)"),
        Param("keep_projection", "bool", default=True,
              doc="each guide sample keeps its centre strand sample's pixel and takes only "
                  "its depth from the aligned fit (the photo fixes the projection; off: the "
                  "aligned fit as it is)"),
    ]

    def compute(self, ctx: Context) -> dict:
        import json
        from dataclasses import replace

        import numpy as np

        from hairgraph.hair.clusters import cluster_strands
        from hairgraph.hair.helix_fit import fit_helices, on_prior_course
        from hairgraph.strands import Strands
        from hairgraph_nodes._strands import fixed_points

        hair, camera, p = ctx.inputs["hair"], ctx.inputs["camera"], ctx.params
        x = fixed_points(hair)
        if len(x) == 0:
            raise DataError("the hair has no strands", field="inputs.hair")
        if p["clusters"] > len(x):
            raise DataError(f"{p['clusters']:,} clusters asked for but the hair has "
                            f"{len(x):,} strands", field="params.clusters")
        ctx.progress(0.0, f"clustering {len(x):,} strands into {p['clusters']}")
        clusters = cluster_strands(x, p["clusters"], seed=p["seed"],
                                   iterations=p["kmeans_iterations"])
        rest = x[clusters.centre]
        ctx.progress(0.3, f"fitting helices to {clusters.count} centre strands")
        fit = fit_helices(rest, camera)
        if p["course"] == "structure":
            fit = on_prior_course(fit, rest, camera)
        ctx.progress(0.7, "aligning the fits to the centre strands (non-rigid ICP)")
        guides = _aligned(fit, rest, p["icp_iterations"])
        if p["keep_projection"]:
            guides = _on_pixels_of(rest, guides, camera)
        k = clusters.count
        guide_strands = Strands.from_fixed(guides, purpose="guide", primvars={
            "clusterId": np.arange(k, dtype=np.int32),
            "centreStrand": clusters.centre.astype(np.int32)})
        labelled = replace(hair, primvars={**hair.primvars,
                                           "clusterId": clusters.labels.astype(np.int32)})
        ctx.extra_file("report.json").write_text(json.dumps(_report(clusters, fit), indent=1))
        return {"hair": labelled, "guides": guide_strands,
                "helices": {"coordinates": "frame H, mm", "guides": k, **fit.pieces.to_dict()}}


def _aligned(fit, rest, iterations: int):
    """S_d (K, n, 3): each fit S_f aligned to its centre strand S_c by non-rigid ICP, with the
    bending weight that keeps the fit's tightest curl (``curl_stiffness``)."""
    import numpy as np

    from hairgraph.hair.icp import curl_stiffness, nonrigid_icp

    pieces = fit.pieces
    period = np.full(len(rest), np.inf)
    curly = ~pieces.fallback & (pieces.turns >= 1.0)
    np.minimum.at(period, pieces.strand[curly], pieces.length[curly] / pieces.turns[curly])
    seg = np.linalg.norm(np.diff(rest, axis=1), axis=2)
    spacing = np.maximum(seg.mean(axis=1), 1e-3)
    icp = nonrigid_icp(fit.points, rest, iterations=iterations,
                       lambda_end=curl_stiffness(period, spacing))
    return icp.points.astype(np.float32)


def _on_pixels_of(rest, guides, camera):
    """(K, n, 3) float32: sample i of every guide moved along its camera ray to the pixel of
    sample i of its centre strand (``rest``), keeping the guide's camera depth; roots exact."""
    import numpy as np

    uv, _ = camera.project(np.asarray(rest, np.float64))
    _, depth = camera.project(np.asarray(guides, np.float64))
    out = camera.unproject(uv, depth).astype(np.float32)
    out[:, 0] = rest[:, 0]
    return out


def _report(clusters, fit) -> dict:
    import numpy as np

    sizes = np.bincount(clusters.labels[clusters.labels >= 0], minlength=clusters.count)
    return {"clusters": clusters.count, "members_min": int(sizes.min()),
            "members_max": int(sizes.max()), "fitted": int(fit.fitted.sum()),
            "pieces": len(fit.pieces), "rms_px_mean": float(np.mean(fit.rms_px)),
            "rms_px_max": float(np.max(fit.rms_px))}
