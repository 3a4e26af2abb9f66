"""AMD TressFX ``.tfx`` guide strands, versions 3.x and 4.x (little-endian, binary).

Both versions start with ``float version``, ``uint32 numHairStrands``,
``uint32 numVerticesPerStrand``; every strand has the same number of vertices.

* 3.x (TressFX 3.1 SDK ``TressFXFileObject``, 296 bytes): ``numFollowHairsPerGuideHair``,
  ``bothEndsImmovable``, ``reserved1[31]``, then byte offsets ``verticesOffset``
  (float32[3] per vertex), ``perStrandThicknessOffset`` (float32 per strand),
  ``perStrandTexCoordOffset``, ``perVertexColorOffset``, ``guideHairStrandOffset``,
  ``perVertexTexCoordOffset`` and ``reserved2[32]``.
* 4.x (``TressFXTFXFileHeader``, 160 bytes): offsets ``offsetVertexPosition``
  (float32[4] per vertex: xyz and a movable flag), ``offsetStrandUV``, ``offsetVertexUV``,
  ``offsetStrandThickness`` (float32 per strand), ``offsetVertexColor``, ``reserved[32]``.

An offset of 0 means the array is absent. TressFX thickness is a per-strand scale factor,
not a width, so it is kept as the ``thickness`` primvar.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hairgraph.formats import HairFileError, make_strands, read_bytes, take
from hairgraph.strands import Strands

HEADER_V3 = np.dtype(
    [
        ("version", "<f4"),
        ("num_strands", "<u4"),
        ("verts_per_strand", "<u4"),
        ("follow_per_guide", "<u4"),
        ("both_ends_immovable", "<u4"),
        ("reserved1", "<u4", (31,)),
        ("off_positions", "<u4"),
        ("off_strand_thickness", "<u4"),
        ("off_strand_uv", "<u4"),
        ("off_vertex_color", "<u4"),
        ("off_guide_strand", "<u4"),
        ("off_vertex_uv", "<u4"),
        ("reserved2", "<u4", (32,)),
    ]
)
HEADER_V4 = np.dtype(
    [
        ("version", "<f4"),
        ("num_strands", "<u4"),
        ("verts_per_strand", "<u4"),
        ("off_positions", "<u4"),
        ("off_strand_uv", "<u4"),
        ("off_vertex_uv", "<u4"),
        ("off_strand_thickness", "<u4"),
        ("off_vertex_color", "<u4"),
        ("reserved", "<u4", (32,)),
    ]
)
assert HEADER_V3.itemsize == 296 and HEADER_V4.itemsize == 160


def read_tressfx(path: str | os.PathLike) -> Strands:
    """Read a TressFX 3.x or 4.x ``.tfx`` file.

    Returns
    -------
    Strands (S strands x numVerticesPerStrand points, file units); ``primvars["thickness"]``
    (S,) float32 when the file has per-strand thickness; metadata adds ``tressfx_version``
    (and, for 3.x, ``follow_hairs_per_guide`` and ``both_ends_immovable``).
    """
    name = Path(path).name
    buf = read_bytes(path)
    version = float(take(buf, "<f4", 1, 0, name, "version")[0])
    if not np.isfinite(version) or int(version) not in (3, 4):
        raise HairFileError(f"{name}: version is {version}; only TressFX 3.x and 4.x are read")
    v4 = int(version) == 4
    head = take(buf, HEADER_V4 if v4 else HEADER_V3, 1, 0, name, "header")[0]
    strands, per = int(head["num_strands"]), int(head["verts_per_strand"])
    if per < 2:
        raise HairFileError(f"{name}: numVerticesPerStrand is {per}; strands need >= 2")
    if int(head["off_positions"]) == 0:
        raise HairFileError(f"{name}: vertex position offset is 0 (no positions)")
    _check_fits(buf, name, head, strands, per, 16 if v4 else 12)
    width = 4 if v4 else 3
    positions = take(buf, "<f4", width * strands * per, int(head["off_positions"]), name,
                     "vertex positions").reshape(-1, width)[:, :3]
    primvars = {}
    if int(head["off_strand_thickness"]):
        primvars["thickness"] = take(buf, "<f4", strands, int(head["off_strand_thickness"]),
                                     name, "strand thickness").astype(np.float32)
    metadata = {"tressfx_version": version}
    if not v4:
        metadata["follow_hairs_per_guide"] = int(head["follow_per_guide"])
        metadata["both_ends_immovable"] = bool(head["both_ends_immovable"])
    return make_strands(
        path,
        f"tressfx-{int(version)}",
        positions,
        np.full(strands, per, dtype=np.int64),
        primvars=primvars,
        metadata=metadata,
    )


def _check_fits(buf: bytes, name: str, head, strands: int, per: int, stride: int) -> None:
    """Name the counts when the position array cannot fit in the file."""
    end = int(head["off_positions"]) + stride * strands * per
    if end > len(buf):
        raise HairFileError(
            f"{name}: numHairStrands {strands} x numVerticesPerStrand {per} positions need "
            f"{end} bytes but the file has {len(buf)}"
        )
