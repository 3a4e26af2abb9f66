"""Synthetic strand sets with known answers, shared by the field, growth and database tests."""

import numpy as np

RISE = 0.3  # helical flow: unit tangent of circles about the y axis plus a constant rise


def helix_flow(p: np.ndarray) -> np.ndarray:
    """Unit analytic flow (-z/r, RISE, x/r) / sqrt(1 + RISE^2) at points (..., 3)."""
    r = np.hypot(p[..., 0], p[..., 2])
    v = np.stack([-p[..., 2] / r, np.full_like(r, RISE), p[..., 0] / r], axis=-1)
    return v / np.sqrt(1 + RISE**2)


def helix_strands(n: int, samples: int = 100, length: float = 100.0, seed: int = 0):
    """Strands that follow helix_flow exactly: helices about the y axis, r in [30, 60] mm."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.uniform(30.0**2, 60.0**2, n))[:, None]
    phi0 = rng.uniform(0, 2 * np.pi, n)[:, None]
    y0 = rng.uniform(-35.0, 5.0, n)[:, None]
    dphi = np.linspace(0.0, length, samples)[None, :] / (r * np.sqrt(1 + RISE**2))
    x, z = r * np.cos(phi0 + dphi), r * np.sin(phi0 + dphi)
    return np.stack([x, y0 + RISE * r * dphi, z], axis=-1).astype(np.float32)


def drooping(roots, side: float, length: float = 120.0, n: int = 40) -> np.ndarray:
    """(R, n, 3) float32 mm: strands leaving each root along its normal, bending down and
    toward +x * side (``roots``: positions and normals, e.g. a ScalpRoots)."""
    t = np.linspace(0.0, 1.0, n)[None, :, None]
    pos, nor = roots.positions[:, None, :], roots.normals[:, None, :]
    drift = np.array([side, -1.0, 0.0]) / np.hypot(side, 1.0)
    return (pos + length * (t * 0.3 * nor + t**2 * 0.7 * drift)
            + 2.0 * t * nor).astype(np.float32)


def drooping_database(tmp, roots_count: int, sides=(0.0, 0.8), samples: int = 40,
                      length: float = 120.0, n: int = 40):
    """A small database built from drooping examples ``down`` and ``swept_left`` (4 mm grid,
    mirrors included, no contact sheet) in ``tmp``.

    Returns ``(database, examples, roots, ctx, params)``; ``ctx`` stores its memo pieces in
    ``tmp / "cache"``.
    """
    from hairgraph.cache import Cache
    from hairgraph.database import BuildParams, build_database
    from hairgraph.examples import ExampleSetWriter
    from hairgraph.node import Context
    from hairgraph.standard import load_standard, standard_geometry
    from hairgraph.strands import Strands

    ctx = Context(node="db", inputs={}, params={}, workdir=tmp / "work",
                  memo_store=Cache(tmp / "cache").memo_store(),
                  memo_prefix={"type": "test", "version": 1})
    ctx.workdir.mkdir()
    _, roots, _ = load_standard(standard_geometry(ctx, roots_count, 0))
    writer = ExampleSetWriter(tmp / "examples")
    for name, side in zip(("down", "swept_left"), sides, strict=True):
        x = drooping(roots, side, length=length, n=n)
        writer.add(name, Strands.from_fixed(x), source={"test": name}, on_standard_roots=True)
    examples = writer.close()
    params = BuildParams(grid_mm=4.0, root_count=roots_count, samples=samples, workers=1,
                         contact_sheet=False)
    return build_database(examples, tmp / "database", params, ctx), examples, roots, ctx, params
