"""Where the editor may write: a file inside the graph's folder, named relatively."""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from ..errors import DataError

#: Longest save path accepted (characters).
MAX_PATH_CHARS = 400


class PathRefused(DataError):
    """A save path outside the graph's folder, or not a plain relative ``.svg`` name."""


def confined_path(folder: Path, relative: str) -> Path:
    """``folder / relative`` when it names an ``.svg`` file inside ``folder``.

    Refused (:class:`PathRefused`): an empty, over-long or absolute path, a NUL byte or a
    backslash, a ``..`` part, a suffix other than ``.svg``, and any path that leaves
    ``folder`` once symbolic links are resolved (a linked sub-folder or a link as the file).
    """
    if not isinstance(relative, str) or not relative.strip() or len(relative) > MAX_PATH_CHARS:
        raise PathRefused("the path must be a non-empty relative file name", field="path")
    if "\0" in relative or "\\" in relative:
        raise PathRefused("the path must not contain NUL bytes or backslashes", field="path")
    rel = PurePosixPath(relative)
    if rel.is_absolute() or any(part == ".." for part in rel.parts):
        raise PathRefused(f"{relative!r} is outside the graph's folder: name a file inside "
                          "it, relative to it", field="path")
    if rel.suffix.lower() != ".svg":
        raise PathRefused(f"{relative!r}: strokes are saved as .svg", field="path")
    root = folder.resolve()
    target = root.joinpath(*rel.parts)
    if target.is_symlink() or not target.resolve().is_relative_to(root) or target.is_dir():
        raise PathRefused(f"{relative!r} leaves the graph's folder (a symbolic link) or is "
                          "a folder", field="path")
    return target
