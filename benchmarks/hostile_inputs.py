"""Wall time and peak memory of the hostile inputs (F4, F6-F10) through the public CLI.

Run: ``python benchmarks/hostile_inputs.py [--repeat 3] [--keep DIR]``. Builds each hostile
input in a temporary folder, runs one ``hairgraph`` process per case and prints a table: the
exit code (``!`` when not the expected one), the wall seconds (best of ``--repeat``,
interpreter start-up included: see the ``baseline`` row), the peak resident memory of that
process (``os.wait4``'s ``ru_maxrss``) and the first line of its stderr. The tests
(tests/test_*_hostile.py, test_yaml_limits.py, test_limits.py) check that each input is
refused before the expensive work; this script measures how long the refusal takes. Target:
every refusal within a few seconds and a few hundred MB of the baseline, on a 2-core machine.
The Retrieve case (tests/test_retrieve_node.py) first builds a small database once, untimed.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CLI = [sys.executable, "-m", "hairgraph.cli"]

STROKES_GRAPH = """hairgraph: 1
params:
  s: {type: path, default: s.json}
nodes:
  strokes: {type: Strokes, params: {path: "${s}"}}
"""
SVG = '<svg xmlns="http://www.w3.org/2000/svg" width="512" height="512">{}</svg>'
IMAGE = {"width": 512, "height": 512}


# ------------------------------------------------------------------------------ builders


def _write(path: Path, content: str | bytes) -> Path:
    if isinstance(content, bytes):
        path.write_bytes(content)
    else:
        path.write_text(content)
    return path


def _run_strokes(root: Path, name: str, content: str | bytes) -> list[str]:
    """``hairgraph run`` of a one-node Strokes graph on the strokes file ``name``."""
    f = _write(root / name, content)
    graph = _write(root / f"{f.stem}_graph.yaml", STROKES_GRAPH)
    return ["run", "--progress", "none", str(graph), "-p", f"s={f}",
            "-o", str(root / f"{f.stem}_out"), "--cache", str(root / f"{f.stem}_cache")]


def _check(root: Path, name: str, text: str) -> list[str]:
    return ["check", str(_write(root / name, text))]


def build_baseline(root: Path) -> list[str]:
    """A small valid graph: the cost of starting the CLI."""
    return _check(root, "baseline.yaml", "hairgraph: 1\nnodes:\n"
                  "  tuft: {type: GenerateCurves, params: {count: 10, points: 8}}\n")


def build_f4_hair_billion(root: Path) -> list[str]:
    """A 128-byte Cem Yuksel .hair header claiming 10^9 strands (points array only)."""
    header = struct.pack("<4s4I5f88s", b"HAIR", 10**9, 0, 2, 0, 1.0, 0.0, 0.0, 0.0, 0.0, b"")
    assert len(header) == 128
    src = _write(root / "billion.hair", header)
    return ["convert", str(src), str(root / "billion.usdc")]


def build_f6_json_coordinate(root: Path) -> list[str]:
    doc = {"image": IMAGE, "strokes": [{"points": [[10, 10], [1e12, 5]]}]}
    return _run_strokes(root, "big.json", json.dumps(doc))


def _cubics(n: int, lo: float, hi: float, seed: int) -> str:
    rng = random.Random(seed)
    return " ".join("C " + " ".join(f"{rng.uniform(lo, hi):g}" for _ in range(6))
                    for _ in range(n))


def build_f6_svg_huge_cubics(root: Path) -> list[str]:
    """One path of 2,000 cubics with control points up to 10^12 px."""
    d = "M 0 0 " + _cubics(2000, -1e12, 1e12, seed=0)
    return _run_strokes(root, "cubics.svg", SVG.format(f'<path id="p" d="{d}"/>'))


def build_f6_svg_wild_cubics(root: Path) -> list[str]:
    """2,000 wild cubics inside the allowed margin: accepted, bounded by the point budget."""
    d = "M 0 0 " + _cubics(2000, -1000, 1500, seed=1)
    return _run_strokes(root, "wild.svg", SVG.format(f'<path d="{d}"/>'))


def build_f7_huge_image(root: Path) -> list[str]:
    doc = {"image": {"width": 100000, "height": 100000}, "strokes": [[[0, 0], [10, 5]]]}
    return _run_strokes(root, "huge.json", json.dumps(doc))


def build_f8_million_strokes(root: Path) -> list[str]:
    text = ('{"image": {"width": 512, "height": 512}, "strokes": ['
            + ",".join(["[[0,0],[1,1]]"] * 10**6) + "]}")
    return _run_strokes(root, "million.json", text)


def build_f8_at_the_cap(root: Path) -> list[str]:
    """10,000 random two-point strokes (the limit): accepted, cooked and written."""
    rng = random.Random(0)
    strokes = [{"points": [[round(rng.uniform(0, 500), 1) for _ in range(2)] for _ in range(2)]}
               for _ in range(10_000)]
    return _run_strokes(root, "cap.json", json.dumps({"image": IMAGE, "strokes": strokes}))


def build_f9_yaml_bomb(root: Path) -> list[str]:
    """The 9-level, width-9 sequence alias bomb (9**9 values) as a node param."""
    ind = "        "
    lines = [f"{ind}a0: &a0 [" + ", ".join(["x"] * 9) + "]"]
    lines += [f"{ind}a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    text = "\n".join(["hairgraph: 1", "nodes:", "  ex:", "    type: LoadExample",
                      "    params:", "      path: x.usda", "      rotate:", *lines,
                      "        value: *a8"]) + "\n"
    return _check(root, "bomb.yaml", text)


def build_f10_generate_curves(root: Path) -> list[str]:
    return _check(root, "curves.yaml", "hairgraph: 1\nnodes:\n  tuft: {type: GenerateCurves, "
                  "params: {count: 1000000, points: 10000}}\n")


def build_f10_run_resample_budget(root: Path) -> list[str]:
    """Cooks a 10,000 x 10 tuft, then Resample to 10,000 samples is over a 0.1 GiB budget
    (run with HAIRGRAPH_MEMORY_LIMIT_GB=0.1)."""
    graph = _write(root / "resample.yaml", "hairgraph: 1\nnodes:\n"
                   "  tuft: {type: GenerateCurves, params: {count: 10000, points: 10}}\n"
                   "  r: {type: Resample, inputs: {hair: tuft.hair}, params: {samples: 10000}}\n")
    return ["run", str(graph), "-o", str(root / "resample_out"), "--cache",
            str(root / "resample_cache"), "--progress", "none"]


DATABASE_GRAPH = """hairgraph: 1
nodes:
  ex: {type: GenerateExamples, params: {styles: bob_chin, roots: 400, samples: 16, workers: 1}}
  db:
    type: BuildDatabase
    inputs: {examples: ex}
    params: {roots: 400, samples: 16, grid: 8.0, preview_factor: 2, workers: 1,
             contact_sheet: false}
"""
OTHER_HEAD_GRAPH = """hairgraph: 1
nodes:
  db: {{type: OpenDatabase, params: {{path: {db}}}}}
  cam: {{type: ManualCamera, params: {{width: 256, height: 256, head: {head}}}}}
  strokes: {{type: Strokes, params: {{path: {strokes}}}}}
  ret: {{type: Retrieve, inputs: {{database: db, camera: cam, strokes: strokes}}}}
"""


def _small_database(root: Path) -> Path:
    """A small database on the standard head, built once under ``root`` (not timed)."""
    db = root / "shared_database" / "out" / "db.database"
    if not db.is_dir():
        graph = _write(root / "shared_database.yaml", DATABASE_GRAPH)
        subprocess.run(CLI + ["run", "--progress", "none", str(graph), "-o", str(db.parent),
                              "--cache", str(root / "shared_database" / "cache")],
                       check=True, stdout=subprocess.DEVNULL)
    return db


def build_retrieve_other_head(root: Path) -> list[str]:
    """Retrieve with a camera posed on a custom head (the database's head, 10 % larger: its
    head.usdc with the scalp face set and the landmarks it records) and a database built on
    the standard head."""
    from hairgraph.usd_io import read_mesh

    db = _small_database(root.parent)
    studio = root / "studio"
    studio.mkdir()
    _write(studio / "head.usdc", (db / "head.usdc").read_bytes())
    mesh = read_mesh(studio / "head.usdc")
    _write(studio / "landmarks.json", json.dumps(mesh["metadata"]["landmarks"]))
    head = _write(studio / "head.json", json.dumps(
        {"mesh": "head.usdc", "scalp": "scalp", "landmarks": "landmarks.json", "scale": 1.1}))
    strokes = _write(root / "s.json", json.dumps(
        {"image": {"width": 256, "height": 256}, "strokes": [[[120, 40], [125, 90]]]}))
    graph = _write(root / "other_head.yaml",
                   OTHER_HEAD_GRAPH.format(db=db, head=head, strokes=strokes))
    return ["run", "--progress", "none", str(graph), "-o", str(root / "out"), "--cache",
            str(root / "cache")]


#: (case, builder, expected exit code, extra environment)
CASES = [
    ("baseline: check a 1-node graph", build_baseline, 0, {}),
    ("F4 .hair 128 B claims 1e9 strands (convert)", build_f4_hair_billion, 2, {}),
    ("F6 JSON stroke coordinate 1e12", build_f6_json_coordinate, 2, {}),
    ("F6 SVG path of 2,000 huge cubics", build_f6_svg_huge_cubics, 2, {}),
    ("F6 SVG 2,000 wild cubics in bounds", build_f6_svg_wild_cubics, 0, {}),
    ("F7 JSON image 100000x100000", build_f7_huge_image, 2, {}),
    ("F8 JSON 10^6 two-point strokes", build_f8_million_strokes, 2, {}),
    ("F8 JSON 10,000 strokes (the cap)", build_f8_at_the_cap, 0, {}),
    ("F9 YAML 9-level alias bomb (check)", build_f9_yaml_bomb, 2, {}),
    ("F10 GenerateCurves 1e6 x 1e4 (check)", build_f10_generate_curves, 2, {}),
    ("F10 Resample 1e4 x 1e4, 0.1 GiB budget (run)", build_f10_run_resample_budget, 2,
     {"HAIRGRAPH_MEMORY_LIMIT_GB": "0.1"}),
    ("Retrieve: camera on another head than the database", build_retrieve_other_head, 2, {}),
]


# ------------------------------------------------------------------------------- running


def run_case(args: list[str], env: dict[str, str], err_path: Path) -> tuple[int, float, float]:
    """One CLI process: (exit code, wall seconds, peak RSS MB of that process)."""
    with open(err_path, "wb") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(CLI + args, stdout=subprocess.DEVNULL, stderr=err,
                                env={**os.environ, **env})
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, wall, usage.ru_maxrss / 1024  # ru_maxrss: KiB on Linux


def first_line(path: Path, width: int = 120) -> str:
    """The first line of the stderr file ``path``, without its folder's path, shortened."""
    lines = path.read_text(errors="replace").splitlines()
    line = lines[0].replace(str(path.parent) + os.sep, "") if lines else ""
    return line if len(line) <= width else line[: width - 3] + "..."


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (best wall time)")
    parser.add_argument("--keep", type=Path, default=None, help="build the inputs here, keep")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        root.mkdir(parents=True, exist_ok=True)
        rows = []
        for i, (case, build, expected, env) in enumerate(CASES):
            runs = []
            for r in range(args.repeat):  # a fresh folder (and cache) for every run
                folder = root / f"case{i:02d}_{r}"
                folder.mkdir()
                runs.append(run_case(build(folder), env, folder / "stderr.txt"))
            code = runs[-1][0]
            wall = min(r[1] for r in runs)
            rss = max(r[2] for r in runs)
            mark = "" if all(r[0] == expected for r in runs) else "!"
            rows.append((case, f"{code}{mark}", f"{wall:.2f}", f"{rss:.0f}",
                         first_line(folder / "stderr.txt").removeprefix("hairgraph: error: ")))
    head = ("case", "exit", "wall s", "peak RSS MB", "stderr, first line (hairgraph: error: ...)")
    widths = [max(len(r[k]) for r in [head, *rows]) for k in range(4)]
    for row in [head, *rows]:
        print(f"{row[0]:<{widths[0]}}  {row[1]:>{widths[1]}}  {row[2]:>{widths[2]}}  "
              f"{row[3]:>{widths[3]}}  {row[4]}")


if __name__ == "__main__":
    main()
