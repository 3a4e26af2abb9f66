"""The ``head`` param shared by every node that uses the standard head."""

from hairgraph.params import Param


def head_param() -> Param:
    """Optional custom head description (the standard head when None)."""
    return Param("head", "path", default=None, optional=True, references=True,
                 doc="a custom head description (JSON: mesh, scalp, landmarks; see the "
                     "README); default: hairgraph's standard head")
