"""The ``head`` param shared by every node that uses the standard head, and the identity of
the head it names (recorded by the cameras posed on it)."""

from hairgraph.params import Param


def head_param() -> Param:
    """Optional custom head description (the standard head when None)."""
    return Param("head", "path", default=None, optional=True, references=True,
                 doc="a custom head description (JSON: mesh, scalp, landmarks; see the "
                     "README); default: hairgraph's standard head")


def head_identity(path: str | None, head=None):
    """The :class:`~hairgraph.hair.head_id.HeadId` of the ``head`` param value ``path``.

    ``head`` is that head when the node has already loaded it (a
    :class:`~hairgraph.hair.head.StandardHead`); otherwise a custom head's description is
    read for its mesh (under a second; the built-in head is never built for its identity).
    """
    from hairgraph.hair.head_id import STANDARD_HEAD, custom_head_id

    if path is None:
        return STANDARD_HEAD
    if head is None:
        from hairgraph.custom_head import read_head_description

        head = read_head_description(path)
    return custom_head_id(path, head.vertices, head.faces)
