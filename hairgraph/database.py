"""The hairstyle database on disk (DESIGN §5, ALGORITHMS §1): build it, open it, read it.

Layout of a database folder::

    database.json        manifest: format version, build params, grids, examples, files
    head.usdc            the standard head mesh (face set ``scalp``), landmarks in metadata
    roots.npz            the standard roots: positions, normals, uv, mirror permutation
    examples/<name>.usdc one strand layer per original example (R roots x 100 samples)
    fields/<name>.npz    its 3D orientation field and occupancy on the 2 mm grid (packed)
    fields8/<name>.npz   the same on the 8 mm preview grid
    coarse.npz           every 4th strand and sample of every example, mirrors included
    contact_sheet.png    every original example on the head, front and side

Mirrored examples are not stored: example ``i + N`` (N originals) is the mirror of ``i``,
derived on load through the root permutation (strands) and a flip of the symmetric grid
(fields), as ALGORITHMS §1.6 describes.
"""

from __future__ import annotations

import functools
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np

from .atomic import atomic_write_text
from .errors import DataError
from .examples import ExampleSet, ExampleSetError, _link_or_copy, safe_name

MANIFEST = "database.json"
FORMAT = 1
#: Retrieval's coarse copy keeps every COARSE_STEP-th strand and sample (plus the tip).
COARSE_STEP = 4


class DatabaseError(DataError):
    """A database folder is missing, incomplete, or of an unknown format version."""


@dataclass(frozen=True)
class BuildParams:
    """Parameters of a database build (recorded in the manifest, but for ``workers``)."""

    grid_mm: float = 2.0
    coarse_factor: int = 4  # 8 mm preview grid
    root_count: int = 10000
    root_seed: int = 0
    samples: int = 100
    mirror: bool = True
    regrow: str = "auto"  # auto: only examples not already on the standard roots
    workers: int = 2
    contact_sheet: bool = True
    #: The harmonic fill is solved within this distance of the known voxels (nearest known
    #: value beyond): it covers the occupancy, the MRF sites (occupancy + 2 voxels) and growth.
    diffusion_band_mm: float = 12.0
    #: A custom head description (None: the standard head).
    head: str | None = None
    #: Names of examples left out of the database, with their mirrors (a held-out split).
    exclude: tuple[str, ...] = ()

    def recorded(self) -> dict:
        """What the manifest records: every param that shapes the result (not ``workers``)."""
        recorded = {k: v for k, v in self.__dict__.items() if k != "workers"}
        recorded["exclude"] = list(self.exclude)
        return recorded


# ----------------------------------------------------------------------------- reading


@dataclass(frozen=True, eq=False)
class StandardRoots:
    """The standard root set of a database, R roots on the scalp (frame H, mm).

    Attributes
    ----------
    positions : (R, 3) float, mm.
    normals : (R, 3) float, unit scalp normals.
    uv : (R, 2) float, scalp (azimuth, elevation) coordinates.
    mirror : (R,) int, index of each root's mirror image about x = 0 (an involution).
    """

    FIELDS: ClassVar[tuple[str, ...]] = ("positions", "normals", "uv", "mirror")

    positions: np.ndarray
    normals: np.ndarray
    uv: np.ndarray
    mirror: np.ndarray


@dataclass(frozen=True, eq=False)
class CoarseCopy:
    """Retrieval's coarse copy (ALGORITHMS §3.4): E examples, S' kept strands, n' samples.

    Attributes
    ----------
    points : (E, S', n', 3) float32, mm; every example, mirrors included.
    valid : (E, S') bool, the strand exists in that example.
    root_index : (S',) int, the standard root of each kept strand.
    sample_index : (n',) int, which of the full strands' samples were kept.
    """

    points: np.ndarray
    valid: np.ndarray
    root_index: np.ndarray
    sample_index: np.ndarray


class Database:
    """An opened database folder; examples, fields and strands are read on demand."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self.manifest = json.loads((self.path / MANIFEST).read_text())
        except FileNotFoundError:
            raise DatabaseError(f"{self.path}: not a hairgraph database (no {MANIFEST})") from None
        except ValueError as exc:
            raise DatabaseError(f"{self.path / MANIFEST}: unreadable manifest: {exc}") from None
        version = self.manifest.get("hairgraph_database")
        if version != FORMAT:
            raise DatabaseError(f"{self.path / MANIFEST}: unknown database format {version!r} "
                                f"(this hairgraph reads {FORMAT})")
        self._roots: dict | None = None

    @property
    def originals(self) -> list[dict]:
        return self.manifest["examples"]

    @property
    def mirrored(self) -> bool:
        return bool(self.manifest["build"]["mirror"])

    def __len__(self) -> int:
        return len(self.originals) * (2 if self.mirrored else 1)

    @property
    def names(self) -> list[str]:
        names = [e["name"] for e in self.originals]
        return names + [f"{n}__mirror" for n in names] if self.mirrored else names

    def source_index(self, i: int) -> tuple[int, bool]:
        """(original index, mirrored?) of example ``i``."""
        n = len(self.originals)
        if not 0 <= i < len(self):
            raise IndexError(f"example {i} out of range (database has {len(self)})")
        return (i - n, True) if i >= n else (i, False)

    def roots(self) -> StandardRoots:
        """The standard roots the examples grow from."""
        if self._roots is None:
            with np.load(self.path / self.manifest["roots"]) as data:
                self._roots = StandardRoots(**{k: data[k] for k in StandardRoots.FIELDS})
        return self._roots

    def standard_geometry(self, ctx):
        """``(head, roots, sdf)`` the database was built on: the standard (or custom) head,
        its roots and the head's signed distance field, from the shared memo piece the build
        used (built again only in a cache that does not hold it). The one place Combine,
        Grow and Cut get the head from."""
        from .standard import load_standard, standard_geometry

        build = self.manifest["build"]
        return load_standard(standard_geometry(ctx, int(build["root_count"]),
                                               int(build["root_seed"]), build.get("head")))

    def head_id(self):
        """The :class:`~hairgraph.hair.head_id.HeadId` of the head the database was built on:
        the standard head, or a custom head's mesh as stored in the database (``head.usdc``)."""
        from .hair.head_id import STANDARD_HEAD, custom_head_id

        description = self.manifest["build"].get("head")
        if description is None:
            return STANDARD_HEAD
        mesh = self.head_mesh()
        return custom_head_id(description, mesh["points"], mesh["faces"])

    def head_mesh(self) -> dict:
        from .usd_io import read_mesh

        return read_mesh(self.path / self.manifest["head"])

    def strands(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """Example ``i`` on the standard roots: ``(X (R, n, 3) float32 mm, valid (R,) bool)``."""
        from .hair.grow import mirror_strands
        from .usd_io import read_strands

        src, mirrored = self.source_index(i)
        hair = read_strands(self.path / self.originals[src]["strands"])
        x, valid = hair.to_fixed(self.manifest["build"]["root_count"])
        if mirrored:
            x, valid = mirror_strands(x, valid, self.roots().mirror)
        return x, valid

    def field(self, i: int, coarse: bool = False):
        """Example ``i``'s :class:`~hairgraph.hair.field.OrientationField` (2 mm or 8 mm)."""
        from .hair.field import OrientationField, mirror_field

        src, mirrored = self.source_index(i)
        key = "field_coarse" if coarse else "field"
        with np.load(self.path / self.originals[src][key]) as data:
            field = OrientationField.from_arrays(data)
        return mirror_field(field) if mirrored else field

    def coarse(self) -> CoarseCopy:
        """Retrieval's coarse copy of every example (mirrors included)."""
        return self.coarse_of(self.path / self.manifest["coarse"])

    @staticmethod
    def coarse_of(path: Path) -> CoarseCopy:
        with np.load(path) as data:
            return CoarseCopy(points=data["points"].astype(np.float32), valid=data["valid"],
                              root_index=data["root_index"], sample_index=data["sample_index"])

    def summary(self) -> str:
        """A few lines describing the database (``hairgraph db info``)."""
        m = self.manifest
        b = m["build"]
        size = sum(f.stat().st_size for f in self.path.rglob("*") if f.is_file())
        lines = [
            f"{self.path}: hairgraph database format {m['hairgraph_database']}",
            f"  examples: {len(self.originals)} originals"
            + (f" + {len(self.originals)} mirrored" if self.mirrored else ""),
            f"  roots: {b['root_count']} standard roots, {b['samples']} samples per strand",
            f"  fields: {b['grid_mm']} mm grid {m['grid']['dims']}, preview "
            f"{b['grid_mm'] * b['coarse_factor']} mm",
            f"  size on disk: {size / 1e6:.0f} MB; built {m['created']} in "
            f"{m['build_seconds']:.0f} s",
        ]
        for e in self.originals:
            src = e["source"]
            what = src.get("style") or src.get("file") or "?"
            lines.append(f"    {e['id']:3d} {e['name']:<34} {e['valid_strands']:6d} strands  "
                         f"{what}")
        return "\n".join(lines)


# ----------------------------------------------------------------------------- building


def build_database(examples: ExampleSet, out: Path, params: BuildParams, ctx) -> Database:
    """Build a database folder ``out`` from ``examples`` (ALGORITHMS §1.3-1.6).

    Per example (in ``params.workers`` processes, each piece stored through ``ctx.memo_map``
    so an interrupted build resumes): the directed 3D orientation field on the 2 mm grid,
    diffused into the volume, with occupancy; regrowth from the standard roots where needed;
    the 8 mm preview field. Then the coarse copy for retrieval and the contact sheet.
    Examples named in ``params.exclude`` are left out (an ExampleSetError for a name the
    set does not hold).
    """
    from .hair.grid import Grid
    from .standard import load_standard, standard_geometry
    from .strands import Strands
    from .timing import StageTimer
    from .usd_io import write_mesh

    start = time.time()
    examples = examples.without(params.exclude)
    out.mkdir(parents=True, exist_ok=True)
    ctx.progress(0.0, "standard head and roots")
    standard = standard_geometry(ctx, params.root_count, params.root_seed, params.head)
    head, roots, sdf = load_standard(standard)
    write_mesh(out / "head.usdc", head.vertices, head.faces, prim_name="Head",
               face_sets={"scalp": np.flatnonzero(head.scalp_faces)},
               provenance={"landmarks": head.landmarks.tolist(),
                           "eye_centers": head.eye_centers.tolist(),
                           "face_width_mm": head.face_width_mm})
    np.savez(out / "roots.npz", positions=roots.positions, normals=roots.normals,
             uv=roots.uv, mirror=roots.mirror)

    lo, hi = examples.bounds()
    lo = np.minimum(lo, head.vertices.min(axis=0))
    hi = np.maximum(hi, head.vertices.max(axis=0))
    grid = Grid.around(np.stack([lo, hi]), params.grid_mm, pad_mm=10.0, symmetric_x=True,
                       align=params.coarse_factor)
    grid_doc = _grid_doc(grid)

    ctx.progress(0.05, "fields")
    pieces = []
    for i, entry in enumerate(examples.entries):
        from .cache import digest_file

        # An example grown from another standard (other root count, seed or head) is not
        # on these roots: its rootIndex means nothing here. A set without "standard" (written
        # by GenerateExamples before version 2) is taken to be on these roots, as before.
        on_roots = entry["on_standard_roots"] and entry.get("standard",
                                                            standard.name) == standard.name
        if params.regrow == "never" and not on_roots:
            raise ExampleSetError(
                f"example {entry['name']!r} was not grown from this database's standard roots "
                f"({params.root_count:,} roots, seed {params.root_seed}), so regrow: never "
                "cannot keep its strands; use regrow: auto, or the roots it was grown from",
                field="params.regrow")
        regrow = params.regrow == "always" or (params.regrow == "auto" and not on_roots)
        parts = {"piece": "example", "example": digest_file(examples.path(i)), "id": i,
                 "spacing": params.grid_mm, "roots": [params.root_count, params.root_seed],
                 "samples": params.samples, "regrow": regrow,
                 "coarse_factor": params.coarse_factor, "standard": standard.name,
                 "band_mm": params.diffusion_band_mm}
        args = (str(examples.path(i)), i, str(standard), params.grid_mm, params.samples,
                regrow, params.coarse_factor, params.diffusion_band_mm)
        pieces.append((parts, args))
    timer = StageTimer()
    folders = ctx.memo_map(pieces, _build_example, workers=params.workers, label="example")
    timer.lap("examples")

    entries = []
    for i, (entry, folder) in enumerate(zip(examples.entries, folders, strict=True)):
        name = safe_name(entry["name"])
        files = {"strands": f"examples/{name}.usdc", "field": f"fields/{name}.npz",
                 "field_coarse": f"fields8/{name}.npz"}
        for key, rel in files.items():
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            _link_or_copy(folder / _PIECE_FILES[key], out / rel)
        stats = json.loads((folder / "stats.json").read_text())
        entries.append({"id": i, "name": entry["name"], "source": entry["source"], **files,
                        **stats})
    ctx.progress(0.9, "coarse copy for retrieval")
    _write_coarse(out, entries, roots.mirror, params)
    timer.lap("coarse_copy")
    manifest = {
        "hairgraph_database": FORMAT, "created": time.strftime("%Y-%m-%d %H:%M:%S"),
        "build": params.recorded(), "grid": grid_doc,
        "grid_coarse": _grid_doc(grid.downsample(params.coarse_factor)),
        "head": "head.usdc", "roots": "roots.npz", "coarse": "coarse.npz",
        "examples": entries, "build_seconds": time.time() - start,
    }
    if params.contact_sheet:
        # One renderer after the fields, not one per worker: VTK's software rasteriser
        # already uses both cores, and two renderers in the workers took twice the CPU
        # time and 0.7 GB more memory.
        ctx.progress(0.95, "contact sheet")
        from .view import contact_sheet

        coarse = Database.coarse_of(out / "coarse.npz")
        previews = [Strands.from_fixed(coarse.points[i], coarse.valid[i])
                    for i in range(len(entries))]  # the originals, every 4th strand
        contact_sheet(previews, [e["name"] for e in entries], out / "contact_sheet.png",
                      head={"points": head.vertices, "faces": head.faces})
        manifest["contact_sheet"] = "contact_sheet.png"
        timer.lap("contact_sheet")
    manifest["profile"] = _profile(entries, timer)
    atomic_write_text(out / MANIFEST, json.dumps(manifest, indent=1))
    return Database(out)


def _profile(entries: list[dict], timer) -> dict:
    """The build's profile for the manifest: wall seconds of its phases (``examples``: all
    examples in the workers, ``coarse_copy``, ``contact_sheet``) and, summed over the
    examples built now (cached pieces carry their own), the seconds of each example stage
    (``read``, ``head``, ``splat``, ``fill``, ``occupancy``, ``resample`` or ``regrowth``,
    ``preview``, ``write``)."""
    stages: dict[str, float] = {}
    for e in entries:
        for stage, seconds in e.get("stages", {}).items():
            stages[stage] = stages.get(stage, 0.0) + seconds
    return {"wall_s": timer.rounded(), "example_stages_s": {k: round(v, 2)
                                                            for k, v in stages.items()}}


#: File names inside one example's memo piece.
_PIECE_FILES = {"strands": "strands.usdc", "field": "field.npz",
                "field_coarse": "field_coarse.npz"}


def _grid_doc(grid) -> dict:
    return {"origin": grid.origin.tolist(), "spacing": float(grid.spacing),
            "dims": [int(d) for d in grid.dims]}


def head_inside(sdf, grid, head_vertices: np.ndarray) -> np.ndarray:
    """(Nx, Ny, Nz) bool: voxel centres of ``grid`` inside the head (SDF < 0).

    Only the voxels within the head's bounding box are sampled: everything else is outside.
    """
    inside = np.zeros(grid.shape, dtype=bool)
    lo = np.floor((head_vertices.min(axis=0) - grid.origin) / grid.spacing).astype(int) - 1
    hi = np.ceil((head_vertices.max(axis=0) - grid.origin) / grid.spacing).astype(int) + 2
    lo, hi = np.maximum(lo, 0), np.minimum(hi, grid.shape)
    if np.any(hi <= lo):
        return inside
    axes = [grid.origin[a] + grid.spacing * np.arange(lo[a], hi[a]) for a in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d = sdf.distance(centres)
    inside[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = (d < 0.0).reshape(tuple(hi - lo))
    return inside


@functools.lru_cache(maxsize=2)
def _head_lattice(standard: str, spacing: float, align: int):
    """(grid, inside): the head interior on the database lattice's box around the standard
    head, computed once per worker process (every example's grid lies on that lattice)."""
    from .hair.grid import Grid
    from .standard import load_standard

    head, _, sdf = load_standard(standard)
    grid = Grid.around(head.vertices, spacing, pad_mm=2 * spacing, symmetric_x=True,
                       align=align)
    return grid, head_inside(sdf, grid, head.vertices)


def _head_inside_on(grid, standard: str, align: int) -> np.ndarray:
    """:func:`head_inside` on ``grid`` (a grid of the database lattice), pasted from
    :func:`_head_lattice` instead of sampling the head's distance field again."""
    box, inside = _head_lattice(standard, float(grid.spacing), align)
    shift = np.rint((box.origin - grid.origin) / grid.spacing).astype(np.int64)
    out = np.zeros(grid.shape, dtype=bool)
    lo = np.maximum(shift, 0)
    hi = np.minimum(shift + box.dims, grid.dims)
    if np.all(hi > lo):
        src = tuple(slice(a - s, b - s) for a, b, s in zip(lo, hi, shift, strict=True))
        out[tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))] = inside[src]
    return out


def _build_example(folder: Path, example_file: str, example_id: int, standard: str,
                   spacing: float, samples: int, regrow: bool, coarse_factor: int,
                   band_mm: float) -> None:
    """One example's database files (runs in a worker process).

    The field lives on the example's own box of the database lattice (symmetric about
    x = 0, corners on multiples of ``coarse_factor x spacing``), so short styles cost little
    and every field can be pasted into the common grid without resampling.
    """
    from .hair.field import downsample_field, field_from_strands
    from .hair.grid import Grid
    from .npz import write_npz
    from .standard import load_standard
    from .strands import Strands
    from .timing import StageTimer
    from .usd_io import read_strands, write_strands

    t0 = time.time()
    timer = StageTimer()
    lap = timer.lap
    head, roots, sdf = load_standard(standard)
    hair = read_strands(example_file)
    grid = Grid.around(np.concatenate([hair.points, head.vertices]), spacing, pad_mm=10.0,
                       symmetric_x=True, align=coarse_factor)
    lap("read")
    inside = _head_inside_on(grid, standard, coarse_factor)
    lap("head")
    field = field_from_strands(hair.points, hair.counts, grid, head_inside=inside,
                               band_mm=band_mm, timings=timer.seconds)
    timer.restart()
    n_roots = roots.positions.shape[0]
    x, valid = (_regrown(hair, field, roots, sdf, samples) if regrow
                else _on_roots(hair, n_roots, samples))
    lap("regrowth" if regrow else "resample")
    coarse = downsample_field(field, coarse_factor)
    lap("preview")
    out = Strands.from_fixed(x, valid, primvars={
        "exampleId": np.full(n_roots, example_id, np.int32)})
    write_strands(out, folder / _PIECE_FILES["strands"], provenance={"example": example_id})
    write_npz(folder / _PIECE_FILES["field"], field.to_arrays())
    write_npz(folder / _PIECE_FILES["field_coarse"], coarse.to_arrays())
    lap("write")
    stats = {"valid_strands": int(valid.sum()), "regrown": bool(regrow),
             "occupied_voxels": int(field.occupancy.sum()), "seconds": time.time() - t0,
             "stages": timer.rounded()}
    (folder / "stats.json").write_text(json.dumps(stats))


def _regrown(hair, field, roots, sdf, samples: int):
    """(R, samples, 3) float32 strands grown from the standard roots through the example's
    field, at most 5 % longer than its longest strand, and their (R,) validity."""
    from .hair.grow import grow_strands
    from .hair.resample import strand_lengths

    lengths = strand_lengths(hair.points, hair.counts)
    grown = grow_strands(field, roots.positions, roots.normals, samples=samples,
                         sdf=sdf.sample, max_length_mm=min(1000.0, 1.05 * float(lengths.max())))
    return grown.points, grown.valid


def _on_roots(hair, n_roots: int, samples: int):
    """The example's own strands (already on the standard roots, ``rootIndex`` saying which)
    resampled to ``samples`` points: (R, samples, 3) float32 and (R,) validity."""
    from .hair.resample import resample_with_values

    pts, _ = resample_with_values(hair.points, hair.counts, samples)
    x = np.zeros((n_roots, samples, 3), np.float32)
    valid = np.zeros(n_roots, bool)
    index = hair.primvars.get("rootIndex", np.arange(hair.num_strands))
    x[index], valid[index] = pts, True
    return x, valid


def _write_coarse(out: Path, entries: list[dict], mirror: np.ndarray, params) -> None:
    """Every COARSE_STEP-th strand and sample (tip kept) of every example, mirrors too."""
    from .hair.grow import mirror_strands
    from .usd_io import read_strands

    strand_index = np.arange(0, params.root_count, COARSE_STEP)
    sample_index = np.unique(np.r_[np.arange(0, params.samples, COARSE_STEP),
                                   params.samples - 1])
    n = len(entries)
    total = n * (2 if params.mirror else 1)
    points = np.zeros((total, strand_index.size, sample_index.size, 3), np.float16)
    valid = np.zeros((total, strand_index.size), bool)
    for i, e in enumerate(entries):
        x, v = read_strands(out / e["strands"]).to_fixed(params.root_count)
        points[i] = x[strand_index][:, sample_index]
        valid[i] = v[strand_index]
        if params.mirror:
            xm, vm = mirror_strands(x, v, mirror)
            points[n + i] = xm[strand_index][:, sample_index]
            valid[n + i] = vm[strand_index]
    np.savez(out / "coarse.npz", points=points, valid=valid, root_index=strand_index,
             sample_index=sample_index)


def open_database(path: str | os.PathLike) -> Database:
    return Database(path)
