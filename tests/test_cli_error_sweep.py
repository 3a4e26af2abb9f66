"""Every bad-input invocation of the real `hairgraph` executable: exit 2, one line, no traceback.

Each row of :data:`CASES` is a command line run as a subprocess in a fresh folder holding
the row's files. The contract checked for every row (DESIGN §4, README "Command line"):
exit code 2, exactly one line on stderr, starting with ``hairgraph: error:``, containing the
row's ``needle`` (every piece of it, when it is a tuple), and no ``Traceback``.

To add a case, append a :class:`Case`: ``args`` after ``hairgraph``, ``files`` to write first
(name -> text or bytes; names may contain folders), ``needle`` a piece of the expected
message, ``env`` extra environment variables. Arguments are relative to the case's folder,
which is also the working directory.

Cases run a few at a time (one per CPU, plus one): about 20 s on two CPUs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from helpers import REPO

SVG = '<svg xmlns="http://www.w3.org/2000/svg" width="64" height="64">{}</svg>'
GOOD = "hairgraph: 1\nnodes:\n  tuft: {type: GenerateCurves, params: {count: 5, points: 4}}\n"
TWO = GOOD + "  r: {type: Resample, inputs: {hair: tuft.hair}, params: {samples: 5}}\n"
PARAM = ("hairgraph: 1\nparams:\n  n: {type: int, default: 5}\nnodes:\n"
         "  tuft: {type: GenerateCurves, params: {count: \"${n}\", points: 4}}\n")


def one_node(type_: str, params: str = "{}", inputs: str = "") -> str:
    extra = f", inputs: {inputs}" if inputs else ""
    return f"hairgraph: 1\nnodes:\n  n: {{type: {type_}, params: {params}{extra}}}\n"


def alias_bomb() -> str:
    lines = ["hairgraph: 1", "nodes:", "  ex:", "    type: LoadExample", "    params:",
             "      path: x.usda", "      rotate:", "        a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        lines.append(f"        a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def png_bytes() -> bytes:
    import cv2
    import numpy as np

    ok, data = cv2.imencode(".png", np.full((64, 64, 3), 128, np.uint8))
    assert ok
    return data.tobytes()


@dataclass
class Case:
    name: str
    args: list[str]
    needle: str | tuple[str, ...]  # every piece must be in the line
    files: dict[str, str | bytes] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)


RUN = ["run", "g.yaml", "-o", "out", "--cache", "cache", "--progress", "none"]

CASES = [
    # --- the graph file ------------------------------------------------------------------
    Case("missing_graph", ["check", "nosuch.yaml"], "nosuch.yaml: graph file not found"),
    Case("graph_is_a_folder", ["check", "folder"], "folder",
         files={"folder/x": ""}),
    Case("empty_graph", ["check", "g.yaml"], "graph file is empty", {"g.yaml": "\n"}),
    Case("not_utf8", ["check", "g.yaml"], "g.yaml", {"g.yaml": b"hairgraph: 1\n\xff\xfe\n"}),
    Case("malformed_yaml", ["check", "g.yaml"], "g.yaml:3: invalid YAML",
         {"g.yaml": "hairgraph: 1\nnodes: {a: [unclosed\n"}),
    Case("not_a_mapping", ["check", "g.yaml"], "must be a mapping", {"g.yaml": "- a\n- b\n"}),
    Case("unknown_version", ["check", "g.yaml"], "unsupported graph format version 2",
         {"g.yaml": GOOD.replace("hairgraph: 1", "hairgraph: 2")}),
    Case("no_version", ["check", "g.yaml"], "missing 'hairgraph: 1'",
         {"g.yaml": GOOD.replace("hairgraph: 1\n", "")}),
    Case("duplicate_key", ["check", "g.yaml"], "duplicate key 'tuft'",
         {"g.yaml": GOOD + GOOD.splitlines()[-1] + "\n"}),
    Case("unsafe_tag", ["check", "g.yaml"], "unsafe or unknown YAML tag",
         {"g.yaml": "hairgraph: 1\nnodes: !!python/object:os.system {}\n"}),
    Case("alias_bomb", ["check", "g.yaml"], "nested aliases expand too far",
         {"g.yaml": alias_bomb()}),
    Case("recursive_alias", ["check", "g.yaml"], "recursive",
         {"g.yaml": "hairgraph: 1\nnodes: &n {a: *n}\n"}),
    # --- nodes, params, connections ---------------------------------------------------------
    Case("unknown_node_type", ["check", "g.yaml"], "unknown node type 'NoSuchNode'",
         {"g.yaml": one_node("NoSuchNode")}),
    Case("unknown_param", ["check", "g.yaml"], "params.colour",
         {"g.yaml": one_node("GenerateCurves", "{colour: red}")}),
    Case("wrong_param_type", ["check", "g.yaml"], "params.count",
         {"g.yaml": one_node("GenerateCurves", "{count: many}")}),
    Case("param_below_minimum", ["check", "g.yaml"], "below the minimum",
         {"g.yaml": one_node("GenerateCurves", "{count: 0}")}),
    Case("samples_above_maximum", ["check", "g.yaml"], "above the maximum",
         {"g.yaml": TWO.replace("samples: 5", "samples: 100000000")}),
    Case("missing_input_node", ["check", "g.yaml"], "inputs.hair",
         {"g.yaml": one_node("Resample", inputs="{hair: nosuch.hair}")}),
    Case("unconnected_input", ["check", "g.yaml"], "not connected",
         {"g.yaml": one_node("Resample")}),
    Case("unknown_output", ["check", "g.yaml"], "has no output 'curves'",
         {"g.yaml": GOOD + "  r: {type: Resample, inputs: {hair: tuft.curves}}\n"}),
    Case("cycle", ["check", "g.yaml"], "cycle",
         {"g.yaml": "hairgraph: 1\nnodes:\n  a: {type: Resample, inputs: {hair: b}}\n"
                    "  b: {type: Resample, inputs: {hair: a}}\n"}),
    Case("undefined_graph_param", ["check", "g.yaml"], "nope",
         {"g.yaml": PARAM.replace("${n}", "${nope}")}),
    Case("undefined_env_var", ["check", "g.yaml"], "HAIRGRAPH_SWEEP_UNSET",
         {"g.yaml": PARAM.replace("${n}", "${env:HAIRGRAPH_SWEEP_UNSET}")}),
    Case("generate_curves_too_big", ["check", "g.yaml"], "GenerateCurves would need",
         {"g.yaml": one_node("GenerateCurves", "{count: 1000000, points: 10000}")}),
    # --- the command line -------------------------------------------------------------------
    Case("p_without_equals", ["check", "g.yaml", "-p", "n"], "expected NAME=VALUE",
         {"g.yaml": PARAM}),
    Case("p_wrong_type", ["check", "g.yaml", "-p", "n=many"], "-p n:", {"g.yaml": PARAM}),
    Case("p_unknown_param", ["check", "g.yaml", "-p", "zz=1"], "zz", {"g.yaml": PARAM}),
    Case("unknown_cache_mode", [*RUN, "--cache-mode", "sometimes"], "cache-mode",
         {"g.yaml": GOOD}),
    Case("run_unknown_node", [*RUN, "--node", "nope"], "--node: no node named 'nope'",
         {"g.yaml": GOOD}),
    Case("output_is_a_file", ["run", "g.yaml", "-o", "taken", "--cache", "cache"], "taken",
         {"g.yaml": GOOD, "taken": "a file, not a folder\n"}),
    Case("unknown_node_for_docs", ["nodes", "NoSuchNode"], "unknown node type 'NoSuchNode'"),
    Case("view_missing_layer", ["view", "missing.usdc"], "missing.usdc: file not found"),
    Case("convert_to_non_usd", ["convert", "in.data", "out.txt"], "out.txt",
         {"in.data": "x"}),
    Case("convert_missing_source", ["convert", "nosuch.data", "out.usdc"], "nosuch.data"),
    Case("db_info_not_a_database", ["db", "info", "folder"], "folder", {"folder/x": ""}),
    # --- data read while cooking --------------------------------------------------------------
    Case("photo_missing", [*RUN], "nosuch.png",
         {"g.yaml": one_node("Photo", "{path: nosuch.png}")}),
    Case("photo_corrupt", [*RUN], ("g.yaml:3: node 'n': params.path: ", "corrupt.png"),
         {"g.yaml": one_node("Photo", "{path: corrupt.png}"),
          "corrupt.png": b"\x89PNG\r\n\x1a\n" + b"\0" * 64}),
    Case("photo_corrupt_param_line", [*RUN], ("g.yaml:6: node 'n': params.path: ",
                                              "corrupt.png: cannot open image"),
         {"g.yaml": "hairgraph: 1\nnodes:\n  n:\n    type: Photo\n    params:\n"
                    "      path: corrupt.png\n",
          "corrupt.png": b"\x89PNG\r\n\x1a\n" + b"\0" * 64}),
    Case("photo_not_an_image", [*RUN], ("g.yaml:3: node 'n': params.path: ", "notes.png"),
         {"g.yaml": one_node("Photo", "{path: notes.png}"), "notes.png": "just text\n"}),
    Case("strokes_one_point_json", [*RUN], ("g.yaml:3: node 'n': params.path: ", "stroke 1"),
         {"g.yaml": one_node("Strokes", "{path: s.json}"),
          "s.json": '{"image": {"width": 64, "height": 64}, "strokes": [[[10, 10]]]}'}),
    Case("strokes_invalid_json", [*RUN], ("g.yaml:3: node 'n': params.path: ", "invalid JSON"),
         {"g.yaml": one_node("Strokes", "{path: s.json}"), "s.json": "{not json"}),
    Case("strokes_no_image_size", [*RUN], ("g.yaml:3: node 'n': inputs.image: ",
                                           "no image size"),
         {"g.yaml": one_node("Strokes", "{path: s.json}"),
          "s.json": '{"strokes": [[[10, 10], [20, 30]]]}'}),
    Case("strokes_svg_one_point", [*RUN], ("g.yaml:4: node 's': params.path: ", "stroke 1"),
         {"g.yaml": "hairgraph: 1\nnodes:\n  p: {type: Photo, params: {path: p.png}}\n"
                    "  s: {type: Strokes, inputs: {image: p}, params: {path: s.svg}}\n",
          "p.png": png_bytes, "s.svg": SVG.format('<path d="M 10 10 L 10 10"/>')}),
    Case("resample_over_memory_budget", [*RUN], "Resample would need",
         {"g.yaml": TWO.replace("count: 5, points: 4", "count: 10000, points: 4")
                       .replace("samples: 5", "samples: 10000")},
         env={"HAIRGRAPH_MEMORY_LIMIT_GB": "0.1"}),
]


def _materialise(case: Case, folder: Path) -> None:
    for name, content in case.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        content = content() if callable(content) else content
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")


def _command() -> list[str]:
    exe = Path(sys.executable).parent / "hairgraph"
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "hairgraph.cli"]


def _run(case: Case, folder: Path, env: dict) -> tuple[int, str, str]:
    try:
        proc = subprocess.run([*_command(), *case.args], cwd=folder, env={**env, **case.env},
                              capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        return -1, "", "(timed out after 120 s)"
    return proc.returncode, proc.stdout, proc.stderr


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """Run every case, a few at a time (one per CPU); name -> (exit code, stdout, stderr)."""
    root = tmp_path_factory.mktemp("sweep")
    env = {k: v for k, v in os.environ.items()
           if k not in ("HAIRGRAPH_MEMORY_LIMIT_GB", "HAIRGRAPH_SWEEP_UNSET")}
    env.update(PYTHONPATH=str(REPO), HAIRGRAPH_NODE_PATH="", COLUMNS="100")
    folders = {}
    for case in CASES:
        folders[case.name] = root / case.name
        folders[case.name].mkdir()
        _materialise(case, folders[case.name])
    with ThreadPoolExecutor(max_workers=(os.cpu_count() or 2) + 1) as pool:
        futures = {c.name: pool.submit(_run, c, folders[c.name], env) for c in CASES}
        out = {name: f.result() for name, f in futures.items()}
    yield out
    shutil.rmtree(root, ignore_errors=True)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_line_exit_2(case, results):
    code, _, stderr = results[case.name]
    assert "Traceback" not in stderr, stderr
    lines = stderr.splitlines()
    assert code == 2, f"exit {code}: {stderr}"
    assert len(lines) == 1, stderr
    assert lines[0].startswith("hairgraph: error:"), stderr
    for needle in (case.needle,) if isinstance(case.needle, str) else case.needle:
        assert needle in lines[0], stderr



def test_case_names_are_unique():
    names = [c.name for c in CASES]
    assert len(names) == len(set(names))
