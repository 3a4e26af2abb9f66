"""Error types with the context a user needs: file, line, node and field.

The error policy: :class:`DataError` is the base of every error the user can fix (graph,
params, files, data). The CLI maps exactly those to exit code 2 and everything else escaping
a command to exit code 1, an internal failure. Modules that detect bad data derive their own
error class from :class:`DataError` (``ImageError``, ``StrokeError``, ...); a plain
``ValueError`` is a bug, not bad input. ``DataError`` is a ``ValueError`` so that code which
validates through numpy-style ``except ValueError`` keeps working.
"""

from __future__ import annotations


class DataError(ValueError):
    """A problem with user input, reported as one line: ``file:line: node 'n': field: message``."""

    def __init__(
        self,
        message: str,
        *,
        file: str | None = None,
        line: int | None = None,
        node: str | None = None,
        field: str | None = None,
    ) -> None:
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line
        self.node = node
        self.field = field

    def with_context(self, **context) -> DataError:
        """Fill in context fields that are still unknown (innermost context wins)."""
        for name, value in context.items():
            if getattr(self, name) is None and value is not None:
                setattr(self, name, value)
        return self

    def __str__(self) -> str:
        parts = []
        if self.file:
            parts.append(f"{self.file}:{self.line}" if self.line else str(self.file))
        if self.node:
            parts.append(f"node '{self.node}'")
        if self.field:
            parts.append(self.field)
        parts.append(" ".join(self.message.split()))
        return ": ".join(parts)


class GraphError(DataError):
    """The graph file is malformed or inconsistent."""


class ParamError(DataError):
    """A parameter value is of the wrong type, out of range or unknown."""


class NodeFailure(DataError):
    """A node rejected its inputs or data while cooking (bad data, not a bug)."""


class UserPathError(DataError):
    """An operating-system failure on a path the user chose (output or cache folder, an input
    file): missing, not a folder, read-only, disk full, an invalid name."""

    @classmethod
    def from_os_error(cls, exc: OSError, path, what: str = "") -> UserPathError:
        reason = exc.strerror or type(exc).__name__
        prefix = f"{what}: " if what else ""
        return cls(f"{prefix}{reason}", file=str(path))
