"""The ``Retrieval`` artifact: per stroke, the database example and strand that match it
(Eq. 1–2) and the next candidates (DESIGN §5): Retrieve's output, small enough to read and
diff, as JSON."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from . import ArtifactType
from ._files import read_json_document, write_json_document

__all__ = ["ARTIFACT", "Candidate", "Retrieval", "StrokeMatch"]


@dataclass(frozen=True)
class Candidate:
    """A runner-up for a stroke: an example, its best strand and Eq. 2's distance (px)."""

    example: str
    example_index: int
    strand: int
    distance_px: float


@dataclass(frozen=True)
class StrokeMatch:
    """The retrieval of one stroke.

    Attributes
    ----------
    stroke : 0-based stroke index.
    example, example_index, mirrored : the chosen example (name, database index, whether it
        is the mirror image of an original).
    strand : the chosen strand's standard root index (full resolution).
    distance_px : Eq. 1, D(U, S) summed over the stroke's points (px).
    mean_distance_px : D / m, the mean distance per stroke point (px).
    pinned : the example was forced by the user (``pin``).
    candidates : the next examples, best first.
    """

    stroke: int
    example: str
    example_index: int
    mirrored: bool
    strand: int
    distance_px: float
    mean_distance_px: float
    pinned: bool = False
    candidates: list[Candidate] = field(default_factory=list)


@dataclass(frozen=True)
class Retrieval:
    """Every stroke's match, in stroke order."""

    matches: list[StrokeMatch]

    def __len__(self) -> int:
        return len(self.matches)


def _write(value: Retrieval, path: Path, provenance: dict) -> None:
    write_json_document(path, {"strokes": [asdict(m) for m in value.matches]}, provenance)


def _read(path: Path, overrides: list[Path]) -> Retrieval:
    doc = read_json_document(path)
    matches = []
    for m in doc["strokes"]:
        candidates = [Candidate(**c) for c in m.pop("candidates", [])]
        matches.append(StrokeMatch(**m, candidates=candidates))
    return Retrieval(matches)


ARTIFACT = ArtifactType(
    "Retrieval", 1, ".json", _write, _read,
    doc="per stroke the chosen example (name, index, mirrored), strand, D and D/m (px) and "
        "the next candidates (JSON)")
