"""The head of the nodes that use one: the ``head`` param, the identity of the head a param
names (recorded by the cameras posed on it), where a node gets the head mesh from, and the
checks that a graph gives one head (params.head or the database, and the camera on it).

Costs measured on the shared 2-core machine (CPU seconds): the built-in standard head takes
3.7 s to build, its 10k roots 1.1 s and its 2 mm SDF 2.3 s (the shared ``standard-geometry``
memo piece: 6.4 s cold, 0.03 s to load warm, of which the head 0.001 s); a database's
``head.usdc`` reads in 0.004 s and a custom head's description (24k triangles, OBJ) in 0.4 s.
"""

from hairgraph.errors import DataError, NodeFailure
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


def check_head_source(params: dict, inputs: dict) -> None:
    """For ``validate``: a node with both a ``head`` param and an optional ``database`` input
    takes its head from one of them; a :class:`DataError` on ``params.head`` when both are
    given."""
    if params.get("head") is not None and inputs.get("database") is not None:
        raise DataError("the head comes from the database input; give either params.head "
                        "or the database, not both", field="params.head")


def check_camera_head(camera, db, field: str = "inputs.camera") -> None:
    """Refuse a camera posed on another head than the one the database was built on.

    Frame H is the head's frame, so strands grown on the database's head only line up with
    the photo when ``camera`` (a :class:`~hairgraph.hair.camera.Camera`; one that records no
    head is on the standard head) was posed on that head (``Database.head_id()``). A
    :class:`NodeFailure` on ``field`` naming both heads otherwise. Reads at most the
    database's ``head.usdc`` (a custom head), never builds a head.
    """
    built_on = db.head_id()
    if camera.head != built_on:
        raise NodeFailure(f"the camera was posed on head '{camera.head}' but the database "
                          f"was built on head '{built_on}': pose the camera on the database's "
                          "head (the head param of HeadPose or ManualCamera)", field=field)


def head_mesh(ctx, db=None, head: str | None = None):
    """The head mesh hair grows around: ``(vertices (V, 3) float32 mm frame H, faces (F, 3)
    int32 triangles)``.

    With a database ``db``, the mesh it was built on as the database stores it
    (``Database.head_mesh()``, ``head.usdc``: no memo piece, nothing built). Without one,
    the ``head`` param's head (None: the built-in standard head) from the shared
    ``standard-geometry`` memo piece that HeadPose, HairMask and RenderPhoto use too (built
    there on first use: the standard head cannot be had on its own more cheaply, see the
    module docstring).
    """
    if db is not None:
        mesh = db.head_mesh()
        return mesh["points"], mesh["faces"]
    from hairgraph.standard import load_standard, standard_geometry

    standard, _, _ = load_standard(standard_geometry(ctx, head=head))
    return standard.vertices, standard.faces


def head_depth(ctx, camera):
    """(H, W) float32 depth buffer (camera depth, mm; inf where no head) of the head seen by
    ``camera``: the node's ``database`` input's head when it is connected, else its ``head``
    param's (:func:`head_mesh`)."""
    from hairgraph.hair.camera import head_depth_buffer

    vertices, faces = head_mesh(ctx, ctx.inputs.get("database"), ctx.params.get("head"))
    return head_depth_buffer(camera, vertices, faces)
