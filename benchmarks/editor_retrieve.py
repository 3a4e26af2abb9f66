"""Benchmark: per-stroke retrieval as the stroke editor runs it, on the real database.

Loads the editor's :class:`hairgraph.editor.matcher.StrokeMatcher` for
pipelines/single_view.yaml (the built-in procedural database at full scale, 164 examples of
10,000 strands x 100 samples, coarse copy 164 x 2,500 x 26; the photo's camera), exactly as
``hairgraph edit`` builds it (through the pipeline's cache: the database, camera and the
projected coarse copy are cooked or reused; the projected full-resolution examples are the
Retrieve node's memo pieces), then ranks realistic strokes, prepared as the Strokes node
prepares them (5 px): the pipeline's strokes SVG and strokes traced along projected strands
of random examples (root to 40-90 % of the strand, every 3rd sample, 1.5 px noise), and with
``--across`` straight strokes drawn across the hair (a strand's root to the middle of another
strand of the same example, 100-500 px: no strand follows them, the slow case).

Prints, per stroke, in milliseconds:

* ``cold``: the editor's own timing (``Match.seconds``) of the first ranking in this
  process, which loads (or, with ``--no-store``, projects) the full-resolution examples it
  refines the first time they are touched (with ``--warm-up``, after the editor's warm-up
  has opened them all: only their pages are then read the first time);
* ``warm``: the same ranking again (``rank_stroke``, the matcher's memo bypassed), the
  fastest of ``--repeat`` runs (the machine is shared: the fastest is the least disturbed);
* ``nearest``: NearestExample's Eq. 2 distances of the stroke to every example (the editor
  computes them once per new stroke when the graph has NearestExample, as this one has);
* ``prefer``: Retrieve's near-tie preference for NearestExample's choice over all strokes
  (the editor runs it on every unpinned stroke after each edit; memoised since the warm-up
  commit, uncached here);

then the median and max of each (and how many rankings pass the issue's 50 ms), the
matcher's load time, the peak RSS, and with ``--profile`` the top entries of a CPU profile
of the warm pass. ``--save FILE`` writes every result (example, strand, D) as JSON;
``--compare FILE`` reports whether they are identical to a saved run (D to float rounding,
1e-9 relative).

Plain script (no asserts):

    .venv/bin/python benchmarks/editor_retrieve.py [--traced 24] [--across 0] [--no-store]
        [--warm-up] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import resource
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
GRAPH = ROOT / "pipelines" / "single_view.yaml"


def load_matcher(graph: Path):
    """The editor's matcher for ``graph`` (cooking what it needs through the graph's cache),
    the Strokes node's spacing (px) and its strokes file."""
    from hairgraph.cook import Cooker
    from hairgraph.editor.graph_parts import find_parts
    from hairgraph.editor.loader import cook_upstream, node_context, read_output
    from hairgraph.editor.matcher import StrokeMatcher
    from hairgraph.graph import load_graph
    from hairgraph.progress import make_reporter

    g = load_graph(graph, {})
    parts = find_parts(g)
    cooker = Cooker(g, reporter=make_reporter("none"))
    cook_upstream(parts, cooker)
    db, camera = read_output(cooker, parts.database), read_output(cooker, parts.camera)
    ctx = node_context(cooker, parts.retrieve, {"database": db, "camera": camera},
                       ("database", "camera"))
    spacing = float(g.nodes[parts.strokes].params.get("spacing", 5.0))
    return StrokeMatcher(ctx), spacing, parts.strokes_path


def random_strokes(matcher, count: int, seed: int, draw) -> list[np.ndarray]:
    """``count`` raw strokes (k, 2) px, each ``draw(rng, strands (R, n, 3) mm, valid (R,))``
    on a random example (None: draw again), kept when inside the image."""
    rng = np.random.default_rng(seed)
    w, h = matcher.camera.image_size
    out = []
    while len(out) < count:
        uv = draw(rng, *matcher.strands(int(rng.integers(len(matcher.names)))))
        if uv is not None and np.isfinite(uv).all() and (uv.min(0) > 1).all() and (
                uv.max(0) < [w - 2, h - 2]).all():
            out.append(uv)
    return out


def traced_strokes(matcher, count: int, seed: int) -> list[np.ndarray]:
    """``count`` raw strokes (k, 2) px drawn along projected strands of random examples."""
    def draw(rng, x, valid):
        uv = matcher.camera.project(x[int(rng.choice(np.flatnonzero(valid)))])[0]
        uv = uv[: max(8, int(len(uv) * rng.uniform(0.4, 0.9)))][::3]
        return uv + rng.normal(0.0, 1.5, uv.shape)

    return random_strokes(matcher, count, seed, draw)


def across_strokes(matcher, count: int, seed: int) -> list[np.ndarray]:
    """``count`` raw straight strokes (k, 2) px drawn across the hair: from the projected root
    of a random strand to the projected middle of another strand of the same example, a point
    every 3 px (no strand follows them: the slow case of Eq. 1's search)."""
    def draw(rng, x, valid):
        a, b = rng.choice(np.flatnonzero(valid), 2, replace=False)
        p = matcher.camera.project(x[a][:1])[0][0]
        q = matcher.camera.project(x[b])[0][len(x[b]) // 2]
        length = float(np.linalg.norm(q - p))
        if not 100.0 <= length <= 500.0:
            return None
        return p + np.linspace(0.0, 1.0, int(length // 3) + 1)[:, None] * (q - p)

    return random_strokes(matcher, count, seed, draw)


def svg_strokes(path: Path | None, image_size) -> list[np.ndarray]:
    from hairgraph.hair.strokes import parse_svg_strokes

    if path is None or not path.is_file():
        return []
    return parse_svg_strokes(path.read_text(encoding="utf-8"), source=path.name,
                             image_size=image_size)


#: The issue's figures (ms): Retrieve per stroke, and stroke to preview.
RETRIEVE_MS, PREVIEW_MS = 50.0, 1500.0


def summary(name: str, ms: list[float], limit: float | None = None) -> str:
    """One line: the median and max of ``ms``, and with ``limit`` how many are over it."""
    a = np.asarray(ms)
    over = "" if limit is None else f"   over {limit:g} ms: {int(np.sum(a > limit))}"
    return (f"{name:8s} median {np.median(a):7.1f} ms   max {a.max():7.1f} ms   "
            f"(n = {len(a)}){over}")


def run(matcher, strokes: list[np.ndarray], repeat: int, profiling: bool):
    """Times (ms) per kept stroke ({"cold", "warm", "nearest", "prefer"}: lists), the results
    (ranked, preferred), NearestExample's distances (E,) per stroke, the kept strokes, and
    the profile of the warm pass (or None)."""
    from hairgraph.editor.matcher import StrokeRejected
    from hairgraph_nodes.nearest_example import example_distances
    from hairgraph_nodes.retrieve import prefer_near_tie, rank_stroke

    params, projected = matcher.params, matcher.projected
    cold, warm, prefer, results, kept = [], [], [], [], []
    near, distances = [], []
    for k, stroke in enumerate(strokes):
        try:
            found = matcher.match(stroke, None, k + 1)
        except StrokeRejected as exc:
            print(f"  stroke {k + 1}: rejected ({exc})")
            continue
        cold.append(1000 * found.seconds)
        kept.append(stroke)
        t = time.perf_counter()
        distances.append(example_distances(stroke, projected).tolist())
        near.append(1000 * (time.perf_counter() - t))
    profile = cProfile.Profile() if profiling else None
    for stroke in kept:
        best = np.inf
        for _ in range(max(1, repeat)):
            t = time.perf_counter()
            if profile:
                profile.enable()
            ranked = rank_stroke(stroke, projected, None, params)
            if profile:
                profile.disable()
            best = min(best, 1000 * (time.perf_counter() - t))
        warm.append(best)
        results.append(ranked)
    choice = matcher.nearest(kept)
    for k, (stroke, ranked) in enumerate(zip(kept, results, strict=True)):
        t = time.perf_counter()
        preferred = prefer_near_tie(list(ranked), stroke, projected, choice, params)
        prefer.append(1000 * (time.perf_counter() - t))
        results[k] = (ranked, preferred)
    return {"cold": cold, "warm": warm, "nearest": near, "prefer": prefer}, results, \
        distances, kept, profile


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--traced", type=int, default=24, help="strokes traced along strands")
    ap.add_argument("--across", type=int, default=0,
                    help="straight strokes drawn across the hair (after the traced ones)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--repeat", type=int, default=3, help="warm runs per stroke (fastest kept)")
    ap.add_argument("--no-store", action="store_true",
                    help="project full-resolution examples in memory (the first-ever cost) "
                         "instead of reading the cache's stored projections")
    ap.add_argument("--warm-up", action="store_true",
                    help="run the editor's warm-up (store and open every example's projection) "
                         "to its end before the strokes, as a session some seconds old has")
    ap.add_argument("--profile", action="store_true", help="CPU profile of the warm pass")
    ap.add_argument("--save", type=Path, help="write the results as JSON")
    ap.add_argument("--compare", type=Path, help="compare the results with a saved JSON")
    args = ap.parse_args(argv)

    from hairgraph.hair.strokes import prepare_strokes

    start = time.perf_counter()
    matcher, spacing, svg = load_matcher(GRAPH)
    print(f"matcher loaded in {time.perf_counter() - start:.2f} s: {len(matcher.names)} "
          f"examples, coarse copy {matcher.projected.uv.shape}")
    if args.no_store:
        from hairgraph.editor.matcher import FULL_CACHE

        matcher.projected.full_store, matcher.projected.full_cache = None, FULL_CACHE
    if args.warm_up:
        start = time.perf_counter()
        matcher.start_warm_up().join()
        print(f"warm-up done in {time.perf_counter() - start:.1f} s")
    raw = svg_strokes(svg, matcher.camera.image_size)
    raw += traced_strokes(matcher, args.traced, args.seed)
    raw += across_strokes(matcher, args.across, args.seed)
    strokes = prepare_strokes(raw, spacing_px=spacing, source="benchmark")
    drawn = len(strokes) - args.traced - args.across
    print(f"{len(strokes)} strokes ({drawn} from {svg.name if svg else '-'}, {args.traced} "
          f"traced, {args.across} across), {min(map(len, strokes))}-{max(map(len, strokes))} "
          "points")

    times, results, distances, kept, profile = run(matcher, strokes, args.repeat, args.profile)
    for k, (ranked, _) in enumerate(results):
        best = ranked[0]
        cols = "  ".join(f"{name} {ms[k]:6.1f}" for name, ms in times.items())
        print(f"  stroke {k + 1:2d}: {len(kept[k]):3d} pts  {cols} ms   "
              f"{matcher.names[best.example]} strand {best.strand} "
              f"D/m {best.distance / len(kept[k]):.2f} px")
    for name, ms in times.items():
        print(summary(name, ms, RETRIEVE_MS if name in ("cold", "warm") else None))
    print(f"peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")

    table = [[[c.example, c.strand, c.distance] for c in r] + [None] +
             [[c.example, c.strand, c.distance] for c in p] + [None] +
             [[e, -1, d] for e, d in enumerate(dist)]
             for (r, p), dist in zip(results, distances, strict=True)]
    if args.save:
        args.save.write_text(json.dumps(table))
    if args.compare:
        report_compare(table, json.loads(args.compare.read_text()))
    if profile:
        pstats.Stats(profile, stream=sys.stdout).sort_stats("tottime").print_stats(18)


def report_compare(table: list, saved: list) -> None:
    """Print whether ``table`` equals ``saved`` (examples and strands exactly, D to 1e-9)."""
    same = len(table) == len(saved)
    for k, (a, b) in enumerate(zip(table, saved, strict=False)):
        for x, y in zip(a, b, strict=False):
            if (x is None) != (y is None) or (x is not None and (
                    x[:2] != y[:2] or abs(x[2] - y[2]) > 1e-9 * max(1.0, abs(y[2])))):
                print(f"  stroke {k + 1}: {x} != {y}")
                same = False
        same &= len(a) == len(b)
    print("results identical to the saved run" if same else "RESULTS DIFFER from the saved run")


if __name__ == "__main__":
    main()
