"""The review stage ``hair.usda`` (DESIGN §6): every curve-producing node as a variant.

``/Hair`` carries a variant set ``stage`` with one variant per node; inside a variant ``/Hair``
references the node's override layers (strongest first) and then the node's own layer, all at
prim path ``/Hair`` (explicit, since override layers may lack a ``defaultPrim``). ``/Head`` and
``/Camera`` reference the head-mesh and photo-camera layers. Opening the file in usdview and
switching the variant shows every stage of the pipeline.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from pxr import Sdf

from hairgraph.usd_io import (
    HAIR_PRIM,
    LayerError,
    _export,
    _new_layer,
    _open_layer,
    _writable,
)

__all__ = ["write_review_stage", "VARIANT_SET"]

VARIANT_SET = "stage"


def _asset_path(target: Path, folder: Path) -> str:
    """``./relative`` when ``target`` is inside ``folder`` (links not followed: a run folder
    links its database into the cache, and the review stage should say where a user finds
    it), else the absolute path."""
    absolute = Path(os.path.abspath(target))
    if absolute.is_relative_to(folder):
        return "./" + absolute.relative_to(folder).as_posix()
    return target.resolve().as_posix()


def _root_prim_path(layer: Sdf.Layer) -> Sdf.Path:
    """The layer's default prim, else its first root prim; LayerError if it has none."""
    if layer.HasDefaultPrim() and layer.GetPrimAtPath("/" + layer.defaultPrim):
        return Sdf.Path("/" + layer.defaultPrim)
    if layer.rootPrims:
        return layer.rootPrims[0].path
    raise LayerError(f"{layer.realPath}: layer has no root prim to reference")


def _reference(prim: Sdf.PrimSpec, layer_path: Path, folder: Path) -> None:
    layer = _open_layer(layer_path)
    ref = Sdf.Reference(_asset_path(layer_path, folder), _root_prim_path(layer))
    prim.referenceList.prependedItems = [ref]


def write_review_stage(
    path: str | os.PathLike,
    variants: Sequence[tuple[str, str | os.PathLike, Sequence[str | os.PathLike]]],
    selected: str,
    slots: dict[str, str | os.PathLike] | None = None,
) -> None:
    """Write the review stage (``hair.usda``) atomically.

    Parameters
    ----------
    path : destination ``.usda`` (or ``.usdc``) file.
    variants : ``(node name, node layer, override layers)`` per curve-producing node, in cook
        order; ``override layers[0]`` is the strongest. Override layers without a ``/Hair``
        prim contribute nothing and are skipped.
    selected : the variant selected by default (usually the final node).
    slots : other layers by review role (``camera``, ``head``: see
        :data:`hairgraph.artifacts.REVIEW_ROLES`), each referenced (its default prim) at the
        root prim named after its role (``/Camera``, ``/Head``).

    Paths inside the review stage's folder are written relative to it (``./...``).

    Raises
    ------
    ValueError : no variants, duplicate or invalid variant names, ``selected`` not among them.
    LayerError : a referenced layer is missing or unreadable.
    """
    path = _writable(path)
    folder = Path(os.path.abspath(path.parent))
    names = [v[0] for v in variants]
    if not names:
        raise ValueError(f"{path}: review stage needs at least one variant")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate variant names in {names}")
    if selected not in names:
        raise ValueError(f"{path}: selected variant {selected!r} is not one of {names}")

    layer = _new_layer("Hair", None)
    hair = Sdf.PrimSpec(layer, "Hair", Sdf.SpecifierDef, "Xform")
    hair.kind = "component"
    vset = Sdf.VariantSetSpec(hair, VARIANT_SET)
    hair.variantSetNameList.prependedItems = [VARIANT_SET]
    hair_path = Sdf.Path(HAIR_PRIM)
    for name, node_layer, overrides in variants:
        try:
            variant = Sdf.VariantSpec(vset, name)
        except Exception as exc:
            raise ValueError(f"{path}: invalid variant name {name!r}: {exc}") from None
        refs = []
        for override in overrides:
            src = _open_layer(override, role="override layer")
            if src.GetPrimAtPath(hair_path):
                refs.append(Sdf.Reference(_asset_path(Path(override), folder), hair_path))
        _open_layer(node_layer, role="node layer")
        refs.append(Sdf.Reference(_asset_path(Path(node_layer), folder), hair_path))
        variant.primSpec.referenceList.prependedItems = refs
    hair.variantSelections[VARIANT_SET] = selected
    for role, slot_layer in sorted((slots or {}).items()):
        prim = Sdf.PrimSpec(layer, role.title(), Sdf.SpecifierDef)
        _reference(prim, Path(slot_layer), folder)
    _export(layer, path)
