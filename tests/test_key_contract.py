"""The cache-key contract, per node type: every input that can change a result is in the key
(each result-affecting param, each input, each data file), and nothing else (scheduling
params such as ``workers``)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hairgraph.cook import cook_key
from hairgraph.registry import default_registry

from helpers import REPO, write

TYPES = [default_registry().get(n) for n in default_registry().names()]


def _file(folder: Path, name: str, text: str) -> str:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return str(path)


def _path_value(decl, folder: Path, variant: str) -> str:
    """A value for a path param: a file, folder or glob whose content depends on variant."""
    suffix = decl.suffixes[0] if decl.suffixes else ".json"
    if decl.path_kind == "dir":
        _file(folder / f"d{variant}", f"a{suffix}", variant)
        return str(folder / f"d{variant}")
    if decl.path_kind == "glob":
        _file(folder / f"g{variant}", f"a{suffix}", variant)
        return str(folder / f"g{variant}" / f"*{suffix}")
    text = json.dumps({"variant": variant}) if decl.references else variant
    return _file(folder, f"{decl.name}{variant}{suffix}", text)


def _other(decl, value, folder: Path):
    """A different valid value for ``decl`` (None when the declaration allows no other)."""
    kind = decl.type
    if kind == "path":
        return _path_value(decl, folder, "other")
    if kind == "bool":
        return not value
    if kind == "enum":
        return next(c for c in decl.choices if c != value)
    if kind in ("int", "float"):
        return _other_number(decl, value)
    if kind == "strings":
        return [*value, "1=other"]
    if kind in ("floats", "ints"):
        first = _other_number(decl, value[0] if value else 0)
        return [first, *value[1:]] if value else None
    return f"{value}_other" if value else "other"


def _other_number(decl, value):
    step = 1 if decl.type in ("int", "ints") else 0.5
    value = 0 if value is None else value
    for candidate in (value + step, value - step, value * 2 + step):
        lo = decl.minimum if decl.minimum is not None else -float("inf")
        hi = decl.maximum if decl.maximum is not None else float("inf")
        if lo <= candidate <= hi:
            return candidate
    return None


def _base_params(node_type, folder: Path) -> dict:
    params = {}
    for decl in node_type.params:
        value = None if decl.required else decl.default
        if decl.type == "path" and value is None:
            value = _path_value(decl, folder, "base")
        params[decl.name] = value
    return params


@pytest.mark.parametrize("node_type", TYPES, ids=[t.name for t in TYPES])
def test_every_result_affecting_param_and_input_is_in_the_key(node_type, tmp_path):
    params = _base_params(node_type, tmp_path)
    inputs = {decl.name: f"key-of-{decl.name}" for decl in node_type.inputs}
    base = cook_key(node_type, params, inputs)
    assert cook_key(node_type, dict(params), dict(inputs)) == base  # a pure function
    for decl in node_type.params:
        other = _other(decl, params[decl.name], tmp_path)
        if other is None or other == params[decl.name]:
            continue
        changed = cook_key(node_type, {**params, decl.name: other}, inputs)
        if decl.affects_result:
            assert changed != base, f"{node_type.name}.{decl.name} is missing from the key"
        else:
            assert changed == base, f"{node_type.name}.{decl.name} only schedules work"
    for port in inputs:
        changed = cook_key(node_type, params, {**inputs, port: "another key"})
        assert changed != base, f"{node_type.name} input {port} is missing from the key"


@pytest.mark.parametrize("node_type", TYPES, ids=[t.name for t in TYPES])
def test_declared_data_files_exist(node_type, tmp_path):
    params = _base_params(node_type, tmp_path)
    for decl in node_type.params:
        if decl.type == "enum":  # every method may read other files
            for choice in decl.choices:
                for f in node_type.data_files({**params, decl.name: choice}):
                    assert Path(f).is_file(), f"{node_type.name}: data file {f} missing"


def test_scheduling_params_are_declared_so():
    reg = default_registry()
    for name in ("GenerateExamples", "BuildDatabase", "OpenDatabase"):
        assert reg.get(name).param("workers").affects_result is False, name


def test_replacing_the_landmark_model_rekeys_headpose(tmp_path, monkeypatch):
    """HeadPose method landmarks declares the dlib model it loads; a new model file (same
    place, other content) gives another key, and the other methods do not depend on it."""
    from hairgraph import cache
    from hairgraph.hair import landmarks

    node_type = default_registry().get("HeadPose")
    params = {**_base_params(node_type, tmp_path), "method": "landmarks"}
    model = tmp_path / landmarks.MODEL_FILE
    model.write_bytes(b"model one")
    monkeypatch.setattr(landmarks, "_model_path", lambda: model)
    assert model in node_type.data_files(params)
    first = cook_key(node_type, params, {"image": "k"})
    manual = cook_key(node_type, {**params, "method": "manual"}, {"image": "k"})
    model.write_bytes(b"model two")
    cache._DIGESTS.clear()  # the per-process digest memo keys on mtime; be exact here
    assert cook_key(node_type, params, {"image": "k"}) != first
    assert cook_key(node_type, {**params, "method": "manual"}, {"image": "k"}) == manual


def test_the_style_catalogue_source_is_in_the_keys_of_the_nodes_that_grow_styles():
    reg = default_registry()
    for name, params in (("GenerateExamples", {}), ("GenerateStyle", {}),
                         ("OpenDatabase", {"path": "builtin:procedural"})):
        files = {Path(f).name for f in reg.get(name).data_files(params)}
        assert {"catalogue.py", "params.py", "march.py"} <= files, name


GRAPH = """
    hairgraph: 1
    params:
      workers: {type: int, default: 1}
    nodes:
      styles:
        type: GenerateExamples
        params: {styles: buzz_cut, roots: 200, samples: 8, workers: "${workers}"}
"""


def _run(graph: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hairgraph.cli", "run", "--progress", "none",
                           str(graph), "-o", str(graph.parent / "out"), *args],
                          capture_output=True, text=True, cwd=REPO)


def test_changing_workers_recooks_nothing(tmp_path):
    graph = write(tmp_path / "g.yaml", GRAPH)
    assert _run(graph).returncode == 0
    again = _run(graph, "-p", "workers=2")
    assert again.returncode == 0, again.stderr
    report = json.loads((tmp_path / "out" / "cook.json").read_text())
    assert report["cooked"] == 0 and report["cached"] == 1
