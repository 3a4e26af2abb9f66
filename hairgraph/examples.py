"""Example sets: the hairstyles a database is built from (the ``Examples`` artifact).

An example set is a folder holding one strand layer per example (``<name>.usdc``, mm, frame H
of the standard head) and ``examples.json``, an index with each example's name, file, source
(generator params and seed, or the file it was read from), whether its strands already grow
from the standard roots, and its bounding box.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .atomic import atomic_write_text
from .errors import DataError
from .strands import Strands

INDEX = "examples.json"
FORMAT = 1
_SAFE = re.compile(r"[^A-Za-z0-9_.-]+")


class ExampleSetError(DataError):
    """An example set folder is missing, incomplete or of an unknown version."""


def safe_name(name: str) -> str:
    """A file-name-safe version of an example name."""
    return _SAFE.sub("_", name).strip("._") or "example"


@dataclass
class ExampleSet:
    """An example set on disk; strands are read on demand, one example at a time."""

    folder: Path
    entries: list[dict] = field(default_factory=list)

    @classmethod
    def open(cls, folder: str | Path) -> ExampleSet:
        folder = Path(folder)
        try:
            index = json.loads((folder / INDEX).read_text())
        except FileNotFoundError:
            raise ExampleSetError(f"{folder}: not an example set (no {INDEX})") from None
        except ValueError as exc:
            raise ExampleSetError(f"{folder / INDEX}: unreadable index: {exc}") from None
        if index.get("format") != FORMAT:
            raise ExampleSetError(f"{folder / INDEX}: unknown example-set format "
                                  f"{index.get('format')!r} (this hairgraph reads {FORMAT})")
        return cls(folder=folder, entries=list(index["examples"]))

    def __len__(self) -> int:
        return len(self.entries)

    @property
    def names(self) -> list[str]:
        return [e["name"] for e in self.entries]

    def path(self, i: int) -> Path:
        return self.folder / self.entries[i]["file"]

    def strands(self, i: int) -> Strands:
        from .usd_io import read_strands

        return read_strands(self.path(i))

    def without(self, names) -> ExampleSet:
        """This set without the examples ``names`` (a held-out split); ExampleSetError,
        field ``params.exclude``, naming any the set does not hold."""
        names = set(names)
        unknown = sorted(names - set(self.names))
        if unknown:
            raise ExampleSetError(f"cannot exclude {', '.join(unknown)}: not in the example "
                                  f"set (it has {', '.join(self.names)})",
                                  field="params.exclude")
        kept = [e for e in self.entries if e["name"] not in names]
        if not kept:
            raise ExampleSetError("every example is excluded: nothing left to build from",
                                  field="params.exclude")
        return ExampleSet(self.folder, kept)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo (3,), hi (3,)) mm over all examples, from the index."""
        lo = np.min([e["bounds"][0] for e in self.entries], axis=0)
        hi = np.max([e["bounds"][1] for e in self.entries], axis=0)
        return lo, hi


class ExampleSetWriter:
    """Adds examples to a new example set folder; :meth:`close` writes the index last."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.entries: list[dict] = []

    def add(self, name: str, strands: Strands | Path, source: dict,
            on_standard_roots: bool, standard: str | None = None) -> None:
        """Add one example: ``strands`` in frame H mm, or an already written layer to link.
        ``on_standard_roots``: grown from a standard root set, ``standard`` (the name of its
        :func:`~hairgraph.standard.standard_geometry` folder) which one."""
        if name in {e["name"] for e in self.entries}:
            raise ExampleSetError(f"two examples are named {name!r}")
        filename = f"{safe_name(name)}.usdc"
        dest = self.folder / filename
        if isinstance(strands, Path):
            _link_or_copy(strands, dest)
            from .usd_io import read_strands

            strands = read_strands(dest)
        else:
            from .usd_io import write_strands

            write_strands(strands, dest, provenance={"example": name, "source": source})
        from .hair.grid import point_bounds

        pts = strands.points
        self.entries.append({
            "name": name, "file": filename, "source": source,
            "on_standard_roots": bool(on_standard_roots),
            **({"standard": standard} if standard is not None else {}),
            "strands": strands.num_strands, "points": strands.num_points,
            "bounds": [b.tolist() for b in point_bounds(pts)] if len(pts)
            else [[0.0] * 3, [0.0] * 3],
        })

    def close(self) -> ExampleSet:
        atomic_write_text(self.folder / INDEX, json.dumps(
            {"format": FORMAT, "examples": self.entries}, indent=1))
        return ExampleSet(self.folder, list(self.entries))


def _link_or_copy(src: Path, dest: Path) -> None:
    """Hard-link ``src`` (an immutable cache file) to ``dest``, or copy across devices."""
    import os
    import shutil

    if dest.exists():
        dest.unlink()
    try:
        os.link(src, dest)
    except OSError:
        shutil.copyfile(src, dest)


def catalogue_source_files() -> list[Path]:
    """The source of the procedural style catalogue (``hairgraph/hair/styles/``): a node that
    grows catalogue styles declares these as its data files, so editing a style re-cooks."""
    from .hair import styles

    return sorted(Path(styles.__file__).parent.glob("*.py"))


def generate_examples(ctx, folder: Path, names: list[str], root_count: int = 10000,
                      root_seed: int = 0, samples: int = 100, workers: int = 2,
                      head: str | None = None) -> ExampleSet:
    """Grow the named catalogue styles from the standard roots into an example set.

    Each style is one stored piece (``ctx.memo_map``), grown in ``workers`` processes.
    """
    from .cache import digest_tree
    from .hair.styles import CATALOGUE
    from .standard import STANDARD_VERSION, standard_geometry

    unknown = [n for n in names if n not in CATALOGUE]
    if unknown:
        raise ExampleSetError(f"unknown styles {', '.join(unknown)} (the catalogue has: "
                              f"{', '.join(sorted(CATALOGUE))})")
    standard = standard_geometry(ctx, root_count, root_seed, head)
    source = digest_tree(catalogue_source_files())
    pieces = []
    for name in names:
        params = dataclasses.asdict(CATALOGUE[name])
        parts = {"piece": "style", "style": name, "params": params, "samples": samples,
                 "catalogue": source,
                 "standard": [STANDARD_VERSION, root_count, root_seed, standard.name]}
        pieces.append((parts, (name, str(standard), samples)))
    folders = ctx.memo_map(pieces, _generate_style, workers=workers, label="style")
    writer = ExampleSetWriter(folder)
    for name, piece in zip(names, folders, strict=True):
        meta = json.loads((piece / "style.json").read_text())
        writer.add(name, piece / "strands.usdc", source={"style": name, **meta},
                   on_standard_roots=True, standard=standard.name)
    return writer.close()


@functools.lru_cache(maxsize=2)
def _standard(folder: str):
    """``load_standard(folder)``, once per worker process: a stored standard folder never
    changes, and its SDF grid keeps the gradient table the style growth builds on first use
    (~0.1 s a style otherwise)."""
    from .standard import load_standard

    return load_standard(folder)


def _generate_style(folder: Path, name: str, standard: str, samples: int) -> None:
    """Grow one catalogue style (runs in a worker process)."""
    from .hair.styles import CATALOGUE, generate_style
    from .usd_io import write_strands

    head, roots, sdf = _standard(standard)
    style = generate_style(CATALOGUE[name], head, roots, sdf, samples=samples)
    meta = {"params": style.params, "seed": style.params.get("seed")}
    hair = Strands.from_fixed(style.points, style.valid,
                              metadata={"style": name, "params": style.params})
    write_strands(hair, folder / "strands.usdc", provenance={"style": name})
    (folder / "style.json").write_text(json.dumps(meta, default=str))
