"""``.npz`` archives written with a chosen zlib level.

``np.savez_compressed`` always deflates at zlib's default level 6; on the database's fields
(int8 directions, bit-packed masks: long runs of zeros) level 1 writes in a third of the time
for files about 10 % larger. ``np.load`` reads either.
"""

from __future__ import annotations

import zipfile
from typing import IO

import numpy as np

#: zlib level of :func:`write_npz` (1: fastest; 6: ``np.savez_compressed``'s).
FAST = 1


def write_npz(file: str | IO[bytes], arrays: dict[str, np.ndarray], level: int = FAST) -> None:
    """Write ``arrays`` to ``file`` (a path or a binary file object) as a deflated ``.npz``."""
    with zipfile.ZipFile(file, "w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=level) as archive:
        for name, value in arrays.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
