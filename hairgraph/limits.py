"""Memory budgets: refuse an allocation that cannot fit, before making it.

A node whose params (or input sizes) ask for more memory than the machine has would
otherwise run for a while and die with ``MemoryError`` (an internal error, exit 1) or be
killed by the OS. Code that is about to make arrays whose size follows from user input
estimates the bytes it will need and calls :func:`check_allocation` first; past the budget
that raises :class:`MemoryBudgetError`, a :class:`~hairgraph.errors.DataError` (exit 2) that
says what was asked for, how much it would need and how much there is::

    Resample would need 74.5 GiB for 10,000 strands × 1,000,000 samples; this machine has
    21.3 GiB available

The budget is the memory available right now (``psutil.virtual_memory().available``), or,
when the environment variable ``HAIRGRAPH_MEMORY_LIMIT_GB`` is set, that many GiB (a
positive number, e.g. ``8`` or ``0.5``): set it to cap hairgraph below what the machine has
(a shared render-farm host) or to check a graph on a workstation for a bigger machine.
Estimates are deliberately rough (peak working memory measured on representative inputs,
rounded up); small requests (below :data:`ALWAYS_OK`) are allowed without asking the OS, so
the check costs nothing in inner loops.
"""

from __future__ import annotations

import os

from .errors import DataError

#: The environment variable that overrides the budget, in GiB.
ENV_VAR = "HAIRGRAPH_MEMORY_LIMIT_GB"
#: Requests up to this many bytes are never refused (and never query the OS).
ALWAYS_OK = 64 * 2**20

GIB = 2**30


class MemoryBudgetError(DataError):
    """An operation would need more memory than the budget allows."""


def memory_budget() -> tuple[int, str]:
    """The budget in bytes and how to describe it (``"this machine has 21.3 GiB available"``)."""
    raw = os.environ.get(ENV_VAR, "").strip()
    if raw:
        try:
            gib = float(raw)
        except ValueError:
            gib = float("nan")
        if not gib > 0 or gib == float("inf"):
            raise DataError(f"expected a positive number of GiB, got {raw!r}", field=ENV_VAR)
        return int(gib * GIB), f"{ENV_VAR} allows {format_bytes(int(gib * GIB))}"
    import psutil

    available = int(psutil.virtual_memory().available)
    return available, f"this machine has {format_bytes(available)} available"


def format_bytes(nbytes: int) -> str:
    """``1536`` -> ``"1.5 KiB"``; GiB and above with one decimal."""
    value = float(nbytes)
    for unit in ("B", "KiB", "MiB", "GiB"):
        if value < 1024 or unit == "GiB":
            break
        value /= 1024
    if unit == "GiB" and value >= 1024:
        return f"{value / 1024:,.1f} TiB"
    return f"{int(value)} B" if unit == "B" else f"{value:,.1f} {unit}"


def check_allocation(nbytes: int, what: str, field: str | None = None, *,
                     detail: str = "", node: str | None = None) -> None:
    """Raise :class:`MemoryBudgetError` if ``nbytes`` exceed the memory budget.

    Parameters
    ----------
    nbytes : estimated peak bytes the operation will allocate.
    what : who needs it, the subject of the message (``"Resample"``, ``"resampling"``).
    field : the param that drives the size (``"params.samples"``), for the error's context.
    detail : the sizes asked for (``"10,000 strands × 1,000,000 samples"``).
    node : the graph node, when known (the engine fills it in otherwise).
    """
    if nbytes <= ALWAYS_OK:
        return
    budget, described = memory_budget()
    if nbytes <= budget:
        return
    sizes = f" for {detail}" if detail else ""
    raise MemoryBudgetError(
        f"{what} would need {format_bytes(nbytes)}{sizes}; {described}",
        field=field, node=node)
