"""Operating-system failures on the user's paths are bad input (exit 2, naming the path), and
a 16-bit photo keeps its precision through the cache."""

from __future__ import annotations

import errno

import numpy as np

from hairgraph import cli
from hairgraph.image_io import read_image, write_png

from helpers import write

PHOTO_GRAPH = """
    hairgraph: 1
    nodes:
      photo: {type: Photo, params: {path: photo16.png}}
"""


def test_a_16_bit_photo_keeps_every_level(tmp_path, capsys):
    levels = np.arange(256 * 256, dtype=np.uint16).reshape(256, 256)  # all 65,536 levels
    write_png(tmp_path / "photo16.png", np.stack([levels, levels[::-1], levels.T], axis=-1))
    graph = write(tmp_path / "g.yaml", PHOTO_GRAPH)
    assert cli.main(["run", "--progress", "none", str(graph), "-o", str(tmp_path / "out")]) == 0
    cached = read_image(tmp_path / "out" / "photo.image.exr")
    got = np.rint(cached.pixels[..., 0] * 65535).astype(np.int64)
    np.testing.assert_array_equal(got, levels)
    assert cached.bit_depth == 16 and cached.path == str(tmp_path / "photo16.png")


def test_a_cache_path_that_is_a_file_is_bad_input(tmp_path, capsys):
    graph = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: {count: 5, points: 4}}
    """)
    (tmp_path / "cachefile").write_text("not a folder")
    code = cli.main(["run", "--progress", "none", str(graph), "-o", str(tmp_path / "out"),
                     "--cache", str(tmp_path / "cachefile")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cachefile" in err[0], err


def test_a_full_disk_is_bad_input_naming_the_path(tmp_path, capsys, monkeypatch):
    graph = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: {count: 5, points: 4}}
    """)

    def full(path, text):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))

    monkeypatch.setattr("hairgraph.cook.atomic_write_text", full)
    code = cli.main(["run", "--progress", "none", str(graph), "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert "No space left on device" in err[0] and "cook.json" in err[0]


def test_a_path_with_a_nul_byte_is_refused(tmp_path, capsys):
    graph = write(tmp_path / "g.yaml", PHOTO_GRAPH)
    try:
        code = cli.main(["run", str(graph), "-o", "out\0put"])
    except SystemExit as stop:
        code = stop.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "NUL" in err[0]
