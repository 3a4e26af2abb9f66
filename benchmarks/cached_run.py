"""A fully cached ``hairgraph run pipelines/single_view.yaml``: wall seconds, and where they go.

Issue 8's target: a fully cached run in at most 1 s. Every case runs in fresh interpreters
(what a user waits for): the wall time of the command itself (``python -m hairgraph.cli
run ...``, median of ``--repeat`` runs), then one instrumented run split into phases:

- ``startup``: the bare interpreter (``python -c pass``);
- ``engine``: importing the CLI and the cook engine;
- ``load``: loading and checking the graph (building the node and artifact registries
  imports every node and artifact module; YAML; the schema; params);
- ``keys``: keys (digests of the files path params name) and cache lookups, every node;
- ``write``: the run folder (outputs placed, review stage ``hair.usda``, ``cook.json``);
- ``imports``: of all that, seconds spent importing modules (``-X importtime``, a run of
  its own), and the heavy libraries the run imported.

Cases: the built-in database (``database=builtin:procedural``) and the same database given
as a folder (``-p database=DIR``: a 1.3 GB folder, keyed on the digests of its files, which
``<cache>/digests`` keeps between runs); each into the folder of the previous run (``same
out``, the usual re-run) and into a new folder (``new out``: every output copied, the review
stage written). The cache must hold every node's entry: a first run that cooks is reported
and not timed.

    python benchmarks/cached_run.py [--cache /tmp/sv_cache] [--database DIR] [--repeat 5]

``PYTHONDONTWRITEBYTECODE=1`` (set on the shared machine) makes every run compile
hairgraph's own modules from source (~0.1 s); ``--pycache DIR`` keeps their bytecode under
``DIR`` (``PYTHONPYCACHEPREFIX``), as an installed package would have it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
GRAPH = REPO / "pipelines" / "single_view.yaml"
HEAVY = ("scipy", "numba", "cv2", "OpenImageIO", "pxr", "pyvista", "ortools", "sklearn",
         "skimage", "jsonschema", "psutil", "yaml", "numpy")


def _phases(graph: str, out: str, cache: str, params: list[str]) -> None:
    """The instrumented run (in a child process): prints the phases as JSON."""
    t0 = time.perf_counter()
    from hairgraph.cli import _parse_params  # noqa: F401  (what the CLI imports first)
    from hairgraph.cook import Cooker
    from hairgraph.graph import load_graph

    t1 = time.perf_counter()
    loaded = load_graph(Path(graph), dict(p.split("=", 1) for p in params))
    t2 = time.perf_counter()
    cooker = Cooker(loaded, cache_dir=Path(cache))
    fill = cooker._fill_run_folder
    spent = {}

    def timed_fill(*args, **kwargs):
        start = time.perf_counter()
        fill(*args, **kwargs)
        spent["write"] = time.perf_counter() - start

    cooker._fill_run_folder = timed_fill
    results = cooker.run(Path(out))
    t3 = time.perf_counter()
    print(json.dumps({
        "engine": t1 - t0, "load": t2 - t1, "keys": t3 - t2 - spent["write"],
        "write": spent["write"], "cooked": sum(r.status == "cooked" for r in results),
        "heavy": [m for m in HEAVY if m in sys.modules]}))


def _python(args: list[str], env: dict, importtime: bool = False):
    cmd = [sys.executable] + (["-X", "importtime"] if importtime else []) + args
    start = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env=env)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"failed: {' '.join(cmd)}\n{done.stderr[-2000:]}")
    return wall, done


def _import_seconds(stderr: str) -> float:
    """Sum of the top-level cumulative times in ``-X importtime`` output (every import,
    lazy ones included, counted once)."""
    total = 0
    for line in stderr.splitlines():
        if not line.startswith("import time:") or "self [us]" in line:
            continue
        _, cumulative, name = line[len("import time:"):].split("|")
        if not name.startswith("  "):  # depth 0: one space after the bar
            total += int(cumulative)
    return total / 1e6


def _case(label: str, params: list[str], out: Path, fresh: bool, args, env) -> dict:
    run = ["-m", "hairgraph.cli", "run", "--progress", "none", str(GRAPH), "-o", str(out),
           "--cache", str(args.cache)] + [x for p in params for x in ("-p", p)]
    walls = []
    for _ in range(args.repeat):
        if fresh:
            _clear(out)
        walls.append(_python(run, env)[0])
    report = json.loads((out / "cook.json").read_text())
    if report["cooked"]:
        raise SystemExit(f"{label}: {report['cooked']} nodes cooked; not a cached run")
    if fresh:
        _clear(out)
    phase_args = [__file__, "--child", str(GRAPH), str(out), str(args.cache), *params]
    phases = json.loads(_python(phase_args, env)[1].stdout)
    if fresh:
        _clear(out)
    phases["imports"] = _import_seconds(_python(phase_args, env, importtime=True)[1].stderr)
    phases["wall"] = statistics.median(walls)
    phases["wall_min"] = min(walls)
    return phases


def _clear(folder: Path) -> None:
    import shutil

    shutil.rmtree(folder, ignore_errors=True)


def _find_database(cache: Path) -> Path | None:
    found = sorted(cache.glob("entries/*/*/database/database.json"))
    return found[0].parent if found else None


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        _phases(*sys.argv[2:5], sys.argv[5:])
        return 0
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("/tmp/sv_cache"),
                        help="a cache holding every node of single_view (default /tmp/sv_cache)")
    parser.add_argument("--database", type=Path, default=None,
                        help="the built database folder (default: the one in the cache)")
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per case")
    parser.add_argument("--pycache", type=Path, default=None,
                        help="keep bytecode under this folder (PYTHONPYCACHEPREFIX)")
    args = parser.parse_args()
    env = dict(os.environ)
    if args.pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(args.pycache)
    database = args.database or _find_database(args.cache)
    cases = [("builtin", [])]
    if database is not None:
        cases.append(("folder", [f"database={database}"]))
    else:
        print(f"no built database in {args.cache}: the folder case is skipped")
    startup = statistics.median(_python(["-c", "pass"], env)[0] for _ in range(args.repeat))
    work = Path(tempfile.mkdtemp(prefix="hairgraph-cached-run-"))
    print(f"interpreter startup {startup:.3f} s (median of {args.repeat}); cache {args.cache}")
    print(f"{'case':<18} {'wall':>6} {'min':>6} | {'engine':>6} {'load':>6} {'keys':>6} "
          f"{'write':>6} | {'imports':>7}  heavy modules imported")
    for name, params in cases:
        out = work / name
        _python(["-m", "hairgraph.cli", "run", "--progress", "none", str(GRAPH), "-o",
                 str(out), "--cache", str(args.cache)]
                + [x for p in params for x in ("-p", p)], env)  # warm: digests, out folder
        for fresh in (False, True):
            label = f"{name}, {'new' if fresh else 'same'} out"
            r = _case(label, params, out if not fresh else work / f"{name}-new", fresh, args,
                      env)
            print(f"{label:<18} {r['wall']:6.2f} {r['wall_min']:6.2f} | {r['engine']:6.2f} "
                  f"{r['load']:6.2f} {r['keys']:6.2f} {r['write']:6.2f} | {r['imports']:7.2f}"
                  f"  {', '.join(r['heavy'])}")
    _clear(work)
    return 0


if __name__ == "__main__":
    sys.exit(main())
