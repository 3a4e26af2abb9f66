"""A non-editable install (a built wheel) still finds the built-in nodes and the schema."""

import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_wheel_install_finds_builtin_nodes(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps",
                    "--no-build-isolation", "-w", str(dist), str(REPO)], check=True,
                   capture_output=True)
    wheel = next(dist.glob("hairgraph-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "hairgraph_nodes/resample.py" in names
    assert "hairgraph_schemas/graph.schema.json" in names
    assert any(n.endswith("entry_points.txt") for n in names)

    # A fresh environment: the wheel installed on its own, dependencies borrowed read-only
    # from this environment's site-packages (not its editable hairgraph).
    fresh = tmp_path / "fresh"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(fresh)], check=True)
    site = next(fresh.glob("lib/python*/site-packages"))
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                    "--target", str(site), str(wheel)], check=True, capture_output=True)
    out = subprocess.run([str(fresh / "bin" / "python"), "-m", "hairgraph.cli", "nodes"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "ReadStrands (version 1)" in out.stdout and "Resample (version 2)" in out.stdout
    assert f"from: {site}" in out.stdout  # the installed copy, not the source checkout
    assert str(REPO / "nodes") not in out.stdout
    check = subprocess.run([str(fresh / "bin" / "python"), "-m", "hairgraph.cli", "check",
                            str(REPO / "pipelines" / "demo.yaml")], capture_output=True,
                           text=True, cwd=tmp_path)
    assert check.returncode == 0, check.stderr
    assert (site / "hairgraph" / "data" / "warmup.yaml").is_file()  # `hairgraph warmup`
