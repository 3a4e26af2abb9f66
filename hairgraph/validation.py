"""USD validation of hairgraph layers: pxr's stock validators plus hairgraph's curve checks.

hairgraph's checks are registered with ``UsdValidation.ValidationRegistry`` as ordinary
validators (usd-core 26.11's Python bindings expose ``RegisterPrimValidator`` and
``RegisterStageValidator``; the task functions receive ``(prim | stage, timeRange)``), so they
run in the same ``UsdValidation.ValidationContext`` as the stock ones and any tool that loads
all validators after :func:`register_validators` sees them too. Their names start with
``hairgraph:`` and they carry the keyword ``hairgraph``:

- ``hairgraph:CurveVertexCounts`` -- ``curveVertexCounts`` exist, are >= 0 and sum to the
  number of points; every curve has >= 2 points (>= 4, 3n+1 for cubic bezier);
- ``hairgraph:CurveWidthsSize`` -- ``widths`` size matches its interpolation;
- ``hairgraph:CurveFiniteValues`` -- no NaN/inf in ``points`` or ``widths``;
- ``hairgraph:CurveTypeAuthored`` -- ``type`` is authored (else it falls back to cubic);
- ``hairgraph:StageUnits`` -- authored ``metersPerUnit`` is 0.001 and ``upAxis`` is Y (the
  stock ``StageMetadataChecker`` validators report missing metadata and ``defaultPrim``);
  a ``metersPerUnit`` that is not a finite positive number, or an ``upAxis`` other than Y/Z,
  is reported as unusable (``InvalidMetersPerUnit``, ``InvalidUpAxis``): readers refuse it;
- ``hairgraph:WidthsNonNegative`` (a layer validator, so it also sees ``over`` opinions in
  override layers and every sublayer) -- no authored ``widths`` value is negative.

Composition problems (a missing sublayer or reference, a cycle) are reported by the stock
``usdValidation:CompositionErrorTest``; USD's own warnings while opening the stage are kept
off stderr.
"""

from __future__ import annotations

import functools
import math
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Sdf, Tf, Usd, UsdGeom, UsdValidation

from hairgraph.usd_io import (
    METERS_PER_UNIT,
    UP_AXIS,
    LayerError,
    _open_layer,
    attribute_value,
    open_stage,
)

__all__ = ["Problem", "validate_layer", "register_validators", "HAIRGRAPH_VALIDATORS"]

_V = UsdValidation
_ERROR = _V.ValidationErrorType.Error
_WARN = _V.ValidationErrorType.Warn
_LOCK = threading.Lock()


@dataclass(frozen=True)
class Problem:
    """One validation problem (an error or a warning) found in a layer."""

    layer: str
    prim: str
    check: str
    message: str
    severity: str = "error"

    def __str__(self) -> str:
        prefix = "warning: " if self.severity == "warning" else ""
        return f"{self.layer}: {self.prim}: {self.check}: {prefix}{self.message}"


# --------------------------------------------------------------------------------------------
# hairgraph's checks (each returns a list of (error name, message))


def _check_counts(prim: Usd.Prim) -> list[tuple[str, str]]:
    curves = UsdGeom.BasisCurves(prim)
    counts_v = attribute_value(curves.GetCurveVertexCountsAttr())
    points_v = attribute_value(curves.GetPointsAttr())
    if counts_v is None:
        return [("MissingCurveVertexCounts", "curveVertexCounts is not authored")]
    counts = np.asarray(counts_v, dtype=np.int64).reshape(-1)
    num_points = 0 if points_v is None else len(points_v)
    out = []
    if counts.size and counts.min() < 0:
        out.append(("NegativeCount", f"{int((counts < 0).sum())} curves have negative counts"))
    if int(counts.sum()) != num_points:
        out.append(
            (
                "CountsMismatch",
                f"curveVertexCounts sum to {int(counts.sum())} but there are "
                f"{num_points} points",
            )
        )
    short = int((counts < 2).sum())
    if short:
        out.append(("CurveTooShort", f"{short} curves have fewer than 2 points"))
    if curves.GetTypeAttr().Get() == UsdGeom.Tokens.cubic and curves.GetWrapAttr().Get() in (
        UsdGeom.Tokens.nonperiodic,
        UsdGeom.Tokens.pinned,
    ):
        basis = curves.GetBasisAttr().Get()
        bad = counts < 4
        if basis == UsdGeom.Tokens.bezier:
            bad |= (counts - 4) % 3 != 0
        if bad.any():
            out.append(
                (
                    "CubicVertexCounts",
                    f"{int(bad.sum())} cubic {basis} curves have vertex counts that are not "
                    "valid for that basis (bezier needs 3n+1 >= 4)",
                )
            )
    return out


def _check_widths(prim: Usd.Prim) -> list[tuple[str, str]]:
    curves = UsdGeom.BasisCurves(prim)
    widths = attribute_value(curves.GetWidthsAttr())
    if widths is None:
        return []
    n = len(widths)
    t = Usd.TimeCode.Default()
    interp = curves.GetWidthsInterpolation()
    expected = {
        UsdGeom.Tokens.constant: lambda: 1,
        UsdGeom.Tokens.uniform: lambda: curves.ComputeUniformDataSize(t),
        UsdGeom.Tokens.varying: lambda: curves.ComputeVaryingDataSize(t),
        UsdGeom.Tokens.vertex: lambda: curves.ComputeVertexDataSize(t),
        UsdGeom.Tokens.faceVarying: lambda: curves.ComputeVaryingDataSize(t),
    }.get(interp, lambda: -1)()
    if n == expected:
        return []
    fits = curves.ComputeInterpolationForSize(n, t) or "no interpolation"
    return [
        (
            "WidthsSizeMismatch",
            f"widths has {n} values but {interp} interpolation needs {expected} "
            f"(that size fits {fits})",
        )
    ]


def _check_finite(prim: Usd.Prim) -> list[tuple[str, str]]:
    curves = UsdGeom.BasisCurves(prim)
    out = []
    for name, attr in (("points", curves.GetPointsAttr()), ("widths", curves.GetWidthsAttr())):
        value = attribute_value(attr)
        if value is None:
            continue
        arr = np.asarray(value, dtype=np.float64)
        bad = int((~np.isfinite(arr)).any(axis=-1).sum()) if arr.ndim > 1 else int(
            (~np.isfinite(arr)).sum()
        )
        if bad:
            out.append(("NonFiniteValues", f"{name} has {bad} NaN or infinite values"))
    return out


def _check_type(prim: Usd.Prim) -> list[tuple[str, str]]:
    if UsdGeom.BasisCurves(prim).GetTypeAttr().HasAuthoredValue():
        return []
    return [
        (
            "TypeNotAuthored",
            "type is not authored and falls back to cubic (bezier needs 3n+1 vertices); "
            "author type = \"linear\" for polylines",
        )
    ]


def _check_stage(stage: Usd.Stage) -> list[tuple[str, str]]:
    out = []
    if stage.HasAuthoredMetadata("metersPerUnit"):
        mpu = float(stage.GetMetadata("metersPerUnit"))
        if not (math.isfinite(mpu) and mpu > 0):
            out.append(
                (
                    "InvalidMetersPerUnit",
                    f"metersPerUnit is {mpu:g}: it must be a finite positive number "
                    f"(hairgraph layers use {METERS_PER_UNIT}, millimetres); readers refuse it",
                )
            )
        elif not math.isclose(mpu, METERS_PER_UNIT, rel_tol=1e-9):
            out.append(
                (
                    "NotMillimetres",
                    f"metersPerUnit is {mpu:g}; hairgraph layers are in millimetres "
                    f"({METERS_PER_UNIT})",
                )
            )
    if stage.HasAuthoredMetadata("upAxis"):
        up = stage.GetMetadata("upAxis")
        if up not in (UsdGeom.Tokens.y, UsdGeom.Tokens.z):
            out.append(("InvalidUpAxis", f"upAxis is {up!r}: it must be Y or Z; readers "
                                         "refuse it"))
        elif up != UP_AXIS:
            out.append(("NotYUp", f"upAxis is {up}; hairgraph layers are {UP_AXIS}-up"))
    return out


def _negative_count(value) -> int:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    return int((arr < 0).sum())


def _check_layer_widths(layer: Sdf.Layer) -> list[tuple[Sdf.Path, str, str]]:
    """(attribute path, error name, message) for every ``widths`` opinion with negative
    values (default or time samples), in any prim spec of ``layer`` (``over`` included)."""
    paths: list[Sdf.Path] = []
    layer.Traverse(Sdf.Path.absoluteRootPath, paths.append)
    out = []
    for path in paths:
        if not path.IsPropertyPath() or path.name != UsdGeom.Tokens.widths:
            continue
        spec = layer.GetAttributeAtPath(path)
        if spec is None:
            continue
        values = [spec.default] if spec.default is not None else []
        values += [layer.QueryTimeSample(path, t) for t in layer.ListTimeSamplesForPath(path)]
        bad = sum(_negative_count(v) for v in values if v is not None)
        if bad:
            out.append((path, "NegativeWidths",
                        f"{bad} widths values are negative; widths are diameters, >= 0 "
                        "(readers refuse it)"))
    return out


# --------------------------------------------------------------------------------------------
# registration


def _errors(site: _V.ValidationErrorSite, found):
    return [_V.ValidationError(name, _ERROR, [site], message) for name, message in found]


def _prim_task(check):
    @functools.wraps(check)
    def task(prim, _time_range=None):
        site = _V.ValidationErrorSite(prim.GetStage(), prim.GetPath())
        try:
            return _errors(site, check(prim))
        except Exception as exc:  # a crashing check must show up as a problem, not vanish
            return _errors(site, [("CheckFailed", f"check raised {exc!r}")])

    return task


def _stage_task(check):
    @functools.wraps(check)
    def task(stage, _time_range=None):
        site = _V.ValidationErrorSite(stage, stage.GetPseudoRoot().GetPath())
        try:
            return _errors(site, check(stage))
        except Exception as exc:
            return _errors(site, [("CheckFailed", f"check raised {exc!r}")])

    return task


def _layer_task(check):
    @functools.wraps(check)
    def task(layer):
        try:
            found = check(layer)
        except Exception as exc:
            found = [(Sdf.Path.absoluteRootPath, "CheckFailed", f"check raised {exc!r}")]
        return [
            _V.ValidationError(name, _ERROR, [_V.ValidationErrorSite(layer, path)], message)
            for path, name, message in found
        ]

    return task


_PRIM_CHECKS = {
    "hairgraph:CurveVertexCounts": (_check_counts, "curve vertex counts sum to the points, >= 2"),
    "hairgraph:CurveWidthsSize": (_check_widths, "widths size matches its interpolation"),
    "hairgraph:CurveFiniteValues": (_check_finite, "no NaN/inf in points or widths"),
    "hairgraph:CurveTypeAuthored": (_check_type, "BasisCurves type is authored"),
}
_STAGE_CHECKS = {
    "hairgraph:StageUnits": (_check_stage, "metersPerUnit 0.001 (mm) and upAxis Y"),
}
_LAYER_CHECKS = {
    "hairgraph:WidthsNonNegative": (_check_layer_widths, "no authored widths value is negative"),
}
#: Names of the validators hairgraph registers.
HAIRGRAPH_VALIDATORS = (*_PRIM_CHECKS, *_STAGE_CHECKS, *_LAYER_CHECKS)


def register_validators() -> None:
    """Register hairgraph's validators with the global registry (idempotent, thread-safe)."""
    registry = _V.ValidationRegistry()
    with _LOCK:
        for name, (check, doc) in _PRIM_CHECKS.items():
            if not registry.HasValidator(name):
                meta = _V.ValidatorMetadata(
                    name=name, doc=doc, keywords=["hairgraph"], schemaTypes=["UsdGeomBasisCurves"]
                )
                registry.RegisterPrimValidator(meta, _prim_task(check))
        for name, (check, doc) in _STAGE_CHECKS.items():
            if not registry.HasValidator(name):
                meta = _V.ValidatorMetadata(name=name, doc=doc, keywords=["hairgraph"])
                registry.RegisterStageValidator(meta, _stage_task(check))
        for name, (check, doc) in _LAYER_CHECKS.items():
            if not registry.HasValidator(name):
                meta = _V.ValidatorMetadata(name=name, doc=doc, keywords=["hairgraph"])
                registry.RegisterLayerValidator(meta, _layer_task(check))


# --------------------------------------------------------------------------------------------
# running


def _site_path(error: _V.ValidationError, layer: Sdf.Layer) -> str:
    """The prim or property an error is about; a spec in another layer than the validated
    one (a sublayer) is named with its file: ``/Hair/Strands.widths in /x/sub.usda``."""
    for site in error.GetSites():
        if site.IsProperty():
            return str(site.GetProperty().GetPath())
        if site.IsPrim():
            return str(site.GetPrim().GetPath())
        if site.IsValidSpecInLayer():
            spec = site.GetPropertySpec() or site.GetPrimSpec()
            where = site.GetLayer()
            suffix = "" if where == layer else f" in {where.realPath or where.identifier}"
            return f"{spec.path}{suffix}"
    return "/"


def _open_problem(name: str, path, exc: LayerError) -> Problem:
    """The one ``hairgraph:LayerOpen`` problem of an unreadable file, without repeating the
    file name; a parser position becomes ``line L, column C``."""
    message = str(exc)
    absolute = str(Path(path).expanduser().absolute())
    if message.startswith(absolute):
        message = message[len(absolute):]
    m = re.match(r":(\d+)(?::(\d+))?: (.*)$", message, flags=re.DOTALL)
    if m:
        column = f", column {m.group(2)}" if m.group(2) else ""
        message = f"line {m.group(1)}{column}: {m.group(3)}"
    return Problem(name, "/", "hairgraph:LayerOpen", message.lstrip(": "))


def validate_layer(path: str | os.PathLike) -> list[Problem]:
    """Validate one USD layer with every stock validator plus hairgraph's (see module doc).

    Returns one :class:`Problem` per error or warning (informational notes are dropped); an
    unreadable or missing file gives a single ``hairgraph:LayerOpen`` problem. Empty when the
    layer is sound.
    """
    name = str(path)
    try:
        layer = _open_layer(path)
        stage = open_stage(layer, Path(layer.realPath), strict=False)
    except LayerError as exc:
        return [_open_problem(name, path, exc)]
    register_validators()
    context = _V.ValidationContext(list(_V.ValidationRegistry().GetOrLoadAllValidators()))
    with Tf.DiagnosticTrap() as trap:  # stock validators also post Tf warnings: keep stderr clean
        errors = context.Validate(stage)
        trap.Clear()
    problems = []
    for error in errors:
        kind = error.GetType()
        if kind not in (_ERROR, _WARN):
            continue
        problems.append(
            Problem(
                layer=name,
                prim=_site_path(error, layer),
                check=error.GetIdentifier() or error.GetName(),
                message=error.GetMessage(),
                severity="error" if kind == _ERROR else "warning",
            )
        )
    problems.sort(key=lambda p: (p.prim, p.check, p.message))
    return problems

