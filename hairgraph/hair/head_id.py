"""Which head a camera was posed on, or a database was built on.

Retrieval projects the database's strands, which grow from the database's head, through the
photo's camera, which was posed by fitting a head to the photo. Both must be the same head,
so cameras and databases carry a :class:`HeadId`:

* hairgraph's built-in standard head is the digest ``"standard"`` (it is rebuilt from code,
  so a digest of its float geometry would cost a build and would tie the identity to the
  bits of one machine's arithmetic);
* a custom head (:mod:`hairgraph.custom_head`) is ``"sha256:<16 hex>"`` of its mesh as frame-H
  float32 millimetres and int32 triangles (:func:`mesh_digest`). A database stores the mesh
  it was built on (``head.usdc``) and a pose reads the same description, so both sides digest
  the same numbers, wherever the description file has since moved.

The name is for messages only (``"standard"``, or the description's folder and file name);
two ids are equal when their digests are.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import PurePath
from typing import Any

import numpy as np

from ..errors import DataError

#: The digest (and name) of hairgraph's built-in standard head.
STANDARD = "standard"
_DIGEST_CHARS = 16


@dataclass(frozen=True)
class HeadId:
    """A head's identity: ``digest`` (compared) and ``name`` (for messages only).

    Attributes
    ----------
    digest : ``"standard"`` or ``"sha256:<16 hex>"`` of the mesh (:func:`mesh_digest`).
    name : ``"standard"`` or where the custom head's description was (``studio/head.json``).
    """

    digest: str
    name: str = field(default=STANDARD, compare=False)

    @property
    def is_standard(self) -> bool:
        return self.digest == STANDARD

    def __str__(self) -> str:
        return STANDARD if self.is_standard else f"{self.name} ({self.digest})"

    def to_dict(self) -> dict[str, str]:
        return {"digest": self.digest, "name": self.name}

    @classmethod
    def from_dict(cls, d: Any, source: str = "head") -> HeadId:
        """Inverse of :meth:`to_dict`; a :class:`~hairgraph.errors.DataError` naming
        ``source`` and field ``head`` for anything else."""
        if not (isinstance(d, dict) and isinstance(d.get("digest"), str) and d["digest"]
                and isinstance(d.get("name", ""), str)):
            raise DataError(f"{source}: field 'head' must be {{\"digest\": str, \"name\": str}}")
        return cls(d["digest"], d.get("name") or d["digest"])


#: The built-in standard head.
STANDARD_HEAD = HeadId(STANDARD, STANDARD)


def mesh_digest(vertices: Any, faces: Any) -> str:
    """``"sha256:<16 hex>"`` of a head mesh.

    Parameters
    ----------
    vertices : (V, 3) float, mm, frame H (digested as float32).
    faces : (F, 3) int triangles (digested as int32).
    """
    v = np.ascontiguousarray(vertices, dtype=np.float32)
    f = np.ascontiguousarray(faces, dtype=np.int32)
    h = hashlib.sha256(f"{v.shape}{f.shape}".encode())
    h.update(v.tobytes())
    h.update(f.tobytes())
    return f"sha256:{h.hexdigest()[:_DIGEST_CHARS]}"


def custom_head_id(description: str | PurePath, vertices: Any, faces: Any) -> HeadId:
    """The :class:`HeadId` of a custom head read from the description file ``description``
    (its mesh: ``vertices`` (V, 3) float mm, ``faces`` (F, 3) int)."""
    parts = PurePath(description).parts[-2:]
    return HeadId(mesh_digest(vertices, faces), "/".join(parts))
