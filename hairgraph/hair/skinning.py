"""Linear blend skinning of cluster members on their centre strand's bones (ALGORITHMS §9.4–9.5;
paper §5.3, Figure 7).

Each cluster's rest centre strand S_c and its deformed version S_d (the helix-fitted strand
aligned by non-rigid ICP, :mod:`hairgraph.hair.icp`) are cut into the same B bones (segment k
of each). A bone's transform re-emits a point expressed in the rest bone's twist-free frame
from the deformed bone: ``M_k(x) = o_k^d + F_k^d F_k^cᵀ (x - o_k^c)`` (``o`` the bone's start,
``F = [t u v]`` the Bishop frame, :func:`hairgraph.hair.frames.bishop_frames`), i.e.
``R_k = F_k^d F_k^cᵀ`` and ``T_k = o_k^d - R_k o_k^c``. Every sample of every member is moved
by the blend ``Σ w_b (R_b x + T_b)`` over the 4 bones of its cluster nearest to it (exact
point-to-segment distances, ``w_b ∝ (d_b + ε)⁻²``, ε = 0.5 mm), among the bones within ±0.2
normalised arc length of the sample; samples past S_c's length by more than that use the
last bone. Where a guide curls, its bones' rotations would swing members far from it around
circles of their own distance; :func:`limit_swing` keeps each member sample within as far
of its guide's own non-rigid motion as the guide moved non-rigidly there (exact for rigid
motions, which LBS carries exactly). Finally each member's root is put back where it was
(on the scalp) and the correction fades out linearly over the first 20 mm of arc length.

Deformed frames (``frames``). ``"transport"`` (ALGORITHMS §9.4) parallel-transports the
first deformed frame along S_d as the rest frames are transported along S_c; each chain is
twist-free along its own curve, but the two accumulate different twists (a parallel
transport's holonomy depends on the path), so a guide whose tangents wiggle where its centre
strand's do not ends up with bones turned about their tangents by tens of degrees that no
part of the deformation asked for, and a member 10 mm from the bone swings by as many
millimetres. ``"rest"`` (default) takes each deformed frame to be the rest frame carried by
the root rotation and then by the minimal rotation from the carried rest tangent onto the
deformed one: R_k = Rmin(R_root t_k^c → t_k^d) R_root, the least rotation that lays bone k
of the rest on bone k of the guide, with no twist but the root's. Both are exact for a rigid
motion (R_root is then the motion's rotation and every Rmin the identity), and both leave
the rest frames twist-free. On the demo photo (300 clusters, benchmarks/single_view.py) the
bone rotations drop from 10.9° mean / 73° p99 to about the guides' tangent changes (5° / 40°),
and the skinned hair's silhouette IoU with the photo's mask from 0.782 to 0.805.

Root frames. The first deformed frame is the rest one carried by a rotation ``R_root`` that
takes the first rest tangent to the first deformed one; the reference vector ``u_0^c`` itself
cancels in ``F^d F^cᵀ``. ALGORITHMS §9.4 takes ``R_root`` minimal (no turn about the tangent),
but then a rigid motion of a curved centre strand that turns it about its first segment does
not move its members rigidly. Here ``R_root`` is the minimal rotation followed by the turn
about the deformed first tangent that best aligns the two strands (least squares over their
root-relative samples): exact for any rigid motion. The turn is only observable on a strand
that leaves the line of its first segment, so it fades to 0 (the minimal rotation) as the RMS
distance of either strand from that line drops from 2 mm to 1 mm.

Cost (benchmarks/skinning.py, 300 clusters, 10,000 members x 100 samples, CPU seconds on
one core): frames and transforms 0.06 s, the weights 0.8 s (the compiled windowed search of
:mod:`hairgraph.hair.curve_kernels`, about 36 exact point-segment distances per sample), the
blend 0.4 s (numpy, one gather of packed R | T per chunk of members), root pinning 0.06 s;
about 120 MiB of numpy temporaries at the peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hairgraph.hair.curve_kernels import nearest_segments
from hairgraph.hair.frames import bishop_frames, cross, edge_tangents, minimal_rotation
from hairgraph.hair.icp import normalised_arc
from hairgraph.hair.resample import arc_lengths, resample_fixed

__all__ = [
    "Bones",
    "blend",
    "bone_transforms",
    "cluster_rigid_motions",
    "limit_swing",
    "offset_transfer",
    "pin_roots",
    "root_rotation",
    "skin",
    "skinning_weights",
]

BONES_PER_SAMPLE = 4  # [paper]
EPS_MM = 0.5  # ε of the inverse-square weights [default]
WINDOW = 0.2  # arc-length window of the bones a sample may use [default]
FADE_MM = 20.0  # the root correction fades out over this arc length [default]
TWIST_MIN_MM, TWIST_FULL_MM = 1.0, 2.0  # see root_rotation
SWINGS = ("limited", "free")  # see limit_swing
_CHUNK_SAMPLES = 1 << 17  # samples blended per numpy pass (bounds the gathered transforms)


@dataclass(frozen=True)
class Bones:
    """The bones of the rest centre strands and their rest -> deformed transforms.

    Attributes
    ----------
    joints : (C, B + 1, 3) float64, mm: the rest strands' vertices; bone k runs from joint k
        to joint k + 1.
    arc : (C, B + 1) float64 normalised arc length of the rest joints (0 ... 1).
    length : (C,) float64, mm, the rest strands' lengths.
    rotation : (C, B, 3, 3) float64 R_k (a rotation, or with ``scale_length`` a rotation
        times a stretch along the rest bone).
    translation : (C, B, 3) float64 T_k, mm.
    """

    joints: np.ndarray
    arc: np.ndarray
    length: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray

    @property
    def count(self) -> int:
        """B, bones per cluster."""
        return self.rotation.shape[1]


def _apply(r: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``r (C, 3, 3)`` applied to the points ``x (C, n, 3)``."""
    return np.einsum("cij,cnj->cni", r, x)


def root_rotation(rest: np.ndarray, deformed: np.ndarray, twist_min_mm: float = TWIST_MIN_MM,
                  twist_full_mm: float = TWIST_FULL_MM) -> np.ndarray:
    """``R_root``: the rotation carrying the first rest frame to the first deformed one.

    The minimal rotation taking the first rest edge tangent ``t^c`` to the deformed one
    ``t^d``, then the turn φ about ``t^d`` minimising ``Σ_i |Rot(t^d, φ) a_i - b_i|²`` over
    the root-relative samples ``a_i = R_min (x^c_i - x^c_0)``, ``b_i = x^d_i - x^d_0``
    (closed form: φ = atan2(Σ (a⊥ x b⊥)·t^d, Σ a⊥·b⊥), ⊥ = across ``t^d``). φ is scaled by
    ``clip((ρ - twist_min_mm) / (twist_full_mm - twist_min_mm), 0, 1)`` with ρ the smaller
    RMS |a⊥|, |b⊥| (mm): a strand along the line of its first edge shows no turn.

    Parameters
    ----------
    rest, deformed : (C, n, 3) float, mm, the same sample count (corresponding samples).

    Returns
    -------
    (C, 3, 3) float64 rotations; for a rigid motion ``deformed = Q rest + b`` of strands that
    leave their first edge's line by more than ``twist_full_mm``, exactly Q.
    """
    rest = np.asarray(rest, dtype=np.float64)
    deformed = np.asarray(deformed, dtype=np.float64)
    tc, td = edge_tangents(rest)[:, 0], edge_tangents(deformed)[:, 0]
    r_min = minimal_rotation(tc, td)
    a = _apply(r_min, rest - rest[:, :1])
    b = deformed - deformed[:, :1]
    a -= np.einsum("cni,ci->cn", a, td)[..., None] * td[:, None]
    b -= np.einsum("cni,ci->cn", b, td)[..., None] * td[:, None]
    s_cos = np.einsum("cni,cni->c", a, b)
    s_sin = np.einsum("cni,ci->c", cross(a, b), td)
    rho = np.sqrt(np.minimum((a * a).sum(-1).mean(-1), (b * b).sum(-1).mean(-1)))
    gate = np.clip((rho - twist_min_mm) / (twist_full_mm - twist_min_mm), 0.0, 1.0)
    phi = np.arctan2(s_sin, s_cos) * gate
    return Rotation.from_rotvec(td * phi[:, None]).as_matrix() @ r_min


FRAMES = ("rest", "transport")


def bone_transforms(rest: np.ndarray, deformed: np.ndarray, scale_length: bool = False,
                    bones: int | None = None, frames: str = "rest") -> Bones:
    """Per-bone rigid transforms from the rest centre strands to the deformed ones (§9.4–9.5).

    Parameters
    ----------
    rest : (C, n, 3) float, mm, S_c, root first.  deformed : (C, n', 3) float, mm, S_d.
    scale_length : stretch each bone's along-tangent coordinate by the deformed/rest bone
        length (then S_c's vertices map exactly onto S_d's); default rigid bones.
    bones : B; default n - 1. Both strands are resampled to B + 1 points uniform in arc
        length (float32 precision) when B + 1 differs from n or n' (bone k <-> bone k);
        otherwise they are used as given, sample k <-> sample k.
    frames : how the deformed bones' frames follow the rest ones (module docstring):
        ``"rest"`` (each rest frame turned by the least rotation onto its deformed bone
        after the root rotation) or ``"transport"`` (ALGORITHMS §9.4: parallel transport
        along the deformed strand).

    Returns
    -------
    :class:`Bones`.
    """
    if frames not in FRAMES:
        raise ValueError(f"skinning: frames must be one of {FRAMES}, got {frames!r}")
    rest = np.asarray(rest, dtype=np.float64)
    deformed = np.asarray(deformed, dtype=np.float64)
    if rest.ndim != 3 or deformed.ndim != 3 or rest.shape[0] != deformed.shape[0]:
        raise ValueError(f"skinning: rest {rest.shape} and deformed {deformed.shape} strands "
                         "must be (C, n, 3) with the same C")
    count = (rest.shape[1] if bones is None else bones + 1)
    if count < 2:
        raise ValueError("skinning: centre strands need at least one bone")
    if rest.shape[1] != count or deformed.shape[1] != count:
        rest = resample_fixed(rest, count).astype(np.float64)
        deformed = resample_fixed(deformed, count).astype(np.float64)
    f_rest = bishop_frames(rest)
    r_root = root_rotation(rest, deformed)
    if frames == "transport":
        f_def = bishop_frames(deformed, np.einsum("cij,cj->ci", r_root, f_rest[:, 0, :, 1]))
    else:
        carried = r_root[:, None] @ f_rest  # (C, B, 3, 3): rest frames turned by R_root
        t_def = edge_tangents(deformed)
        turn = minimal_rotation(carried[..., 0].reshape(-1, 3), t_def.reshape(-1, 3))
        f_def = turn.reshape(carried.shape) @ carried
    if scale_length:
        ratio = np.linalg.norm(np.diff(deformed, axis=1), axis=-1) / np.maximum(
            np.linalg.norm(np.diff(rest, axis=1), axis=-1), 1e-12)
        f_def = f_def.copy()
        f_def[..., 0] *= ratio[..., None]
    rot = f_def @ np.swapaxes(f_rest, -1, -2)
    trans = deformed[:, :-1] - np.einsum("cbij,cbj->cbi", rot, rest[:, :-1])
    return Bones(joints=rest, arc=normalised_arc(rest), length=arc_lengths(rest)[:, -1],
                 rotation=rot, translation=trans)


def _check_members(members: np.ndarray, labels: np.ndarray, clusters: int):
    members = np.asarray(members)
    labels = np.asarray(labels)
    if members.ndim != 3 or members.shape[1] < 2 or members.shape[2] != 3:
        raise ValueError(f"skinning: members must be (N, m >= 2, 3), got {members.shape}")
    if labels.shape != members.shape[:1]:
        raise ValueError(f"skinning: {labels.shape} labels for {members.shape[0]} members")
    if labels.size and (labels.min() < 0 or labels.max() >= clusters):
        raise ValueError(f"skinning: labels must lie in [0, {clusters})")
    return members, labels.astype(np.int64)


def skinning_weights(members: np.ndarray, labels: np.ndarray, bones: Bones,
                     k: int = BONES_PER_SAMPLE, eps_mm: float = EPS_MM,
                     window: float = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` nearest bones of each member sample and their weights (§9.5).

    Parameters
    ----------
    members : (N, m, 3) float, mm, rest strands, root first.  labels : (N,) int, the cluster
        of each member, in [0, C).  bones : from :func:`bone_transforms`.
    k : bones per sample (4 [paper]).  eps_mm : ε of ``w ∝ (d + ε)⁻²`` (0.5 mm).
    window : a sample at arc length s (mm) may use the bones whose normalised arc-length
        interval meets ``s / L_c ± window`` (L_c its centre strand's length); with none
        there, the last bone.

    Returns
    -------
    idx : (N, m, k) int32 bone indices within the member's cluster, nearest first.
    weights : (N, m, k) float32, summing to 1 over k; 0 for the slots of a sample that had
        fewer than ``k`` bones in its window.
    """
    members, labels = _check_members(members, labels, bones.rotation.shape[0])
    x = np.ascontiguousarray(members)
    if x.dtype not in (np.float32, np.float64):
        x = x.astype(np.float64)
    tx = arc_lengths(x) / np.maximum(bones.length[labels], 1e-9)[:, None]
    idx = np.empty(x.shape[:2] + (k,), dtype=np.int32)
    dist = np.empty(x.shape[:2] + (k,))
    nearest_segments(x, tx, labels, np.ascontiguousarray(bones.joints),
                     np.ascontiguousarray(bones.arc), float(window), int(k), idx, dist)
    w = np.where(np.isfinite(dist), 1.0 / (dist + eps_mm) ** 2, 0.0)
    w /= w.sum(axis=-1, keepdims=True)
    return idx, w.astype(np.float32)


def blend(members: np.ndarray, labels: np.ndarray, idx: np.ndarray, weights: np.ndarray,
          bones: Bones) -> np.ndarray:
    """Linear blend skinning ``x' = Σ_b w_b (R_b x + T_b)`` (§9.5).

    Parameters
    ----------
    members : (N, m, 3) float, mm.  labels : (N,) int clusters.  idx, weights : (N, m, k)
        from :func:`skinning_weights`.  bones : from :func:`bone_transforms`.

    Returns
    -------
    (N, m, 3), mm, in the members' float dtype (float64 for other inputs).
    """
    members, labels = _check_members(members, labels, bones.rotation.shape[0])
    dtype = members.dtype if members.dtype in (np.float32, np.float64) else np.float64
    c_count, b_count = bones.rotation.shape[:2]
    packed = np.concatenate([bones.rotation.reshape(c_count * b_count, 9),
                             bones.translation.reshape(c_count * b_count, 3)], axis=1)
    packed = packed.astype(dtype)  # (C B, 12): one gather fetches a bone's R and T
    out = np.empty(members.shape, dtype=dtype)
    m = members.shape[1]
    step = max(1, _CHUNK_SAMPLES // m)
    for lo in range(0, members.shape[0], step):
        sl = slice(lo, lo + step)
        g = (labels[sl, None, None] * b_count + idx[sl]).reshape(-1, idx.shape[-1])
        w = weights[sl].reshape(g.shape).astype(dtype)
        w /= w.sum(axis=-1, keepdims=True)  # float32 weights: sum exactly 1 in dtype
        mix = np.einsum("pk,pkq->pq", w, packed[g])  # (P, 12) blended R | T
        x = members[sl].reshape(-1, 3).astype(dtype, copy=False)
        y = np.einsum("pij,pj->pi", mix[:, :9].reshape(-1, 3, 3), x) + mix[:, 9:]
        out[sl] = y.reshape(-1, m, 3)
    return out


def pin_roots(original: np.ndarray, skinned: np.ndarray, fade_mm: float = FADE_MM):
    """Put each skinned member's root back on the original root (the scalp).

    Translates member i by ``original_i,0 - skinned_i,0``, faded linearly to 0 over the first
    ``fade_mm`` of the original's arc length (0: the root sample only).

    Parameters
    ----------
    original, skinned : (N, m, 3) float, mm.

    Returns
    -------
    (N, m, 3) in ``skinned``'s dtype; its root samples equal ``original``'s.
    """
    arc = arc_lengths(original)
    fade = (arc == 0.0) if fade_mm <= 0 else np.clip(1.0 - arc / fade_mm, 0.0, 1.0)
    fade[:, 0] = 1.0
    shift = np.asarray(original[:, :1], dtype=np.float64) - skinned[:, :1]
    out = skinned + (fade[..., None] * shift).astype(skinned.dtype)
    out[:, 0] = original[:, 0]
    return out


def skin(members: np.ndarray, labels: np.ndarray, rest: np.ndarray, deformed: np.ndarray,
         k: int = BONES_PER_SAMPLE, eps_mm: float = EPS_MM, window: float = WINDOW,
         fade_mm: float = FADE_MM, scale_length: bool = False,
         frames: str = "rest", swing: str = "limited") -> np.ndarray:
    """Carry the deformation rest -> deformed of each cluster's centre strand to its members.

    :func:`bone_transforms`, :func:`skinning_weights`, :func:`blend`, then (``swing:
    "limited"``) :func:`limit_swing`, and :func:`pin_roots`.

    Parameters
    ----------
    members : (N, m, 3) float, mm, root first.  labels : (N,) int cluster of each, in [0, C).
    rest : (C, n, 3) float, mm, the centre strands S_c.  deformed : (C, n', 3) float, mm, S_d.
    k, eps_mm, window : see :func:`skinning_weights`.  fade_mm : see :func:`pin_roots`.
    scale_length, frames : see :func:`bone_transforms`.
    swing : ``"limited"`` (:func:`limit_swing`) or ``"free"`` (plain LBS, the paper).

    Returns
    -------
    (N, m, 3), mm, in the members' float dtype, roots unchanged.
    """
    if swing not in SWINGS:
        raise ValueError(f"skinning: swing must be one of {SWINGS}, got {swing!r}")
    bones = bone_transforms(rest, deformed, scale_length=scale_length, frames=frames)
    idx, w = skinning_weights(members, labels, bones, k=k, eps_mm=eps_mm, window=window)
    out = blend(members, labels, idx, w, bones)
    if swing == "limited":
        out = limit_swing(members, labels, rest, deformed, out)
    return pin_roots(members, out, fade_mm)


def cluster_rigid_motions(rest: np.ndarray, deformed: np.ndarray):
    """Each cluster's least-squares rigid motion of its centre strand onto its guide.

    Parameters
    ----------
    rest, deformed : (C, n, 3) float, mm, corresponding samples.

    Returns
    -------
    (R (C, 3, 3), T (C, 3) mm) with ``deformed_c ≈ R_c rest_c + T_c`` (Umeyama without
    scale): exact for a rigid motion, about the identity for curls added along the strand.
    """
    from hairgraph.hair.align import umeyama

    r = np.empty((len(rest), 3, 3))
    t = np.empty((len(rest), 3))
    for c, (a, b) in enumerate(zip(rest, deformed, strict=True)):
        _, r[c], t[c] = umeyama(a, b, scale=False)
    return r, t


def limit_swing(members: np.ndarray, labels: np.ndarray, rest: np.ndarray,
                deformed: np.ndarray, skinned: np.ndarray) -> np.ndarray:
    """Limit how far LBS swings a member sample away from its guide's own motion.

    A bone's rotation carries every sample near it rigidly about the bone. Where a guide
    curls, its bones turn by tens of degrees within a curl, and a member 10-25 mm from the
    centre strand (the clusters' median and p90) swings around a circle of that radius: on
    the fidelity benchmark, clusters whose guide moved 4-8 mm in depth had members moved
    50-65 mm, and Skin cost its result 1.1-1.2 points of depth order on curly styles.

    The reference of each member sample is its cluster's rigid motion K
    (:func:`cluster_rigid_motions`) plus the guide's remaining displacement
    ``δ(t) = S_d(t) - K S_c(t)`` at the sample's normalised arc length t (the offset
    transfer of the non-rigid part, :func:`offset_transfer`). The skinned sample is kept
    where it lies within ``|δ(t)|`` of that reference and pulled back onto that distance
    otherwise: a member strays from its guide's non-rigid motion by at most as much as the
    guide moved non-rigidly there. A rigid motion (δ = 0, and LBS is exact: the skinned
    sample *is* the reference) is carried unchanged, and so is a large bend, whose δ grows
    with the distance from the bend; only the swing of members far from a curling guide is cut.

    Parameters
    ----------
    members : (N, m, 3) float, mm, rest.  labels : (N,) int clusters.
    rest : (C, n, 3), deformed : (C, n', 3) float, mm (resampled to one count when n' ≠ n).
    skinned : (N, m, 3) float, mm, the members after :func:`blend`.

    Returns
    -------
    (N, m, 3) in ``skinned``'s dtype.
    """
    rest = np.asarray(rest, np.float64)
    deformed = np.asarray(deformed, np.float64)
    if deformed.shape[1] != rest.shape[1]:
        deformed = resample_fixed(deformed, rest.shape[1]).astype(np.float64)
    r, t = cluster_rigid_motions(rest, deformed)
    members = np.asarray(members, np.float64)
    rt = np.swapaxes(r, -1, -2)
    moved = members @ rt[labels] + t[labels][:, None]
    reference = offset_transfer(moved, labels, rest @ rt + t[:, None], deformed)
    allowed = np.linalg.norm(reference - moved, axis=-1)
    excess = np.asarray(skinned, np.float64) - reference
    dist = np.linalg.norm(excess, axis=-1)
    scale = np.where(dist > allowed, allowed / np.maximum(dist, 1e-12), 1.0)
    return (reference + scale[..., None] * excess).astype(skinned.dtype)


def offset_transfer(members: np.ndarray, labels: np.ndarray, rest: np.ndarray,
                    deformed: np.ndarray) -> np.ndarray:
    """The naive transfer the paper rejects (Figure 7c), for comparisons only: every member
    sample moves by ``S_d(t) - S_c(t)``, interpolated at the sample's normalised arc length t
    along its member (t measured along S_c for S_c's samples).

    Parameters
    ----------
    members : (N, m, 3) float, mm.  labels : (N,) int.  rest, deformed : (C, n, 3) float,
        mm, corresponding samples.

    Returns
    -------
    (N, m, 3) float64, mm.
    """
    members, labels = _check_members(members, labels, np.shape(rest)[0])
    rest = np.asarray(rest, np.float64)
    c_count, n = rest.shape[:2]
    shift = (np.asarray(deformed, np.float64) - rest).reshape(-1, 3)  # (C n, 3)
    # One sorted key for every cluster's arc lengths: cluster c owns [2c, 2c + 1].
    key = (2.0 * np.arange(c_count)[:, None] + normalised_arc(rest)).ravel()
    q = 2.0 * labels[:, None] + normalised_arc(members)
    start = (labels * n)[:, None]
    j = np.clip(np.searchsorted(key, q, side="right") - 1, start, start + n - 2)
    span = key[j + 1] - key[j]
    f = np.divide(q - key[j], span, out=np.zeros_like(q), where=span > 0)[..., None]
    return members + (1.0 - f) * shift[j] + f * shift[j + 1]
