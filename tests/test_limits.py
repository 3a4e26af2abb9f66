"""Memory budgets: sizes that cannot fit are refused as bad input (exit 2) before allocating.

"Before allocating" is checked with tracemalloc peaks and by counting calls of the work that
would allocate; the wall times are measured by benchmarks/hostile_inputs.py."""

import tracemalloc

import numpy as np
import pytest

from hairgraph.cli import main
from hairgraph.errors import DataError
from hairgraph.hair import resample as resample_module
from hairgraph.hair import tuft as tuft_module
from hairgraph.hair.resample import resample_with_values
from hairgraph.hair.tuft import curly_tuft, wavy_hair
from hairgraph.limits import (
    ALWAYS_OK,
    ENV_VAR,
    GIB,
    MemoryBudgetError,
    check_allocation,
    format_bytes,
    memory_budget,
)
from hairgraph.registry import default_registry

from helpers import write

MIB = 2**20


@pytest.fixture
def limit(monkeypatch):
    """Set the budget in GiB through the environment variable."""
    def set_limit(gib):
        monkeypatch.setenv(ENV_VAR, str(gib))
    return set_limit


@pytest.fixture(autouse=True)
def no_override(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)


@pytest.fixture
def calls(monkeypatch):
    """Counts of the calls of the functions that would allocate the refused sizes."""
    counts = {}

    def counting(module, name):
        fn = getattr(module, name)

        def wrapper(*args, **kwargs):
            counts[name] = counts.get(name, 0) + 1
            return fn(*args, **kwargs)
        monkeypatch.setattr(module, name, wrapper)

    counting(tuft_module, "curly_tuft")
    counting(resample_module, "resample_with_values")
    return counts


def test_format_bytes():
    assert format_bytes(512) == "512 B"
    assert format_bytes(1536) == "1.5 KiB"
    assert format_bytes(int(74.5 * GIB)) == "74.5 GiB"
    assert format_bytes(3 * 1024 * GIB) == "3.0 TiB"


def test_budget_is_available_memory_or_the_override(limit):
    budget, text = memory_budget()
    assert budget > 0 and text.startswith("this machine has ") and text.endswith(" available")
    limit(0.5)
    assert memory_budget() == (GIB // 2, f"{ENV_VAR} allows 512.0 MiB")


@pytest.mark.parametrize("raw", ["lots", "0", "-2", "inf", "nan"])
def test_bad_override_is_a_data_error(limit, raw):
    limit(raw)
    with pytest.raises(DataError) as info:
        check_allocation(10 * GIB, "x")
    assert str(info.value).startswith(f"{ENV_VAR}: expected a positive number of GiB")


def test_check_allocation_message(limit):
    check_allocation(ALWAYS_OK, "tiny")  # small requests never refused, whatever the limit
    limit(1)
    check_allocation(GIB, "exactly the budget")
    with pytest.raises(MemoryBudgetError) as info:
        check_allocation(int(74.5 * GIB), "Resample", "params.samples",
                         detail="10,000 strands × 1,000,000 samples", node="r")
    assert str(info.value) == (
        f"node 'r': params.samples: Resample would need 74.5 GiB for 10,000 strands × "
        f"1,000,000 samples; {ENV_VAR} allows 1.0 GiB")
    assert isinstance(info.value, DataError)


def test_machine_budget_refuses_a_petabyte():
    with pytest.raises(MemoryBudgetError, match="this machine has .* available"):
        check_allocation(2**50, "something")


def test_library_functions_refuse_before_allocating(limit):
    limit(0.01)
    pts = np.zeros((20_000, 3), np.float32)
    tracemalloc.start()
    try:
        refuse_huge_library_calls(pts)
        peak = tracemalloc.get_traced_memory()[1] / MIB
    finally:
        tracemalloc.stop()
    assert peak < 8, f"{peak:.1f} MiB"  # the refused arrays are 100+ GiB; the budget 10 MiB


def refuse_huge_library_calls(pts):
    """The library functions asked for 100+ GiB: each a MemoryBudgetError naming the size."""
    with pytest.raises(MemoryBudgetError, match="generating curves would need .* for "
                       "1,000,000 strands × 10,000 points"):
        curly_tuft(1_000_000, 10_000, 150.0, 6.0)
    with pytest.raises(MemoryBudgetError, match="generating wavy hair"):
        wavy_hair(1_000_000, samples=1000)
    with pytest.raises(MemoryBudgetError, match="resampling would need .* for 10,000 strands "
                       "× 100,000,000 samples"):
        resample_with_values(pts, np.full(10_000, 2), 100_000_000)


def test_small_work_is_unaffected(limit):
    limit(0.01)
    pts, _ = curly_tuft(100, 20, 150.0, 6.0)
    out, _ = resample_with_values(pts.reshape(-1, 3), np.full(100, 20), 30)
    assert out.shape == (100, 30, 3)


def test_generate_curves_validate_directly():
    node = default_registry().get("GenerateCurves")
    node.validate({"count": 10_000, "points": 60}, {})
    node.validate({}, {})  # defaults
    with pytest.raises(DataError) as info:
        node.validate({"count": 1_000_000, "points": 10_000}, {})
    assert info.value.field == "params.points"
    assert "GenerateCurves would need 2.3 TiB for 1,000,000 strands × 10,000 points" in str(
        info.value)


def test_generate_curves_validate_uses_the_override(limit):
    node = default_registry().get("GenerateCurves")
    limit(0.1)
    with pytest.raises(MemoryBudgetError, match=f"{ENV_VAR} allows 102.4 MiB"):
        node.validate({"count": 10_000, "points": 100}, {})


def run_cli(args, capsys):
    """main(args): (exit code, stderr, traced memory peak in MiB)."""
    tracemalloc.start()
    try:
        code = main([str(a) for a in args])
        peak = tracemalloc.get_traced_memory()[1] / MIB
    finally:
        tracemalloc.stop()
    _, err = capsys.readouterr()
    return code, err, peak


def assert_one_line_error(code, err):
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("hairgraph: error:")
    assert "Traceback" not in err


def test_check_refuses_generate_curves_too_big(tmp_path, capsys, calls):
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: {count: 1000000, points: 10000}}
        """)
    code, err, peak = run_cli(["check", g], capsys)
    assert_one_line_error(code, err)
    assert "g.yaml" in err and "node 'tuft': params.points: GenerateCurves would need" in err
    assert calls == {}, calls  # refused by the node's validate: nothing generated
    assert peak < 64, f"{peak:.1f} MiB"  # (imports included) the tuft would be 2.3 TiB


def test_check_refuses_samples_above_the_maximum(tmp_path, capsys):
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: {count: 100, points: 10}}
          r: {type: Resample, inputs: {hair: tuft.hair}, params: {samples: 100000000}}
        """)
    code, err, _ = run_cli(["check", g], capsys)
    assert_one_line_error(code, err)
    assert "node 'r': params.samples" in err and "above the maximum 10000" in err


def test_run_refuses_resample_too_big_for_the_budget(tmp_path, capsys, limit, calls):
    limit(0.1)
    g = write(tmp_path / "g.yaml", """
        hairgraph: 1
        nodes:
          tuft: {type: GenerateCurves, params: {count: 10000, points: 10}}
          r: {type: Resample, inputs: {hair: tuft.hair}, params: {samples: 10000}}
        """)
    code, err, peak = run_cli(["run", g, "-o", tmp_path / "o", "--cache", tmp_path / "c",
                               "--progress", "none"], capsys)
    assert_one_line_error(code, err)
    assert ("node 'r': params.samples: Resample would need 13.4 GiB for 10,000 strands × "
            f"10,000 samples; {ENV_VAR} allows 102.4 MiB") in err
    # the tuft is generated (100,000 points), the resampling refused before it starts
    assert calls == {"curly_tuft": 1}, calls
    assert peak < 102.4, f"{peak:.1f} MiB"  # within the budget the error names


def test_resample_refuses_one_point_strands_as_bad_input(tmp_path):
    from hairgraph.errors import NodeFailure
    from hairgraph.node import Context
    from hairgraph.strands import Strands

    hair = Strands(points=np.zeros((5, 3), np.float32), counts=[1, 4])
    node = default_registry().get("Resample")()
    ctx = Context(node="r", inputs={"hair": hair}, params={"samples": 10}, workdir=tmp_path)
    with pytest.raises(NodeFailure, match="1 of 2 strands have fewer than 2 points"):
        node.compute(ctx)
