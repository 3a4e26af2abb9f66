"""Skin: carry each cluster's fitted guide to its members by linear blend skinning
(paper §5.3, Figure 7; ALGORITHMS §9.4–9.5). The math is in :mod:`hairgraph.hair.skinning`."""

from hairgraph.errors import DataError
from hairgraph.node import Context, Input, Node, Output, Resources
from hairgraph.params import Param

#: Working bytes per member sample of the skinning (bone indices and weights, blended points,
#: distances; measured ~120 MiB for 1M samples) and of the output layer.
SKIN_BYTES_PER_SAMPLE = 160


class Skin(Node):
    """Deform every cluster member the way its centre strand was deformed into its guide.

    The rest bones are the segments of each cluster's centre strand in `hair` (the strand the
    guide's `hairgraph:centreStrand` names), the deformed bones those of the guide (as the
    `guides` layer says after any artist override: moving or restyling a guide in a DCC moves
    its cluster, and only it). Bones carry twist-free frames (param `frames`); each member
    sample follows its `bones` nearest bones with weights ∝ (d + ε)⁻² (linear blend
    skinning), and each root is put back on the scalp, the correction fading out over
    `root_fade` mm. With `swing: limited` (default) a member sample strays from its guide's
    own non-rigid motion by at most as far as the guide moved non-rigidly there
    (:func:`hairgraph.hair.skinning.limit_swing`): rigid moves and bends of a guide carry its
    cluster as LBS does, but members far from a curling guide no longer swing around circles
    of their own distance. The result keeps the hair's primvars (`hairgraph:clusterId` on every
    strand) and carries the guides as `/Hair/Guides` (purpose guide).
    """

    version = 3
    resources = Resources(cheap=True)
    inputs = [
        Input("hair", "Strands", "the clustered strands (HelixFit's hair: one sample count, "
              "hairgraph:clusterId per strand)"),
        Input("guides", "Strands", "one fitted guide per cluster (HelixFit's guides: "
              "hairgraph:clusterId 0..K-1, hairgraph:centreStrand)"),
    ]
    outputs = [Output("hair", "Strands", "the final strands, with the guides as /Hair/Guides")]
    params = [
        Param("bones", "int", default=4, minimum=1, maximum=16,
              doc="bones blended per sample (the paper: 4)"),
        Param("epsilon", "float", default=0.5, minimum=1e-3, maximum=100.0, unit="mm",
              doc="ε of the weights ∝ (d + ε)⁻², d the sample's distance to the bone"),
        Param("window", "float", default=0.2, minimum=0.01, maximum=1.0,
              doc="a sample only uses bones within this fraction of the centre strand's "
                  "length of its own relative arc length (keeps a folded strand coherent)"),
        Param("root_fade", "float", default=20.0, minimum=0.0, maximum=1000.0, unit="mm",
              doc="roots stay on the scalp; the correction fades out over this arc length"),
        Param("scale_length", "bool", default=False,
              doc="bones also stretch to the guide's segment lengths (off: rigid bones)"),
        Param("frames", "enum", default="rest", choices=("rest", "transport"),
              doc="the guide's bone frames: each centre-strand frame turned by the least "
                  "rotation onto its guide bone (rest), or parallel-transported along the "
                  "guide (transport, ALGORITHMS §9.4), which twists bones where a guide "
                  "wiggles and swings members far from it"),
        Param("swing", "enum", default="limited", choices=("limited", "free"),
              doc="limited: a member sample strays from its guide's non-rigid motion (the "
                  "guide's displacement at the same relative arc length, after the "
                  "cluster's rigid motion) by at most as much as the guide moved "
                  "non-rigidly there; free: plain linear blend skinning (the paper), whose "
                  "bone rotations swing members 10-25 mm from a curling guide around "
                  "circles of that radius"),
    ]

    def compute(self, ctx: Context) -> dict:
        from hairgraph.hair.skinning import skin
        from hairgraph.limits import check_allocation
        from hairgraph.strands import Strands

        hair, guides = ctx.inputs["hair"], ctx.inputs["guides"]
        x, labels = _members(hair)
        rest, deformed = _bones(x, labels, guides)
        check_allocation(x.shape[0] * x.shape[1] * SKIN_BYTES_PER_SAMPLE, "Skin", "inputs.hair",
                         detail=f"{x.shape[0]:,} strands × {x.shape[1]} samples")
        p = ctx.params
        ctx.progress(0.1, f"skinning {x.shape[0]:,} strands on {len(rest)} guides")
        out = skin(x, labels, rest, deformed, k=p["bones"], eps_mm=p["epsilon"],
                   window=p["window"], fade_mm=p["root_fade"], scale_length=p["scale_length"],
                   frames=p["frames"], swing=p["swing"])
        shown = Strands(guides.points, guides.counts, guides.widths, dict(guides.primvars),
                        purpose="guide")
        return {"hair": Strands(out.reshape(-1, 3), hair.counts, hair.widths,
                                dict(hair.primvars), dict(hair.metadata), guides=shown)}


def _members(hair):
    """(N, n, 3) float32 members and their (N,) cluster labels."""
    import numpy as np

    from hairgraph_nodes._strands import fixed_points

    if hair.num_strands == 0:
        raise DataError("the hair has no strands", field="inputs.hair")
    if int(hair.counts.min()) < 2:
        raise DataError(f"{int((hair.counts < 2).sum()):,} strands have fewer than 2 points",
                        field="inputs.hair")
    labels = hair.primvars.get("clusterId")
    if labels is None:
        raise DataError("the hair has no hairgraph:clusterId; cluster it first (HelixFit's "
                        "hair output)", field="inputs.hair")
    labels = np.asarray(labels, dtype=np.int64)
    if labels.min() < 0:
        raise DataError("hairgraph:clusterId has negative values", field="inputs.hair")
    return fixed_points(hair), labels


def _bones(x, labels, guides):
    """Rest (K, n, 3) centre strands from the hair and deformed (K, n', 3) guides, checked
    against each other."""
    import numpy as np

    from hairgraph.hair.resample import resample_ragged

    k = guides.num_strands
    clusters = int(labels.max()) + 1
    if k != clusters:
        raise DataError(f"the guides layer has {k:,} guides but the hair has {clusters:,} "
                        "clusters (hairgraph:clusterId); both must come from one HelixFit",
                        field="inputs.guides")
    cid, centre = guides.primvars.get("clusterId"), guides.primvars.get("centreStrand")
    if cid is None or centre is None:
        raise DataError("the guides have no hairgraph:clusterId / hairgraph:centreStrand "
                        "(HelixFit's guides output)", field="inputs.guides")
    if not np.array_equal(np.asarray(cid), np.arange(k)):
        raise DataError("guide i must be cluster i (hairgraph:clusterId 0..K-1 in order)",
                        field="inputs.guides")
    centre = np.asarray(centre, dtype=np.int64)
    if centre.min() < 0 or centre.max() >= len(x) or np.any(labels[centre] != np.arange(k)):
        raise DataError("hairgraph:centreStrand does not name a member of each guide's "
                        "cluster in this hair", field="inputs.guides")
    if int(guides.counts.min()) < 2:
        raise DataError("a guide has fewer than 2 points", field="inputs.guides")
    if guides.is_fixed():
        return x[centre], guides.fixed_points()
    return x[centre], resample_ragged(guides.points, guides.counts, int(guides.counts.max()))
