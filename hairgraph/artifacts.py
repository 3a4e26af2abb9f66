"""Artifact types: how each kind of node output is written to and read from disk.

An artifact type has a ``name`` (the port type in node declarations), a file ``suffix`` and
``write``/``read`` functions. Types whose files are USD layers are ``composable``: a node's
``override:`` layer is composed over them when downstream nodes read them.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .atomic import atomic_write_text


@dataclass(frozen=True)
class ArtifactType:
    """How one kind of output lives on disk.

    ``write(value, path, provenance)`` writes ``value`` to ``path`` (a file with ``suffix``,
    or a folder when ``suffix`` is ""); ``read(path, overrides)`` loads it, composing the
    override layers (strongest first) when ``composable``. ``export(path, dest)`` places a
    cached artifact in a run's output folder (a copy by default).
    """

    name: str
    suffix: str
    write: Callable[[Any, Path, dict], None]
    read: Callable[[Path, list[Path]], Any]
    composable: bool = False
    doc: str = ""
    export: Callable[[Path, Path], None] | None = None


_TYPES: dict[str, ArtifactType] = {}


def register_artifact(kind: ArtifactType) -> None:
    """Add an artifact type (node plug-ins may add their own)."""
    _TYPES[kind.name] = kind


def artifact_type(name: str) -> ArtifactType:
    try:
        return _TYPES[name]
    except KeyError:
        raise KeyError(f"unknown artifact type {name!r} (known: {', '.join(_TYPES)})") from None


def artifact_types() -> dict[str, ArtifactType]:
    return dict(_TYPES)


def copy_export(src: Path, dest: Path) -> None:
    """Copy a file or folder into the output folder through a temporary name."""
    from .atomic import atomic_path

    if src.is_dir():
        tmp = dest.with_name(f".tmp-{dest.name}")
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.copytree(src, tmp)
        shutil.rmtree(dest, ignore_errors=True)
        tmp.rename(dest)
        return
    with atomic_path(dest) as tmp:
        shutil.copyfile(src, tmp)


# Built-in types ---------------------------------------------------------------------------
def _write_strands(value, path: Path, provenance: dict) -> None:
    from .usd_io import write_strands

    write_strands(value, path, provenance=provenance)


def _read_strands(path: Path, overrides: list[Path]):
    from .usd_io import read_strands

    return read_strands(path, overrides=overrides)


def _write_json(value, path: Path, provenance: dict) -> None:
    atomic_write_text(path, json.dumps({"value": value, "hairgraph": provenance}, indent=1))


def _read_json(path: Path, overrides: list[Path]):
    return json.loads(path.read_text())["value"]


def _write_camera(value, path: Path, provenance: dict) -> None:
    from .usd_io import write_camera

    description = value.to_dict()
    write_camera(path, value.usd_camera_params(), description, provenance)
    atomic_write_text(path.with_suffix(".json"), json.dumps(description, indent=1))


def _read_camera(path: Path, overrides: list[Path]):
    from .hair.camera import camera_from_dict
    from .usd_io import read_camera_json

    return camera_from_dict(read_camera_json(path), source=str(path))


def _write_strokes(value, path: Path, provenance: dict) -> None:
    width, height = value["image_size"]
    doc = {"image": {"width": int(width), "height": int(height)},
           "strokes": [{"points": [[round(float(u), 3), round(float(v), 3)] for u, v in s]}
                       for s in value["strokes"]],
           "hairgraph": provenance}
    atomic_write_text(path, json.dumps(doc, indent=1))


def _read_strokes(path: Path, overrides: list[Path]):
    import numpy as np

    doc = json.loads(path.read_text())
    return {"image_size": (doc["image"]["width"], doc["image"]["height"]),
            "strokes": [np.asarray(s["points"], dtype=np.float32) for s in doc["strokes"]]}


def _write_image(value, path: Path, provenance: dict) -> None:
    from .image_io import write_exr

    channels = {name: value.pixels[..., i] for i, name in enumerate(value.channel_names)}
    write_exr(path, channels, pixel_type="half" if value.bit_depth <= 16 else "float",
              colorspace=value.colorspace)


def _read_image(path: Path, overrides: list[Path]):
    from .image_io import read_image

    return read_image(path)


def _write_mask(value, path: Path, provenance: dict) -> None:
    from .image_io import write_png

    write_png(path, value)


def _read_mask(path: Path, overrides: list[Path]):
    from .image_io import read_mask

    return read_mask(path)


def _write_orientation(value, path: Path, provenance: dict) -> None:
    from .image_io import write_exr

    write_exr(path, {"theta": value.theta, "confidence": value.confidence,
                     "mask": value.mask.astype("float32")})


def _read_orientation(path: Path, overrides: list[Path]):
    from .hair.orientation2d import OrientationMap
    from .image_io import read_exr_channels

    ch = read_exr_channels(path)
    return OrientationMap(theta=ch["theta"], confidence=ch["confidence"], mask=ch["mask"] > 0.5)


def _write_folder(value, path: Path, provenance: dict) -> None:
    """Folder artifacts are built in place by their node; elsewhere they are copied."""
    src = Path(value.folder if hasattr(value, "folder") else value.path)
    if src.resolve() != path.resolve():
        shutil.copytree(src, path)
    atomic_write_text(path / "provenance.json", json.dumps(provenance, indent=1, default=str))


def _read_examples(path: Path, overrides: list[Path]):
    from .examples import ExampleSet

    return ExampleSet.open(path)


def _read_database(path: Path, overrides: list[Path]):
    from .database import Database

    return Database(path)


register_artifact(ArtifactType(
    "Examples", "", _write_folder, _read_examples,
    doc="a set of example hairstyles: a folder of strand layers and examples.json"))
register_artifact(ArtifactType(
    "Database", "", _write_folder, _read_database,
    doc="a hairstyle database folder (database.json manifest, head, roots, examples, fields)"))
register_artifact(ArtifactType(
    "Image", ".exr", _write_image, _read_image,
    doc="a photo: OpenEXR with its channels and colour space kept (half or float)"))
register_artifact(ArtifactType(
    "Mask", ".png", _write_mask, _read_mask, doc="a binary image mask (PNG, 0/255)"))
register_artifact(ArtifactType(
    "OrientationMap", ".exr", _write_orientation, _read_orientation,
    doc="2D orientation map: EXR channels theta (rad, [0, pi) from +u toward +v), "
        "confidence ([0, 1]) and mask"))
register_artifact(ArtifactType(
    "Camera", ".usda", _write_camera, _read_camera,
    doc="the photo's camera: USD layer with /Camera, plus <name>.json (K, R, t, image size)"))
register_artifact(ArtifactType(
    "Strokes", ".json", _write_strokes, _read_strokes,
    doc="user strokes root to tip in pixels: {image: {width, height}, strokes: [{points}]}"))
register_artifact(ArtifactType(
    "Strands", ".usdc", _write_strands, _read_strands, composable=True,
    doc="hair strands as a USD BasisCurves layer (DESIGN §6)"))
register_artifact(ArtifactType(
    "Json", ".json", _write_json, _read_json,
    doc="a small JSON value (reports, statistics)"))
