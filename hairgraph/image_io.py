"""Image files through OpenImageIO: photos, masks and float maps (DESIGN.md §5).

Readers return upright pixels (the EXIF ``Orientation`` is applied), float32 in [0, 1] for
integer formats, and raise :class:`ImageError` with one line naming the file and the problem
for a missing, empty, corrupt, truncated or oversized file. Writers are atomic (temporary
name with the same extension, then rename). EXR is for float data with named channels
(the orientation map: ``theta`` in radians [0, π), ``confidence`` in [0, 1]); PNG for masks
and visualisations.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from hairgraph.atomic import atomic_path

from .errors import DataError

DEFAULT_MAX_PIXELS = 64_000_000

# Rec. 709 / sRGB luma weights.
_LUMA = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


#: EXR header attribute holding the original file of a cached image (see write_exr).
SOURCE_ATTRIBUTE = "hairgraph:source"


class ImageError(DataError):
    """An image file is missing, unreadable, corrupt, truncated, too large or of the wrong size."""


@dataclass(frozen=True)
class Image:
    """A decoded image.

    Attributes
    ----------
    pixels : (H, W, C) float32; integer formats are scaled to [0, 1], float formats kept as-is.
    channel_names : C names as stored in the file (e.g. ``("R", "G", "B", "A")``).
    colorspace : "sRGB" (gamma-encoded) or "linear".
    alpha : index of the alpha channel, or None.
    path : the file it was read from.
    bit_depth : bits per sample in the file (8, 16 for uint16 and half, 32 for float, ...).
    sample_format : OIIO base type of the file, e.g. "uint8", "uint16", "half", "float".
    """

    pixels: np.ndarray
    channel_names: tuple[str, ...]
    colorspace: str
    alpha: int | None
    path: str
    bit_depth: int
    sample_format: str

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[2])


# ----------------------------------------------------------------------------------------------
# Colour helpers
# ----------------------------------------------------------------------------------------------


def _float_array(x) -> np.ndarray:
    a = np.asarray(x)
    return a.astype(np.result_type(a.dtype, np.float32), copy=False)


def srgb_to_linear(x):
    """Exact piecewise sRGB decoding (IEC 61966-2-1). Float32 in → float32 out, else float64.

    x ≤ 0.04045 → x / 12.92, otherwise ((x + 0.055) / 1.055)^2.4. Values outside [0, 1]
    follow the same formulas (negative values use the linear segment).
    """
    a = _float_array(x)
    lo = a / 12.92
    hi = ((np.maximum(a, 0.04045) + 0.055) / 1.055) ** 2.4
    return np.where(a <= 0.04045, lo, hi).astype(a.dtype, copy=False)


def linear_to_srgb(x):
    """Exact piecewise sRGB encoding, the inverse of :func:`srgb_to_linear`.

    x ≤ 0.0031308 → 12.92 x, otherwise 1.055 x^(1/2.4) − 0.055.
    """
    a = _float_array(x)
    lo = a * 12.92
    hi = 1.055 * np.maximum(a, 0.0031308) ** (1.0 / 2.4) - 0.055
    return np.where(a <= 0.0031308, lo, hi).astype(a.dtype, copy=False)


def _colour_channels(image: Image) -> list[int]:
    """Indices of the colour channels: the first three non-alpha channels, or the first one."""
    idx = [i for i in range(image.channels) if i != image.alpha]
    if not idx:
        raise ImageError(f"{image.path}: image has no colour channel")
    return idx[:3] if len(idx) >= 3 else idx[:1]


def to_luma(image: Image, linear: bool = False) -> np.ndarray:
    """Grayscale version of an image, (H, W) float32.

    linear=False: Rec. 709 luma Y' = 0.2126 R' + 0.7152 G' + 0.0722 B' of the sRGB-encoded
    values (linear images are encoded first), i.e. a perceptual gray in [0, 1] suitable for
    the orientation filters. linear=True: relative luminance Y of the linear values (sRGB
    images are decoded first). A one-channel image gives its single (converted) channel.
    Alpha is ignored.
    """
    idx = _colour_channels(image)
    px = image.pixels[..., idx]
    if linear and image.colorspace == "sRGB":
        px = srgb_to_linear(px)
    elif not linear and image.colorspace == "linear":
        px = linear_to_srgb(px)
    if len(idx) == 1:
        return np.ascontiguousarray(px[..., 0], dtype=np.float32)
    return np.ascontiguousarray(px @ _LUMA, dtype=np.float32)


# ----------------------------------------------------------------------------------------------
# Reading
# ----------------------------------------------------------------------------------------------


def _one_line(message: str) -> str:
    parts = [p.strip() for p in str(message).splitlines() if p.strip()]
    return "; ".join(dict.fromkeys(parts)) or "unknown OpenImageIO error"


def _check_file(path: Path) -> None:
    if not path.exists():
        raise ImageError(f"{path}: file not found")
    if not path.is_file():
        raise ImageError(f"{path}: not a regular file")
    if path.stat().st_size == 0:
        raise ImageError(f"{path}: file is empty")


def _colorspace(spec: oiio.ImageSpec, is_float: bool) -> str:
    """Map OIIO's ``oiio:ColorSpace`` to "sRGB" or "linear" (integer → sRGB, float → linear)."""
    name = str(spec.getattribute("oiio:ColorSpace") or "").strip().lower()
    if name:
        if "lin" in name or "aces" in name or name in ("raw", "scene_linear"):
            return "linear"
        if "srgb" in name or "709" in name or "gamma" in name or name.startswith("g2"):
            return "sRGB"
    return "linear" if is_float else "sRGB"


_BITS = {
    "uint8": 8,
    "int8": 8,
    "uint16": 16,
    "int16": 16,
    "half": 16,
    "uint32": 32,
    "int32": 32,
    "float": 32,
    "double": 64,
}


def _sample_format(spec: oiio.ImageSpec) -> tuple[str, int, bool]:
    """(base type name, bits per sample, is_float) of the file's pixel data."""
    name = str(spec.format).lower()
    bits = spec.get_int_attribute("oiio:BitsPerSample", 0) or _BITS.get(name, 0)
    return name, int(bits), name in ("half", "float", "double")


def _upright(px: np.ndarray, orientation: int) -> np.ndarray:
    """Undo an EXIF orientation (1–8) so that row 0 is the visual top, column 0 the left."""
    ops = {
        1: lambda a: a,
        2: lambda a: a[:, ::-1],
        3: lambda a: a[::-1, ::-1],
        4: lambda a: a[::-1],
        5: lambda a: a.swapaxes(0, 1),
        6: lambda a: np.rot90(a, -1),
        7: lambda a: a.swapaxes(0, 1)[::-1, ::-1],
        8: lambda a: np.rot90(a, 1),
    }
    return np.ascontiguousarray(ops.get(orientation, ops[1])(px))


def read_image(path: str | os.PathLike, max_pixels: int = DEFAULT_MAX_PIXELS) -> Image:
    """Read the first subimage of any file OpenImageIO can read, upright, as float32.

    Parameters
    ----------
    path : image file (PNG, JPEG, TIFF, EXR, ...).
    max_pixels : refuse images with more than this many pixels (width × height).

    Raises
    ------
    ImageError
        One line naming the file: missing, empty, not an image, corrupt or truncated pixel
        data (OIIO read errors are never ignored), deep data, too many pixels, NaN/inf values.
    """
    path = Path(path)
    _check_file(path)
    with _codec_stderr() as codec_said:
        try:
            return _read_image(path, max_pixels)
        except ImageError as exc:
            said = _one_line(codec_said()) if codec_said().strip() else ""
            if said and said not in exc.message:
                exc.message = f"{exc.message} ({said})"
            raise


@contextlib.contextmanager
def _codec_stderr():
    """Hold what image codecs (libpng, libjpeg) print on the process's stderr, so a corrupt
    file gives hairgraph's one-line error and not theirs; yields a function returning it."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as held:
        os.dup2(held.fileno(), 2)
        try:
            yield lambda: (held.seek(0), held.read().decode(errors="replace"))[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _read_image(path: Path, max_pixels: int) -> Image:
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # return stored (straight) alpha values
    inp = oiio.ImageInput.open(str(path), config)
    if inp is None:
        raise ImageError(f"{path}: cannot open image: {_one_line(oiio.geterror())}")
    try:
        spec = inp.spec()
        w, h, nc = spec.width, spec.height, spec.nchannels
        if w <= 0 or h <= 0 or nc <= 0:
            raise ImageError(f"{path}: invalid image dimensions {w}x{h}x{nc}")
        if spec.deep:
            raise ImageError(f"{path}: deep images are not supported")
        if w * h > max_pixels:
            raise ImageError(
                f"{path}: image is {w}x{h} = {w * h} pixels, over the limit of {max_pixels}"
            )
        px = inp.read_image(0, 0, 0, nc, "float")
        err = inp.geterror()
        if px is None or err:
            raise ImageError(f"{path}: cannot read pixels: {_one_line(err or oiio.geterror())}")
        fmt, bits, is_float = _sample_format(spec)
        names = tuple(str(n) for n in spec.channelnames)
        alpha = spec.alpha_channel if 0 <= spec.alpha_channel < nc else None
        colorspace = _colorspace(spec, is_float)
        orientation = spec.get_int_attribute("Orientation", 1)
        source = _stored_source(spec)
    finally:
        inp.close()
    px = np.asarray(px, dtype=np.float32).reshape(h, w, nc)
    if not np.isfinite(px).all():
        raise ImageError(f"{path}: pixel data contains NaN or infinite values")
    return Image(
        pixels=_upright(px, orientation),
        channel_names=names,
        colorspace=colorspace,
        alpha=alpha,
        path=source.get("path", str(path)),
        bit_depth=int(source.get("bit_depth", bits)),
        sample_format=str(source.get("sample_format", fmt)),
    )


def _stored_source(spec) -> dict:
    """The original file's description stored by :func:`write_exr` (``source``), or {}."""
    text = spec.get_string_attribute(SOURCE_ATTRIBUTE, "")
    try:
        doc = json.loads(text) if text else {}
    except ValueError:
        return {}
    return doc if isinstance(doc, dict) else {}


def read_exr_channels(
    path: str | os.PathLike, max_pixels: int = DEFAULT_MAX_PIXELS
) -> dict[str, np.ndarray]:
    """Read every channel of a (float) image by name: {name: (H, W) float32}.

    Works for any OIIO format; meant for EXR maps written by :func:`write_exr`. Note that
    EXR stores channels sorted by name, so use the names, not the order.
    """
    image = read_image(path, max_pixels=max_pixels)
    if len(set(image.channel_names)) != image.channels:
        raise ImageError(f"{image.path}: duplicate channel names {image.channel_names}")
    return {
        name: np.ascontiguousarray(image.pixels[..., i])
        for i, name in enumerate(image.channel_names)
    }


def read_mask(
    path: str | os.PathLike,
    expected_size: tuple[int, int] | None = None,
    max_pixels: int = DEFAULT_MAX_PIXELS,
) -> np.ndarray:
    """Read a binary mask from any OIIO format, (H, W) bool.

    The mask is the alpha channel when the file has a non-constant alpha, otherwise the first
    channel; a pixel is inside when its value (scaled to [0, 1]) is > 0.5.

    Parameters
    ----------
    expected_size : (W, H) in pixels the mask must have (e.g. the photo's size), or None.
    """
    image = read_image(path, max_pixels=max_pixels)
    if expected_size is not None:
        ew, eh = (int(v) for v in expected_size)
        if (image.width, image.height) != (ew, eh):
            raise ImageError(
                f"{image.path}: mask is {image.width}x{image.height} px "
                f"but the expected size is {ew}x{eh} px"
            )
    channel = 0
    if image.alpha is not None:
        a = image.pixels[..., image.alpha]
        if a.max() != a.min():
            channel = image.alpha
    return image.pixels[..., channel] > 0.5


# ----------------------------------------------------------------------------------------------
# Writing
# ----------------------------------------------------------------------------------------------


def _write(path: Path, pixels: np.ndarray, fmt: str, names: tuple[str, ...], attrs: dict) -> None:
    """Atomically write (H, W, C) ``pixels`` with OIIO, file format chosen by the extension."""
    h, w, nc = pixels.shape
    spec = oiio.ImageSpec(w, h, nc, fmt)
    spec.channelnames = names
    spec.alpha_channel = names.index("A") if "A" in names else -1
    for key, value in attrs.items():
        spec.attribute(key, value)
    with atomic_path(path) as tmp:
        out = oiio.ImageOutput.create(str(tmp))
        if out is None:
            raise ImageError(f"{path}: cannot create image writer: {_one_line(oiio.geterror())}")
        try:
            if not out.open(str(tmp), spec):
                raise ImageError(f"{path}: cannot open for writing: {_one_line(out.geterror())}")
            # A 2D array would be misread by OIIO's Python binding: always pass (H, W, C).
            if not out.write_image(np.ascontiguousarray(pixels)):
                raise ImageError(f"{path}: cannot write pixels: {_one_line(out.geterror())}")
        finally:
            out.close()


def write_exr(
    path: str | os.PathLike,
    channels: dict[str, np.ndarray],
    pixel_type: str = "float",
    colorspace: str | None = None,
    source: dict | None = None,
) -> None:
    """Atomically write named (H, W) float channels to an OpenEXR file (zip compression).

    Parameters
    ----------
    channels : {name: (H, W) float array}, all the same shape, finite values.
    pixel_type : "float" (32-bit) or "half" (16-bit).
    colorspace : recorded as ``oiio:ColorSpace`` (e.g. "sRGB" for photo pixels kept encoded),
        so :func:`read_image` reports it back; None leaves EXR's default (linear).
    source : the original file's ``path``, ``bit_depth`` and ``sample_format``, stored in the
        header so that :func:`read_image` of this file reports the user's file (errors name
        it) and its true depth, not the cached copy's.
    """
    path = Path(path)
    if not channels:
        raise ValueError(f"{path}: write_exr needs at least one channel")
    if pixel_type not in ("float", "half"):
        raise ValueError(f"{path}: pixel_type must be 'float' or 'half', got {pixel_type!r}")
    arrays = [np.asarray(a, dtype=np.float32) for a in channels.values()]
    shape = arrays[0].shape
    for name, a in zip(channels, arrays, strict=True):
        if a.ndim != 2 or a.shape != shape:
            raise ValueError(f"{path}: channel {name!r} has shape {a.shape}, expected 2D {shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"{path}: channel {name!r} contains NaN or infinite values")
    names = tuple(str(n) for n in channels)
    attrs = {"compression": "zip"}
    if colorspace is not None:
        attrs["oiio:ColorSpace"] = colorspace
    if source is not None:
        attrs[SOURCE_ATTRIBUTE] = json.dumps(source)
    _write(path, np.stack(arrays, axis=-1), pixel_type, names, attrs)


def write_png(path: str | os.PathLike, array: np.ndarray) -> None:
    """Atomically write a PNG: (H, W) gray, (H, W, 3) RGB or (H, W, 4) RGBA.

    uint8 and uint16 arrays are written as 8- and 16-bit; bool as 0/255; float arrays are taken
    as [0, 1], clipped and rounded to 8 bits. Alpha is written as given (not premultiplied).
    """
    path = Path(path)
    a = np.asarray(array)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"{path}: write_png needs (H, W), (H, W, 3) or (H, W, 4), got {a.shape}")
    if a.dtype == np.bool_:
        a = a.astype(np.uint8) * 255
    elif np.issubdtype(a.dtype, np.floating):
        if not np.isfinite(a).all():
            raise ValueError(f"{path}: image contains NaN or infinite values")
        a = np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)
    elif a.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"{path}: write_png supports uint8, uint16, bool or float, got {a.dtype}")
    fmt = "uint16" if a.dtype == np.uint16 else "uint8"
    names = {1: ("Y",), 2: ("Y", "A"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}[a.shape[2]]
    attrs = {"oiio:UnassociatedAlpha": 1} if a.shape[2] in (2, 4) else {}
    _write(path, a, fmt, names, attrs)


def to_display_rgb(image: Image) -> np.ndarray:
    """(H, W, 3) uint8 sRGB-encoded colour of ``image`` for overlays and previews.

    Alpha is dropped, a single-channel image is repeated to gray RGB, linear data is encoded.
    """
    colour = _colour_channels(image)
    px = image.pixels[..., colour[:3]] if len(colour) >= 3 else np.repeat(
        image.pixels[..., colour[:1]], 3, axis=2)
    px = np.clip(px, 0.0, 1.0)
    if image.colorspace == "linear":
        px = linear_to_srgb(px)
    return np.round(px * 255.0).astype(np.uint8)
