"""Hair file readers: real files from ../shared/data, synthetic round trips, corrupt files."""

import itertools

import numpy as np
import pytest

from hairgraph import formats
from hairgraph.formats import (
    HairFileError,
    UnsupportedFormatError,
    read_hair,
    reader_for,
    register_reader,
    supported_formats,
)
from hairgraph.formats.cem_hair import HEADER as HAIR_HEADER
from hairgraph.formats.tressfx import HEADER_V3, HEADER_V4
from hairgraph.strands import Strands

RNG = np.random.default_rng(7)


def random_strands(counts):
    counts = np.asarray(counts)
    return RNG.normal(0, 50, (int(counts.sum()), 3)).astype(np.float32), counts


# --------------------------------------------------------------------------- writers


def write_data(path, points, counts):
    parts = [np.int32(len(counts)).tobytes()]
    off = 0
    for c in counts:
        parts += [np.int32(c).tobytes(), points[off : off + c].astype("<f4").tobytes()]
        off += c
    path.write_bytes(b"".join(parts))
    return path


def write_hair(path, points, counts, flags, thickness=None, transparency=None, colors=None,
               default_segments=0, defaults=(1.0, 0.0, (1.0, 1.0, 1.0))):
    head = np.zeros(1, HAIR_HEADER)
    head["signature"] = b"HAIR"
    head["hair_count"], head["point_count"], head["arrays"] = len(counts), len(points), flags
    head["default_segments"] = default_segments
    head["default_thickness"], head["default_transparency"] = defaults[0], defaults[1]
    head["default_color"] = defaults[2]
    head["info"] = b"written by test_formats"
    parts = [head.tobytes()]
    if flags & 1:
        parts.append((np.asarray(counts) - 1).astype("<u2").tobytes())
    if flags & 2:
        parts.append(points.astype("<f4").tobytes())
    for bit, arr in ((4, thickness), (8, transparency), (16, colors)):
        if flags & bit:
            parts.append(np.asarray(arr, "<f4").tobytes())
    path.write_bytes(b"".join(parts))
    return path


def write_tfx(path, points, version, thickness=None):
    s, n = points.shape[:2]
    head = np.zeros(1, HEADER_V4 if version >= 4 else HEADER_V3)
    head["version"], head["num_strands"], head["verts_per_strand"] = version, s, n
    head["off_positions"] = head.itemsize
    if version >= 4:
        pos = np.concatenate([points, np.ones((s, n, 1))], axis=2).astype("<f4").tobytes()
    else:
        pos = points.astype("<f4").tobytes()
        head["both_ends_immovable"] = 1
    parts = [head.tobytes(), pos]
    if thickness is not None:
        head["off_strand_thickness"] = head.itemsize + len(pos)
        parts = [head.tobytes(), pos, np.asarray(thickness, "<f4").tobytes()]
    path.write_bytes(b"".join(parts))
    return path


def ply_header(fmt, elements):
    """``elements``: list of (name, count, [property declarations])."""
    lines = ["ply", f"format {fmt} 1.0", "comment test"]
    for name, count, props in elements:
        lines.append(f"element {name} {count}")
        lines += [f"property {p}" for p in props]
    return ("\n".join(lines + ["end_header"]) + "\n").encode()


def write_ply_binary(path, order, elements, arrays):
    """Binary PLY from structured arrays (one per element, in ``elements`` order)."""
    fmt = "binary_little_endian" if order == "<" else "binary_big_endian"
    body = b"".join(a.astype(a.dtype.newbyteorder(order)).tobytes() for a in arrays)
    path.write_bytes(ply_header(fmt, elements) + body)
    return path


def write_ply_ascii(path, elements, rows):
    """ASCII PLY; ``rows`` is a list (per element) of 2D tables or lists of rows."""
    text = "\n".join(" ".join(f"{v:.9g}" for v in row) for table in rows for row in table)
    path.write_bytes(ply_header("ascii", elements) + text.encode() + b"\n")
    return path


def assert_same(strands, points, counts):
    assert strands.counts.tolist() == list(counts)
    np.testing.assert_array_equal(strands.points, points.astype(np.float32))
    assert strands.points.dtype == np.float32
    assert strands.validate() == []


def assert_bad(path, *words):
    with pytest.raises(HairFileError) as info:
        read_hair(path)
    message = str(info.value)
    assert message.startswith(path.name + ":") and "\n" not in message
    for word in words:
        assert word in message, message


# --------------------------------------------------------------------------- registry


def test_registry_lists_builtin_formats():
    assert set(supported_formats()) >= {".data", ".hair", ".tfx", ".ply", ".obj"}
    assert reader_for("X/Y/HAIR.PLY") is reader_for("a.ply")  # case-insensitive


def test_alembic_is_a_clear_unsupported_format(shared_data):
    path = shared_data / "formats" / "Bangs_100.abc"
    with pytest.raises(UnsupportedFormatError) as info:
        read_hair(path)
    message = str(info.value)
    assert "Bangs_100.abc" in message and ".abc" in message and "not supported" in message
    assert ".hair" in message and "\n" not in message
    assert isinstance(info.value, ValueError)


def test_unknown_extension_lists_supported(tmp_path):
    with pytest.raises(UnsupportedFormatError, match=r"groom\.xyz: .*'\.xyz'.*\.data"):
        reader_for(tmp_path / "groom.xyz")
    with pytest.raises(UnsupportedFormatError, match="no extension"):
        reader_for(tmp_path / "groom")


def test_register_reader_adds_and_replaces(tmp_path):
    def fake(path):
        return Strands(points=np.zeros((2, 3)), counts=[2], metadata={"source_file": "x"})

    try:
        register_reader("FAKE", fake, "fake strands")
        assert supported_formats()[".fake"] == "fake strands"
        assert read_hair(tmp_path / "a.fake").num_strands == 1
    finally:
        formats._READERS.pop(".fake", None)
    assert ".fake" not in supported_formats()


@pytest.mark.parametrize(
    "name",
    ["formats/Bangs_100.data", "formats/Bangs_100.hair", "formats/Bangs_100_binary.ply",
     "formats/ponytail_tail.tfx", "sintel/sintel_hair.tfx"],
)
@pytest.mark.parametrize("keep", [0.0, 0.001, 0.01, 0.3, 0.999])
def test_truncated_real_files(shared_data, tmp_path, name, keep):
    data = (shared_data / name).read_bytes()
    path = tmp_path / name.split("/")[1]
    path.write_bytes(data[: int(keep * len(data))])
    assert_bad(path)


def test_missing_file_is_a_hair_file_error(tmp_path):
    assert_bad(tmp_path / "absent.data", "cannot read")


# --------------------------------------------------------------------------- real files


def test_usc_data_bangs(shared_data):
    s = read_hair(shared_data / "formats" / "Bangs_100.data")
    assert s.num_strands == 100 and s.num_points == 1165
    assert s.primvars["rootIndex"].tolist() == list(range(100))
    assert s.metadata["source_format"] == "usc-hairsalon-data"
    assert s.metadata["source_file"] == "Bangs_100.data"
    # these CT2Hair-derived strands span ~240 units, so they cannot be in metres
    assert s.metadata["units_hint"] == "unknown"
    assert s.validate() == []


def test_bangs_data_hair_and_ply_are_the_same_geometry(shared_data):
    """The relationship is the identity: same units, axes, strand order and point order."""
    d = shared_data / "formats"
    data, hair, ply = (read_hair(d / f) for f in
                       ("Bangs_100.data", "Bangs_100.hair", "Bangs_100_binary.ply"))
    for other in (hair, ply):
        np.testing.assert_array_equal(other.counts, data.counts)
        np.testing.assert_array_equal(other.points, data.points)
    assert hair.metadata["arrays"] == 3  # segments + points; thickness takes the default
    np.testing.assert_array_equal(hair.widths, np.ones(1165, np.float32))
    assert ply.metadata["strands_from"] == "strand.nsegs"
    assert ply.primvars["displayColor"].shape == (100, 3)


def test_curly_ply(shared_data):
    s = read_hair(shared_data / "formats" / "Curly_100.ply")
    assert s.num_strands == 100 and s.num_points == 2528
    assert s.validate() == []


@pytest.mark.parametrize(
    "name, strands",
    [("ponytail_back", 517), ("ponytail_front_top", 876), ("ponytail_side", 3066),
     ("ponytail_tail", 474)],
)
def test_tressfx3_ponytail(shared_data, name, strands):
    s = read_hair(shared_data / "formats" / f"{name}.tfx")
    assert s.num_strands == strands and s.is_fixed() and s.counts[0] == 16
    assert s.metadata["source_format"] == "tressfx-3"
    assert s.validate() == []


def test_tressfx4_sintel(shared_data):
    s = read_hair(shared_data / "sintel" / "sintel_hair.tfx")
    assert s.num_strands == 228 and s.is_fixed() and s.counts[0] == 32
    assert s.metadata["tressfx_version"] == 4.0
    x = s.fixed_points()
    # y up: roots (on the scalp) lie above the tips on average
    assert x[:, 0, 1].mean() > x[:, -1, 1].mean()
    # float4 positions: a misread stride would scramble neighbouring points
    step = np.linalg.norm(np.diff(x, axis=1), axis=2)
    assert step.max() < 0.2 * np.linalg.norm(np.ptp(s.points, axis=0))


# --------------------------------------------------------------------------- .data


def test_data_round_trip_drops_empty_roots(tmp_path):
    points, counts = random_strands([5, 1, 3, 0, 2, 1])
    points *= 0.004  # a head-sized extent in metres
    s = read_hair(write_data(tmp_path / "a.data", points, counts))
    keep = np.repeat(counts >= 2, counts)
    assert_same(s, points[keep], [5, 3, 2])
    assert s.primvars["rootIndex"].tolist() == [0, 2, 4]
    assert s.metadata["num_roots"] == 6 and s.metadata["units_hint"] == "m"


def test_data_corrupt(tmp_path):
    points, counts = random_strands([4, 3])
    good = write_data(tmp_path / "good.data", points, counts).read_bytes()
    (tmp_path / "cut.data").write_bytes(good[:-5])
    assert_bad(tmp_path / "cut.data", "strand 1", "declares 3 points")
    huge = bytearray(good)
    huge[4:8] = np.int32(4_000_000).tobytes()
    (tmp_path / "huge.data").write_bytes(bytes(huge))
    assert_bad(tmp_path / "huge.data", "strand 0 declares 4000000 points")
    neg = bytearray(good)
    neg[4 + 4 + 48 : 4 + 4 + 48 + 4] = np.int32(-2).tobytes()
    (tmp_path / "neg.data").write_bytes(bytes(neg))
    assert_bad(tmp_path / "neg.data", "strand 1", "negative")
    (tmp_path / "many.data").write_bytes(np.int32(10**6).tobytes() + good[4:])
    assert_bad(tmp_path / "many.data", "num_strands")
    (tmp_path / "minus.data").write_bytes(np.int32(-1).tobytes())
    assert_bad(tmp_path / "minus.data", "num_strands")
    (tmp_path / "tail.data").write_bytes(good + b"\0" * 8)
    assert_bad(tmp_path / "tail.data", "unexpected bytes")
    (tmp_path / "tiny.data").write_bytes(b"\1\0")
    assert_bad(tmp_path / "tiny.data", "num_strands")
    points[5, 1] = np.nan
    assert_bad(write_data(tmp_path / "nan.data", points, counts), "strand 1", "NaN")


# --------------------------------------------------------------------------- .hair


@pytest.mark.parametrize("flags", range(32))
def test_hair_every_flag_combination(tmp_path, flags):
    counts = np.array([3, 5, 2]) if flags & 1 else np.array([4, 4, 4])
    points, counts = random_strands(counts)
    n = len(points)
    thick = RNG.uniform(0.01, 0.1, n)
    alpha = RNG.uniform(0, 1, n)
    rgb = RNG.uniform(0, 1, (n, 3))
    path = write_hair(tmp_path / "a.hair", points, counts, flags, thick, alpha, rgb,
                      default_segments=3, defaults=(0.25, 0.5, (0.1, 0.2, 0.3)))
    if not flags & 2:
        assert_bad(path, "no points")
        return
    s = read_hair(path)
    assert_same(s, points, counts)
    expected_w = thick if flags & 4 else np.full(n, 0.25)
    np.testing.assert_allclose(s.widths, expected_w, rtol=1e-6)
    assert s.metadata["has_transparency"] == bool(flags & 8)
    assert s.metadata["info"] == "written by test_formats"
    if flags & 16:
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        np.testing.assert_allclose(s.primvars["displayColor"], rgb[starts], rtol=1e-6)
    else:
        assert "displayColor" not in s.primvars


def test_hair_zero_segment_strands_are_dropped(tmp_path):
    points, counts = random_strands([3, 1, 2])
    s = read_hair(write_hair(tmp_path / "a.hair", points, counts, 3))
    assert s.counts.tolist() == [3, 2] and s.primvars["rootIndex"].tolist() == [0, 2]


def test_hair_corrupt(tmp_path):
    points, counts = random_strands([3, 4])
    good = write_hair(tmp_path / "g.hair", points, counts, 7, np.ones(7)).read_bytes()
    (tmp_path / "sig.hair").write_bytes(b"HAIX" + good[4:])
    assert_bad(tmp_path / "sig.hair", "signature")
    (tmp_path / "cut.hair").write_bytes(good[:-3])
    assert_bad(tmp_path / "cut.hair", "point_count 7", "bytes")
    (tmp_path / "head.hair").write_bytes(good[:100])
    assert_bad(tmp_path / "head.hair", "header")
    bad_sum = bytearray(good)
    bad_sum[8:12] = np.uint32(6).tobytes()
    (tmp_path / "sum.hair").write_bytes(bytes(bad_sum))
    assert_bad(tmp_path / "sum.hair", "segments give 7 points", "point_count is 6")
    points[2, 0] = np.inf
    assert_bad(write_hair(tmp_path / "inf.hair", points, counts, 3), "strand 0", "infinite")
    thick = np.ones(7)
    thick[6] = np.nan
    zeros = np.zeros_like(points)
    assert_bad(write_hair(tmp_path / "w.hair", zeros, counts, 7, thick), "width", "strand 1")


# --------------------------------------------------------------------------- .tfx


@pytest.mark.parametrize("version", [3.0, 4.0])
def test_tfx_round_trip(tmp_path, version):
    points = RNG.normal(size=(6, 8, 3)).astype(np.float32)
    thick = np.linspace(0.5, 1.0, 6)
    s = read_hair(write_tfx(tmp_path / "a.tfx", points, version, thickness=thick))
    assert_same(s, points.reshape(-1, 3), [8] * 6)
    np.testing.assert_allclose(s.primvars["thickness"], thick, rtol=1e-6)
    assert s.metadata["source_format"] == f"tressfx-{int(version)}"


def test_tfx_corrupt(tmp_path):
    points = RNG.normal(size=(4, 8, 3))
    good = write_tfx(tmp_path / "g.tfx", points, 4.0).read_bytes()
    (tmp_path / "cut.tfx").write_bytes(good[:-10])
    assert_bad(tmp_path / "cut.tfx", "numHairStrands 4", "numVerticesPerStrand 8")
    (tmp_path / "v2.tfx").write_bytes(np.float32(2.0).tobytes() + good[4:])
    assert_bad(tmp_path / "v2.tfx", "version is 2.0")
    (tmp_path / "short.tfx").write_bytes(good[:50])
    assert_bad(tmp_path / "short.tfx", "header")
    one = bytearray(good)
    one[8:12] = np.uint32(1).tobytes()
    (tmp_path / "one.tfx").write_bytes(bytes(one))
    assert_bad(tmp_path / "one.tfx", "numVerticesPerStrand is 1")
    far = bytearray(good)
    far[12:16] = np.uint32(10**9).tobytes()
    (tmp_path / "far.tfx").write_bytes(bytes(far))
    assert_bad(tmp_path / "far.tfx", "bytes")
    points[1, 2, 2] = np.nan
    assert_bad(write_tfx(tmp_path / "nan.tfx", points, 3.0), "strand 1", "NaN")


# --------------------------------------------------------------------------- .ply

VERTEX_PROPS = ["double x", "float y", "float z", "uchar red", "uchar green", "uchar blue",
                "short flag", "float thickness"]
VERTEX_DTYPE = np.dtype([("x", "f8"), ("y", "f4"), ("z", "f4"), ("red", "u1"),
                         ("green", "u1"), ("blue", "u1"), ("flag", "i2"), ("thickness", "f4")])


def ply_vertices(points):
    v = np.zeros(len(points), VERTEX_DTYPE)
    v["x"], v["y"], v["z"] = points.T
    v["red"], v["green"], v["blue"] = 255, 0, 51
    v["flag"] = -3
    v["thickness"] = np.arange(len(points)) * 0.5
    return v


@pytest.mark.parametrize("order", ["<", ">"])
def test_ply_binary_round_trip_with_extra_properties(tmp_path, order):
    points, counts = random_strands([4, 2, 6])
    strand = np.zeros(3, [("nsegs", "u2")])
    strand["nsegs"] = counts - 1
    elements = [("vertex", 12, VERTEX_PROPS), ("strand", 3, ["ushort nsegs"])]
    path = write_ply_binary(tmp_path / "a.ply", order, elements, [ply_vertices(points), strand])
    s = read_hair(path)
    assert_same(s, points, counts)
    np.testing.assert_allclose(s.widths, np.arange(12) * 0.5)
    np.testing.assert_allclose(s.primvars["displayColor"], [[1, 0, 0.2]] * 3, rtol=1e-6)
    assert s.metadata["ply_format"].endswith("endian")


def test_ply_ascii_round_trip(tmp_path):
    points, counts = random_strands([3, 5])
    v = ply_vertices(points)
    table = np.stack([v[n].astype(np.float64) for n in VERTEX_DTYPE.names], axis=1)
    elements = [("vertex", 8, VERTEX_PROPS), ("strand", 2, ["int nsegs"])]
    path = write_ply_ascii(tmp_path / "a.ply", elements, [table, (counts - 1)[:, None]])
    s = read_hair(path)
    assert s.counts.tolist() == [3, 5]
    np.testing.assert_allclose(s.points, points, rtol=1e-6)
    assert s.metadata["ply_format"] == "ascii"


def test_ply_vertex_counts_instead_of_segments(tmp_path):
    points, counts = random_strands([3, 4])
    strand = np.array(counts, [("nverts", "i4")])
    elements = [("vertex", 7, ["float x", "float y", "float z"]),
                ("strand", 2, ["int nverts"])]
    verts = np.rec.fromarrays(points.T, names="x,y,z")
    s = read_hair(write_ply_binary(tmp_path / "a.ply", "<", elements, [verts, strand]))
    assert_same(s, points, counts)


def test_ply_edges_only(tmp_path):
    points, counts = random_strands([3, 4, 2])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    a = np.concatenate([np.arange(s, s + c - 1) for s, c in zip(starts, counts, strict=True)])
    edges = np.zeros(len(a), [("vertex1", "i4"), ("vertex2", "i4")])
    edges["vertex1"], edges["vertex2"] = a, a + 1
    elements = [("vertex", 9, ["float x", "float y", "float z"]),
                ("edge", len(a), ["int vertex1", "int vertex2"])]
    verts = np.rec.fromarrays(points.T, names="x,y,z")
    s = read_hair(write_ply_binary(tmp_path / "a.ply", "<", elements, [verts, edges]))
    assert_same(s, points, counts)
    assert s.metadata["strands_from"] == "edge"
    # the same edges as a 2-item list property, in ASCII
    rows = [np.stack([np.full(len(a), 2), a, a + 1], axis=1)]
    elements[1] = ("edge", len(a), ["list uchar int vertex_indices"])
    path = write_ply_ascii(tmp_path / "b.ply", elements, [points.astype(np.float64)] + rows)
    assert read_hair(path).counts.tolist() == [3, 4, 2]


def test_ply_vertex_only_with_strand_ids(tmp_path):
    points, counts = random_strands([2, 3, 2])
    ids = np.repeat([7, 3, 9], counts)
    order = np.array([0, 2, 1, 3, 5, 4, 6])  # interleaved: the reader sorts stably by id
    v = np.zeros(7, [("x", "f4"), ("y", "f4"), ("z", "f4"), ("strand_id", "i4")])
    v["x"], v["y"], v["z"] = points[order].T
    v["strand_id"] = ids[order]
    elements = [("vertex", 7, ["float x", "float y", "float z", "int strand_id"])]
    s = read_hair(write_ply_binary(tmp_path / "a.ply", ">", elements, [v]))
    # strands come out in id order: 3, 7, 9, each keeping its vertices' file order
    expect = np.concatenate([points[2:5], points[[0, 1]], points[5:7]])
    assert_same(s, expect, [3, 2, 2])


def test_ply_strand_index_lists_of_varying_length(tmp_path):
    points, _ = random_strands([6])
    lists = [[5, 4, 3], [0, 1], [2, 1, 0, 5]]
    rows = [[len(lst)] + lst for lst in lists]
    elements = [("vertex", 6, ["float x", "float y", "float z"]),
                ("strand", 3, ["list uchar int vertex_indices"])]
    s = read_hair(write_ply_ascii(tmp_path / "a.ply", elements, [points, rows]))
    assert s.counts.tolist() == [3, 2, 4]
    np.testing.assert_allclose(s.points, points[sum(lists, [])], rtol=1e-6)
    # binary, rows of different lengths read one by one
    body = b"".join(np.uint8(len(lst)).tobytes() + np.array(lst, "<i4").tobytes()
                    for lst in lists)
    head = ply_header("binary_little_endian", elements)
    (tmp_path / "b.ply").write_bytes(head + points.astype("<f4").tobytes() + body)
    s2 = read_hair(tmp_path / "b.ply")
    np.testing.assert_array_equal(s2.points, s.points)


def test_ply_corrupt(tmp_path):
    points, counts = random_strands([4, 3])
    strand = np.array(counts - 1, [("nsegs", "u2")])
    elements = [("vertex", 7, ["float x", "float y", "float z"]), ("strand", 2, ["ushort nsegs"])]
    verts = np.rec.fromarrays(points.T, names="x,y,z")
    good = write_ply_binary(tmp_path / "g.ply", "<", elements, [verts, strand]).read_bytes()
    (tmp_path / "cut.ply").write_bytes(good[:-3])
    assert_bad(tmp_path / "cut.ply", "element strand", "bytes")
    (tmp_path / "nohead.ply").write_bytes(good.replace(b"end_header", b"end_heady"))
    assert_bad(tmp_path / "nohead.ply", "end_header")
    (tmp_path / "magic.ply").write_bytes(b"plz" + good[3:])
    assert_bad(tmp_path / "magic.ply", "magic")
    (tmp_path / "fmt.ply").write_bytes(good.replace(b"binary_little_endian", b"binary_middle"))
    assert_bad(tmp_path / "fmt.ply", "format")
    (tmp_path / "type.ply").write_bytes(good.replace(b"float z", b"quad z"))
    assert_bad(tmp_path / "type.ply", "header line", "quad z")
    bad_sum = np.array([9, 9], [("nsegs", "u2")])
    write_ply_binary(tmp_path / "sum.ply", "<", elements, [verts, bad_sum])
    assert_bad(tmp_path / "sum.ply", "nsegs", "element vertex has 7")
    elements_noz = [("vertex", 7, ["float x", "float y"]), ("strand", 2, ["ushort nsegs"])]
    xy = np.rec.fromarrays(points[:, :2].T, names="x,y")
    write_ply_binary(tmp_path / "noz.ply", "<", elements_noz, [xy, strand])
    assert_bad(tmp_path / "noz.ply", "property z")
    lonely = [("vertex", 7, ["float x", "float y", "float z"])]
    write_ply_binary(tmp_path / "lonely.ply", "<", lonely, [verts])
    assert_bad(tmp_path / "lonely.ply", "cannot tell where strands start")
    (tmp_path / "text.ply").write_bytes(ply_header("ascii", elements) + b"1 2 x\n")
    assert_bad(tmp_path / "text.ply", "non-numeric")
    table = np.concatenate([points.astype(np.float64), np.zeros((7, 0))], axis=1)
    write_ply_ascii(tmp_path / "short.ply", elements, [table[:5]])
    assert_bad(tmp_path / "short.ply", "element vertex", "past the end")
    table[3, 1] = np.nan
    write_ply_ascii(tmp_path / "nan.ply", elements, [table, (counts - 1)[:, None]])
    assert_bad(tmp_path / "nan.ply", "strand 0", "NaN")
    edges = [("vertex", 7, ["float x", "float y", "float z"]),
             ("edge", 1, ["int vertex1", "int vertex2"])]
    e = np.array([(0, 3)], [("vertex1", "i4"), ("vertex2", "i4")])
    write_ply_binary(tmp_path / "edge.ply", "<", edges, [verts, e])
    assert_bad(tmp_path / "edge.ply", "edge 0 joins vertices 0 and 3")
    e = np.array([(0, 30)], [("vertex1", "i4"), ("vertex2", "i4")])
    write_ply_binary(tmp_path / "edge2.ply", "<", edges, [verts, e])
    assert_bad(tmp_path / "edge2.ply", "outside")


# --------------------------------------------------------------------------- .obj

CARD_OBJ = """\
# two 10 mm x 100 mm cards (in cm), quads, v/vt/vn corners
o cards
v 0 10 0
v 1 10 0
v 1 5 0
v 0 5 0
v 1 0 0
v 0 0 0
vt 0 1
vt 1 1
vt 1 0.5
vt 0 0.5
vt 1 0
vt 0 0
vn 0 0 1
g left
f 1/1/1 2/2/1 3/3/1 4/4/1
f 4/4/1 3/3/1 5/5/1 6/6/1
g right
v 5 10 0
v 6 10 0
v 6 0 0
v 5 0 0
f -4/1/1 -3/2/1 -2/5/1 -1/6/1
l 1 2
"""


def test_obj_cards_through_read_hair(tmp_path):
    path = tmp_path / "cards.obj"
    path.write_text(CARD_OBJ.replace("l 1 2\n", ""))
    s = read_hair(path)
    assert s.metadata["source_format"] == "obj-cards"
    assert s.metadata["units_hint"] == "cm" and s.metadata["mm_per_unit"] == 10.0
    assert s.metadata["uvs_used"] is True
    assert s.metadata["groups"] == ["", "cards", "left", "right"]
    assert s.num_strands == 20  # 10 per 10 mm card at 1 mm spacing
    off = s.offsets
    roots, tips = s.points[off[:-1]], s.points[off[1:] - 1]
    np.testing.assert_allclose(roots[:, 1], 10.0, atol=1e-5)  # file units (cm), root on top
    np.testing.assert_allclose(tips[:, 1], 0.0, atol=1e-5)
    np.testing.assert_allclose(np.sort(roots[:, 0]),
                               np.concatenate([np.arange(10), np.arange(50, 60)]) / 10 + 0.05,
                               atol=1e-5)
    assert s.validate() == []


def test_obj_polylines_and_no_uvs(tmp_path):
    text = "v 0 0 0\nv 0 1 0\nv 0 2 0\nv 5 0 0\nv 5 1 0\nl 1 2 3\nl 4 5\n"
    (tmp_path / "lines.obj").write_text(text)
    s = read_hair(tmp_path / "lines.obj")
    assert s.counts.tolist() == [3, 2]
    np.testing.assert_array_equal(s.points[:, 1], [0, 1, 2, 0, 1])
    # faces without vt corners: the geodesic parametrisation, still 10 + 10 strands
    no_vt = CARD_OBJ.replace("l 1 2\n", "")
    for a, b in itertools.product(range(1, 7), range(1, 7)):
        no_vt = no_vt.replace(f"{a}/{b}/1", f"{a}//1").replace(f"-{a}/{b}/1", f"-{a}//1")
    (tmp_path / "novt.obj").write_text(no_vt)
    s = read_hair(tmp_path / "novt.obj")
    assert s.metadata["uvs_used"] is False and s.num_strands == 20


def test_obj_corrupt(tmp_path):
    (tmp_path / "idx.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n")
    assert_bad(tmp_path / "idx.obj", "line 4", "vertex 9", "has 3")
    (tmp_path / "num.obj").write_text("v 0 0 zero\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    assert_bad(tmp_path / "num.obj", "'v'", "non-numeric")
    (tmp_path / "few.obj").write_text("v 0 0\n")
    assert_bad(tmp_path / "few.obj", "fewer than 3")
    (tmp_path / "two.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2\n")
    assert_bad(tmp_path / "two.obj", "line 3", "fewer than 3 vertices")
    (tmp_path / "none.obj").write_text("v 0 0 0\n")
    assert_bad(tmp_path / "none.obj", "no faces")
    (tmp_path / "nan.obj").write_text("v 0 nan 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n")
    assert_bad(tmp_path / "nan.obj", "NaN")
    (tmp_path / "zero.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 0 1 2\n")
    assert_bad(tmp_path / "zero.obj", "vertex 0")


def test_ply_ascii_blank_body_is_truncated_not_a_number(tmp_path):
    # (np.fromstring parses a blank string as [-1.0], which would read as nsegs = -1)
    elements = [("vertex", 0, ["float x", "float y", "float z"]), ("strand", 1, ["int nsegs"])]
    (tmp_path / "blank.ply").write_bytes(ply_header("ascii", elements) + b"  \n")
    assert_bad(tmp_path / "blank.ply", "element strand", "past the end")
