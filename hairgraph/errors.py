"""Error types with the context a user needs: file, line, node and field.

``BadInput`` covers everything the user can fix (graph, params, files, data) and maps to exit
code 2. Anything else escaping a command is an internal failure (exit code 1).
"""

from __future__ import annotations


class BadInput(Exception):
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

    def with_context(self, **context) -> BadInput:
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


class GraphError(BadInput):
    """The graph file is malformed or inconsistent."""


class ParamError(BadInput):
    """A parameter value is of the wrong type, out of range or unknown."""


class NodeFailure(BadInput):
    """A node rejected its inputs or data while cooking (bad data, not a bug)."""
