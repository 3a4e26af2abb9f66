"""USD hair files: BasisCurves layers as they are, Mesh layers as hair cards (ALGORITHMS §1.2).

pxr is imported only when a USD file is actually read, so the format registry stays light.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from hairgraph.formats import HairFileError, check_card_budget, make_strands
from hairgraph.strands import Strands


def read_usd_hair(path: str | os.PathLike) -> Strands:
    """Strands of a USD layer, in mm with y up: its BasisCurves, or its Mesh read as cards.

    A layer with both reads the curves. Errors name the file (LayerError / HairFileError).
    """
    from pxr import UsdGeom

    from hairgraph.usd_io import open_composed_stage, read_mesh, read_strands

    stage, _ = open_composed_stage(path)  # composition problems: one LayerError, with lines
    prims = list(stage.Traverse())
    if any(p.IsA(UsdGeom.BasisCurves) for p in prims):
        strands = read_strands(path)
        if strands.num_strands == 0:
            raise HairFileError(f"{Path(path).name}: the BasisCurves hold no strands")
        return strands
    if not any(p.IsA(UsdGeom.Mesh) for p in prims):
        raise HairFileError(f"{Path(path).name}: no BasisCurves and no Mesh (hair cards) in "
                            "the layer")
    from hairgraph.hair.cards import cards_to_strands

    mesh = read_mesh(path)
    uvs, face_uvs = None, None
    if "uvs" in mesh:
        uvs = mesh["uvs"]
        face_uvs = mesh.get("uv_faces")
        if face_uvs is None and mesh.get("uv_interpolation") not in ("vertex", "varying"):
            uvs = None
    check_card_budget(mesh["points"], mesh["faces"], 1.0, 1.0, Path(path).name)
    points, counts = cards_to_strands(mesh["points"], mesh["faces"], uvs, face_uvs)
    return make_strands(path, "usd-cards", np.asarray(points), np.asarray(counts),
                        units_hint="mm", metadata={"num_faces": int(mesh["faces"].shape[0])})
