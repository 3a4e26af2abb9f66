"""Hostile hair files: declared counts the file cannot hold (F4), `convert --scale` on every
format (F5), and empty files; each a one-line HairFileError naming the file and the field, with
bounded memory: the declared size is checked against the file before anything that size is
allocated (the wall times: benchmarks/hostile_inputs.py). Real samples are read from
../shared/data (never copied)."""

import tracemalloc

import numpy as np
import pytest
from test_formats import CARD_OBJ, ply_header, write_data, write_tfx

from hairgraph.cli import main
from hairgraph.formats import HairFileError, read_hair
from hairgraph.formats.cem_hair import HEADER as HAIR_HEADER
from hairgraph.formats.tressfx import HEADER_V3

MIB = 2**20


def read_bounded(path, max_mib=64):
    """read_hair(path) expected to fail; the HairFileError message, after checking that the
    traced memory peak stayed under ``max_mib`` (a 10^9-strand array would be GBs)."""
    tracemalloc.start()
    try:
        with pytest.raises(HairFileError) as info:
            read_hair(path)
    finally:
        peak = tracemalloc.get_traced_memory()[1] / MIB
        tracemalloc.stop()
    assert peak < max_mib, (path.name, peak)
    message = str(info.value)
    assert message.startswith(path.name + ":") and "\n" not in message, message
    return message


def hair_header(hairs, points, flags, default_segments=0):
    head = np.zeros(1, HAIR_HEADER)
    head["signature"] = b"HAIR"
    head["hair_count"], head["point_count"], head["arrays"] = hairs, points, flags
    head["default_segments"] = default_segments
    return head.tobytes()


def write_usda_curves(path, counts, points):
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(path))
    curves = UsdGeom.BasisCurves.Define(stage, "/Hair/Strands")
    curves.CreateTypeAttr("linear")
    curves.CreateCurveVertexCountsAttr(list(counts))
    curves.CreatePointsAttr([tuple(map(float, p)) for p in points])
    stage.GetRootLayer().Save()
    return path


# ------------------------------------------------------------ F4: counts beyond the file


def test_f4_hair_header_claims_a_billion_strands(tmp_path):
    for flags in (2, 3):  # points only (default segments), and segments + points
        path = tmp_path / f"b{flags}.hair"
        path.write_bytes(hair_header(10**9, 0, flags))
        assert len(path.read_bytes()) == 128
        message = read_bounded(path)
        assert "header says 1000000000 strands" in message and "128 bytes" in message
    path = tmp_path / "pc.hair"
    path.write_bytes(hair_header(10, 0, 2, default_segments=3) + bytes(120))
    assert "make 40 points but point_count is 0" in read_bounded(path)


def test_f4_hair_through_the_cli(tmp_path, capsys):
    path = tmp_path / "b.hair"
    path.write_bytes(hair_header(10**9, 0, 2))
    code = main(["convert", str(path), str(tmp_path / "x.usdc")])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "b.hair" in err and "1000000000" in err, err


def test_f4_data_declares_a_billion_strands(tmp_path):
    path = tmp_path / "b.data"
    path.write_bytes(np.int32(10**9).tobytes() + np.int32(2).tobytes())
    assert "declares 1000000000 strands" in read_bounded(path)
    path.write_bytes(np.array([1, 10**9], "<i4").tobytes())
    assert "strand 0 declares 1000000000 points" in read_bounded(path)


def test_f4_tfx_declares_a_billion_strands(tmp_path):
    head = np.zeros(1, HEADER_V3)
    head["version"], head["num_strands"], head["verts_per_strand"] = 3.0, 10**9, 16
    head["off_positions"] = head.itemsize
    path = tmp_path / "b.tfx"
    path.write_bytes(head.tobytes())
    message = read_bounded(path)
    assert "numHairStrands 1000000000" in message and "296" in message


def test_f4_ply_declares_a_billion_rows(tmp_path):
    props = ["float x", "float y", "float z"]
    for fmt in ("binary_little_endian", "binary_big_endian"):
        path = tmp_path / f"{fmt}.ply"
        path.write_bytes(ply_header(fmt, [("vertex", 10**9, props),
                                          ("strand", 1, ["ushort nsegs"])]) + b"\0" * 64)
        message = read_bounded(path)
        assert "element vertex has 1000000000 rows" in message
    path = tmp_path / "ascii.ply"
    path.write_bytes(ply_header("ascii", [("vertex", 10**9, props)]) + b"0 0 0\n1 1 1\n")
    assert "element vertex" in read_bounded(path)
    path = tmp_path / "noprops.ply"
    path.write_bytes(ply_header("binary_little_endian", [("vertex", 2, props),
                                                         ("junk", 10**9, [])]) + b"\0" * 24)
    assert "element junk declares 1000000000 rows but no properties" in read_bounded(path)
    path = tmp_path / "list.ply"
    path.write_bytes(ply_header("binary_little_endian", [
        ("vertex", 2, props), ("strand", 10**9, ["list uchar int vertex_indices"])])
        + b"\0" * 24 + b"\x02" + b"\0" * 8)
    assert "element strand has 1000000000 rows" in read_bounded(path)


def test_f4_obj_cards_of_absurd_size(tmp_path):
    path = tmp_path / "huge.obj"  # one 10^9 mm card: 10^18 strand points at 1 mm spacing
    path.write_text("v 0 0 0\nv 1e9 0 0\nv 1e9 1e9 0\nv 0 1e9 0\nf 1 2 3 4\n")
    message = read_bounded(path)
    assert "strand points" in message and "over the limit" in message


def test_f4_usd_curves_counting_beyond_the_points(tmp_path):
    path = write_usda_curves(tmp_path / "b.usda", [10**9], np.zeros((2, 3)))
    tracemalloc.start()
    try:
        with pytest.raises(Exception) as info:  # usd_io's LayerError (DataError) or ours
            read_hair(path)
    finally:
        peak = tracemalloc.get_traced_memory()[1] / MIB
        tracemalloc.stop()
    from hairgraph.errors import DataError

    assert isinstance(info.value, DataError), repr(info.value)
    assert "b.usda" in str(info.value) and peak < 64


# --------------------------------------------------------------------------- empty files


def test_empty_file_is_an_error_for_every_reader(tmp_path):
    empty = np.zeros((0, 3), np.float32)
    cases = {
        write_data(tmp_path / "e.data", empty, []): "no strands",
        (tmp_path / "e.hair"): "0 strands",
        write_tfx(tmp_path / "e.tfx", np.zeros((0, 4, 3)), 3): "no strands",
        write_tfx(tmp_path / "e4.tfx", np.zeros((0, 4, 3)), 4): "no strands",
        (tmp_path / "e.ply"): "no strands",
        (tmp_path / "ea.ply"): "no strands",
        (tmp_path / "e.obj"): "no faces and no polylines",
        (tmp_path / "ones.data"): "none of the 2 strands",
    }
    (tmp_path / "e.hair").write_bytes(hair_header(0, 0, 2))
    elements = [("vertex", 0, ["float x", "float y", "float z"]), ("strand", 0, ["ushort nsegs"])]
    (tmp_path / "e.ply").write_bytes(ply_header("binary_little_endian", elements))
    (tmp_path / "ea.ply").write_bytes(ply_header("ascii", elements))
    (tmp_path / "e.obj").write_text("# nothing\nv 0 0 0\n")
    write_data(tmp_path / "ones.data", np.zeros((2, 3), np.float32), [1, 1])
    for path, needle in cases.items():
        assert needle in read_bounded(path), path
    write_usda_curves(tmp_path / "e.usda", [], empty)
    with pytest.raises(Exception) as info:
        read_hair(tmp_path / "e.usda")
    assert "e.usda" in str(info.value) and "\n" not in str(info.value)


# ---------------------------------------------------------------- F5: convert --scale


@pytest.fixture
def one_of_each(tmp_path, shared_data):
    """A file of every format: the real samples, plus USD and OBJ cards made here."""
    fmt = shared_data / "formats"
    src = tmp_path / "src.usdc"
    main(["convert", str(fmt / "Bangs_100.hair"), str(src)])
    write_usda_curves(tmp_path / "g.usda", [3, 2], np.arange(15, dtype=float).reshape(5, 3))
    (tmp_path / "cards.obj").write_text(CARD_OBJ.replace("l 1 2\n", ""))
    return [fmt / "Bangs_100.data", fmt / "Bangs_100.hair", fmt / "ponytail_back.tfx",
            shared_data / "sintel" / "sintel_hair.tfx", fmt / "Bangs_100_binary.ply",
            fmt / "Curly_100.ply", tmp_path / "cards.obj", tmp_path / "g.usda", src]


def test_f5_convert_scale_for_every_format(one_of_each, tmp_path, capsys):
    for source in one_of_each:
        before = read_hair(source)
        dest = tmp_path / f"{source.stem}_{source.suffix[1:]}.usdc"
        code = main(["convert", str(source), str(dest), "--scale", "1000"])
        _, err = capsys.readouterr()
        assert code == 0, (source.name, err)
        after = read_hair(dest)
        assert after.counts.tolist() == before.counts.tolist(), source.name
        np.testing.assert_allclose(after.points, before.points * 1000, rtol=1e-6,
                                   atol=1e-6, err_msg=source.name)
        if before.widths is not None and source.suffix in (".hair", ".ply"):
            np.testing.assert_allclose(after.widths, before.widths * 1000, rtol=1e-6)


def test_f5_readers_return_writable_arrays(one_of_each):
    for source in one_of_each:
        s = read_hair(source)
        assert s.points.flags.writeable, source.name
        s.points *= 2  # the caller owns the arrays
        assert s.widths is None or s.widths.flags.writeable, source.name


def test_convert_refuses_a_non_positive_scale(tmp_path, capsys, shared_data):
    for bad in ("0", "-2", "nan", "inf"):
        code = main(["convert", str(shared_data / "formats" / "Bangs_100.hair"),
                     str(tmp_path / "x.usdc"), "--scale", bad])
        _, err = capsys.readouterr()
        assert code == 2 and "--scale" in err and err.count("\n") == 1, err

