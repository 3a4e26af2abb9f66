"""Digests of every catalogue style's points, to check that refactors leave the styles unchanged.

Run ``.venv/bin/python tests/style_digests.py`` to (re)write ``tests/data/style_digests.json``
from the current code; ``tests/test_style_digests.py`` compares the code against that file.
Pass style names to regenerate only those (``... style_digests.py bob_chin afro``).
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

ROOTS = 400  # roots per style (the catalogue uses 10,000; this keeps the whole test short)
ROOT_SEED = 0
SAMPLES = 32  # points per strand
TOLERANCE_MM = 1e-3  # points are rounded to this before hashing
DIGESTS = Path(__file__).parent / "data" / "style_digests.json"


def setup():
    """Standard head, its SDF (2 mm grid, 40 mm pad), ``ROOTS`` roots (seed ``ROOT_SEED``)."""
    from hairgraph.hair.head import build_standard_head, head_sdf_grid
    from hairgraph.hair.roots import scalp_roots

    head = build_standard_head()
    sdf = head_sdf_grid(head, spacing_mm=2.0, pad_mm=40.0)
    roots = scalp_roots(head, count=ROOTS, seed=ROOT_SEED)
    return head, sdf, roots


def digest(points: np.ndarray, valid: np.ndarray) -> str:
    """sha256 of ``points (S, N, 3)`` (mm) rounded to ``TOLERANCE_MM``, and of ``valid (S,)``."""
    q = np.round(np.asarray(points, dtype=np.float64) / TOLERANCE_MM).astype(np.int64)
    h = hashlib.sha256(q.tobytes())
    h.update(np.asarray(valid, dtype=np.uint8).tobytes())
    return h.hexdigest()


def style_points(name: str, head, sdf, roots):
    """``(points, valid)`` of catalogue style ``name`` at ``SAMPLES`` points per strand."""
    from hairgraph.hair.styles import CATALOGUE, generate_style

    res = generate_style(CATALOGUE[name], head, roots, sdf, samples=SAMPLES)
    return res.points, res.valid


def compute(names=None) -> dict[str, str]:
    """Digest of each named catalogue style (all of them by default)."""
    from hairgraph.hair.styles import CATALOGUE

    head, sdf, roots = setup()
    return {n: digest(*style_points(n, head, sdf, roots)) for n in (names or list(CATALOGUE))}


def main(argv: list[str]) -> None:
    old = json.loads(DIGESTS.read_text())["styles"] if DIGESTS.exists() and argv else {}
    new = compute(argv or None)
    styles = {**old, **new}
    doc = {"roots": ROOTS, "root_seed": ROOT_SEED, "samples": SAMPLES,
           "tolerance_mm": TOLERANCE_MM, "styles": dict(sorted(styles.items()))}
    DIGESTS.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(new)} digests to {DIGESTS}")


if __name__ == "__main__":
    main(sys.argv[1:])
