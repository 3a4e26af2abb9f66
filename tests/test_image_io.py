"""Image I/O through OpenImageIO: round trips, EXIF orientation, alpha, sRGB, clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from hairgraph.image_io import (
    Image,
    ImageError,
    linear_to_srgb,
    read_exr_channels,
    read_image,
    read_mask,
    srgb_to_linear,
    to_luma,
    write_exr,
    write_png,
)


def oiio_write(path: Path, pixels: np.ndarray, fmt: str, **attrs) -> None:
    """Write (H, W, C) pixels with plain OIIO (for formats and attributes the module does not
    write itself)."""
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, fmt)
    for key, value in attrs.items():
        spec.attribute(key, value)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec), out.geterror()
    assert out.write_image(np.ascontiguousarray(pixels)), out.geterror()
    out.close()


def smooth_rgb(h: int = 48, w: int = 64) -> np.ndarray:
    """A smooth 8-bit RGB image (compresses well, survives JPEG)."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    rgb = np.stack([u / (w - 1), v / (h - 1), 0.5 + 0.4 * np.sin(u / 9.0)], axis=-1)
    return np.round(rgb * 255).astype(np.uint8)


def assert_one_line_naming(err: pytest.ExceptionInfo, path: Path) -> None:
    message = str(err.value)
    assert path.name in message
    assert "\n" not in message


# ----------------------------------------------------------------------------------------------
# Round trips
# ----------------------------------------------------------------------------------------------


def test_png_8bit_rgb_round_trip(tmp_path):
    rng = np.random.default_rng(0)
    a = rng.integers(0, 256, (20, 30, 3), dtype=np.uint8)
    write_png(tmp_path / "a.png", a)
    im = read_image(tmp_path / "a.png")
    assert isinstance(im, Image)
    assert im.pixels.shape == (20, 30, 3) and im.pixels.dtype == np.float32
    np.testing.assert_array_equal(np.round(im.pixels * 255).astype(np.uint8), a)
    assert im.channel_names == ("R", "G", "B")
    assert (im.colorspace, im.bit_depth, im.sample_format, im.alpha) == ("sRGB", 8, "uint8", None)
    assert im.path == str(tmp_path / "a.png")


def test_png_16bit_gray_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    g = rng.integers(0, 65536, (17, 23), dtype=np.uint16)
    write_png(tmp_path / "g.png", g)
    im = read_image(tmp_path / "g.png")
    assert im.pixels.shape == (17, 23, 1)
    np.testing.assert_array_equal(np.round(im.pixels[..., 0] * 65535).astype(np.uint16), g)
    assert (im.bit_depth, im.colorspace) == (16, "sRGB")


def test_png_float_and_bool_inputs(tmp_path):
    write_png(tmp_path / "f.png", np.array([[0.0, 0.5, 1.0, 2.0]], np.float32))
    np.testing.assert_allclose(read_image(tmp_path / "f.png").pixels[0, :, 0], [0, 128 / 255, 1, 1])
    write_png(tmp_path / "b.png", np.array([[True, False]]))
    np.testing.assert_array_equal(read_image(tmp_path / "b.png").pixels[0, :, 0], [1.0, 0.0])


def test_jpeg_round_trip(tmp_path):
    a = smooth_rgb()
    oiio_write(tmp_path / "a.jpg", a, "uint8", **{"Compression": "jpeg:95"})
    im = read_image(tmp_path / "a.jpg")
    assert im.pixels.shape == a.shape
    assert np.abs(im.pixels * 255 - a).mean() < 2.0
    assert (im.colorspace, im.bit_depth) == ("sRGB", 8)


@pytest.mark.parametrize("fmt, bits", [("uint8", 8), ("uint16", 16), ("float", 32)])
def test_tiff_round_trip(tmp_path, fmt, bits):
    rng = np.random.default_rng(2)
    if fmt == "float":
        a = rng.random((12, 14, 3), dtype=np.float32) * 4.0  # scene-linear values above 1
    else:
        a = rng.integers(0, np.iinfo(fmt).max + 1, (12, 14, 3)).astype(fmt)
    oiio_write(tmp_path / "a.tif", a, fmt)
    im = read_image(tmp_path / "a.tif")
    expected = a if fmt == "float" else a / np.iinfo(fmt).max
    np.testing.assert_allclose(im.pixels, expected, rtol=1e-6, atol=1e-7)
    assert im.bit_depth == bits
    assert im.colorspace == ("linear" if fmt == "float" else "sRGB")


def test_exr_float_named_channels_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    theta = rng.uniform(0, np.pi, (9, 11)).astype(np.float32)
    conf = rng.random((9, 11), dtype=np.float32)
    write_exr(tmp_path / "map.exr", {"theta": theta, "confidence": conf})
    got = read_exr_channels(tmp_path / "map.exr")
    assert set(got) == {"theta", "confidence"}
    np.testing.assert_array_equal(got["theta"], theta)
    np.testing.assert_array_equal(got["confidence"], conf)
    im = read_image(tmp_path / "map.exr")
    assert (im.colorspace, im.bit_depth, im.sample_format) == ("linear", 32, "float")


def test_exr_half_round_trip(tmp_path):
    rng = np.random.default_rng(4)
    a = rng.uniform(-2, 10, (8, 6)).astype(np.float32)
    write_exr(tmp_path / "h.exr", {"Y": a, "depth": 2 * a}, pixel_type="half")
    got = read_exr_channels(tmp_path / "h.exr")
    np.testing.assert_allclose(got["Y"], a, rtol=1e-3, atol=1e-3)
    np.testing.assert_allclose(got["depth"], 2 * a, rtol=1e-3, atol=1e-3)
    im = read_image(tmp_path / "h.exr")
    assert (im.sample_format, im.bit_depth, im.colorspace) == ("half", 16, "linear")


def test_writers_leave_no_temporary_files(tmp_path):
    write_png(tmp_path / "a.png", np.zeros((4, 4), np.uint8))
    write_exr(tmp_path / "b.exr", {"theta": np.zeros((4, 4), np.float32)})
    with pytest.raises(ValueError, match="NaN"):
        write_exr(tmp_path / "c.exr", {"theta": np.full((4, 4), np.nan, np.float32)})
    with pytest.raises(ValueError, match="shape"):
        write_exr(tmp_path / "d.exr", {"a": np.zeros((4, 4)), "b": np.zeros((4, 5))})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png", "b.exr"]


def test_write_to_unknown_format_is_an_image_error(tmp_path):
    with pytest.raises(ImageError) as err:
        write_exr(tmp_path / "x.notaformat", {"a": np.zeros((2, 2), np.float32)})
    assert_one_line_naming(err, tmp_path / "x.notaformat")
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------------------------
# EXIF orientation
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_matches_oiio_reorient(tmp_path, orientation):
    stored = np.arange(5 * 7 * 3, dtype=np.uint8).reshape(5, 7, 3)
    path = tmp_path / f"o{orientation}.tif"
    oiio_write(path, stored, "uint8", Orientation=orientation)
    im = read_image(path)
    upright = oiio.ImageBufAlgo.reorient(oiio.ImageBuf(str(path)))
    np.testing.assert_allclose(im.pixels, upright.get_pixels(oiio.FLOAT), atol=1e-7)


def upright_pattern() -> np.ndarray:
    """(40, 64, 3) uint8: tall-narrow bright block at the top-left, so the pose is unambiguous."""
    a = np.full((40, 64, 3), 30, np.uint8)
    a[:16, :8] = 230
    return a


@pytest.mark.parametrize("ext", ["jpg", "tif"])
@pytest.mark.parametrize(
    "orientation, to_stored",
    [
        (3, lambda a: a[::-1, ::-1]),  # camera upside down
        (6, lambda a: np.rot90(a, 1)),  # stored 90° CCW; display rotates it 90° CW
        (8, lambda a: np.rot90(a, -1)),  # stored 90° CW; display rotates it 90° CCW
    ],
)
def test_exif_orientation_gives_upright_pixels(tmp_path, ext, orientation, to_stored):
    upright = upright_pattern()
    path = tmp_path / f"photo.{ext}"
    oiio_write(path, np.ascontiguousarray(to_stored(upright)), "uint8", Orientation=orientation)
    im = read_image(path)
    assert im.pixels.shape == upright.shape
    assert np.abs(im.pixels * 255 - upright).mean() < 3.0
    assert im.pixels[4, 3].mean() > 0.8 and im.pixels[30, 50].mean() < 0.2


# ----------------------------------------------------------------------------------------------
# Alpha, colour
# ----------------------------------------------------------------------------------------------


def test_alpha_detected_and_straight(tmp_path):
    rng = np.random.default_rng(5)
    rgba = rng.integers(0, 256, (6, 9, 4), dtype=np.uint8)
    write_png(tmp_path / "rgba.png", rgba)
    im = read_image(tmp_path / "rgba.png")
    assert im.alpha == 3 and im.channel_names == ("R", "G", "B", "A")
    np.testing.assert_array_equal(np.round(im.pixels * 255).astype(np.uint8), rgba)
    ya = rng.integers(0, 256, (6, 9, 2), dtype=np.uint8)
    write_png(tmp_path / "ya.png", ya)
    assert read_image(tmp_path / "ya.png").alpha == 1
    write_png(tmp_path / "rgb.png", rgba[..., :3])
    assert read_image(tmp_path / "rgb.png").alpha is None


def test_srgb_transfer_functions_exact():
    x = np.array([0.0, 0.02, 0.04045, 0.5, 1.0])
    expected = np.array([0.0, 0.02 / 12.92, 0.04045 / 12.92, ((0.555) / 1.055) ** 2.4, 1.0])
    np.testing.assert_allclose(srgb_to_linear(x), expected, rtol=1e-12, atol=1e-15)
    assert srgb_to_linear(0.5) == pytest.approx(0.21404114, abs=1e-8)
    assert linear_to_srgb(0.18) == pytest.approx(0.46135612, abs=1e-7)
    assert linear_to_srgb(0.001) == pytest.approx(0.01292, abs=1e-12)
    assert linear_to_srgb(1.0) == pytest.approx(1.0, abs=1e-12)
    y = np.linspace(-0.1, 1.5, 1001)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(y)), y, atol=1e-12)
    assert srgb_to_linear(np.float32(0.5)).dtype == np.float32
    # The two pieces meet (continuity at the breakpoints).
    assert linear_to_srgb(0.0031308) == pytest.approx(1.055 * 0.0031308 ** (1 / 2.4) - 0.055, 1e-4)


def test_to_luma(tmp_path):
    rgb = np.zeros((2, 3, 3), np.uint8)
    rgb[0, 0] = (255, 0, 0)
    rgb[0, 1] = (0, 255, 0)
    rgb[0, 2] = (0, 0, 255)
    rgb[1] = 128
    write_png(tmp_path / "rgb.png", rgb)
    im = read_image(tmp_path / "rgb.png")
    y = to_luma(im)
    assert y.shape == (2, 3) and y.dtype == np.float32
    np.testing.assert_allclose(y[0], [0.2126, 0.7152, 0.0722], atol=1e-6)
    np.testing.assert_allclose(y[1], 128 / 255, atol=1e-6)
    np.testing.assert_allclose(to_luma(im, linear=True)[1], srgb_to_linear(128 / 255), atol=1e-6)
    write_exr(tmp_path / "lin.exr", {"Y": np.full((2, 2), 0.18, np.float32)})
    lin = read_image(tmp_path / "lin.exr")
    np.testing.assert_allclose(to_luma(lin, linear=True), 0.18, atol=1e-7)
    np.testing.assert_allclose(to_luma(lin), linear_to_srgb(0.18), atol=1e-6)


# ----------------------------------------------------------------------------------------------
# Errors
# ----------------------------------------------------------------------------------------------


def truncated_copy(src: Path, dst: Path, fraction: float) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * fraction)])
    return dst


@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.9])
def test_truncated_png_is_an_error(tmp_path, fraction):
    rng = np.random.default_rng(6)
    write_png(tmp_path / "full.png", rng.integers(0, 256, (64, 64, 3), dtype=np.uint8))
    bad = truncated_copy(tmp_path / "full.png", tmp_path / "cut.png", fraction)
    with pytest.raises(ImageError) as err:
        read_image(bad)
    assert_one_line_naming(err, bad)


@pytest.mark.parametrize("fraction", [0.3, 0.6, 0.95])
def test_truncated_jpeg_is_an_error(tmp_path, fraction):
    rng = np.random.default_rng(7)
    oiio_write(tmp_path / "full.jpg", rng.integers(0, 256, (64, 64, 3), dtype=np.uint8), "uint8")
    bad = truncated_copy(tmp_path / "full.jpg", tmp_path / "cut.jpg", fraction)
    with pytest.raises(ImageError) as err:
        read_image(bad)
    assert_one_line_naming(err, bad)


@pytest.mark.parametrize("name", ["noise.png", "noise.jpg", "noise.exr", "noise.tif"])
def test_random_bytes_are_an_error(tmp_path, name):
    path = tmp_path / name
    path.write_bytes(np.random.default_rng(8).bytes(4096))
    with pytest.raises(ImageError) as err:
        read_image(path)
    assert_one_line_naming(err, path)


def test_empty_and_missing_files(tmp_path):
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(ImageError, match="empty") as err:
        read_image(empty)
    assert_one_line_naming(err, empty)
    missing = tmp_path / "missing.png"
    with pytest.raises(ImageError, match="not found") as err:
        read_image(missing)
    assert_one_line_naming(err, missing)
    with pytest.raises(ImageError, match="not found"):
        read_mask(missing)
    assert issubclass(ImageError, ValueError)


def test_size_limit(tmp_path):
    write_png(tmp_path / "big.png", np.zeros((100, 120), np.uint8))
    with pytest.raises(ImageError, match="12000 pixels") as err:
        read_image(tmp_path / "big.png", max_pixels=10_000)
    assert_one_line_naming(err, tmp_path / "big.png")
    assert read_image(tmp_path / "big.png", max_pixels=12_000).pixels.shape == (100, 120, 1)


# ----------------------------------------------------------------------------------------------
# Masks
# ----------------------------------------------------------------------------------------------


def test_read_mask_from_gray_and_alpha(tmp_path):
    gray = np.zeros((10, 12), np.uint8)
    gray[2:6, 3:9] = 200
    gray[7, 7] = 100  # below 0.5: outside
    write_png(tmp_path / "m.png", gray)
    m = read_mask(tmp_path / "m.png", expected_size=(12, 10))
    assert m.dtype == bool and m.shape == (10, 12)
    np.testing.assert_array_equal(m, gray > 127)
    rgba = np.full((10, 12, 4), 255, np.uint8)
    rgba[..., 3] = 0
    rgba[1:4, 1:4, 3] = 255
    write_png(tmp_path / "a.png", rgba)
    np.testing.assert_array_equal(read_mask(tmp_path / "a.png"), rgba[..., 3] > 127)


def test_mask_size_mismatch_names_file_and_sizes(tmp_path):
    write_png(tmp_path / "mask.png", np.zeros((10, 12), np.uint8))
    with pytest.raises(ImageError) as err:
        read_mask(tmp_path / "mask.png", expected_size=(640, 480))
    assert_one_line_naming(err, tmp_path / "mask.png")
    assert "12x10" in str(err.value) and "640x480" in str(err.value)
