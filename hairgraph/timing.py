"""Seconds per stage of a computation, for build profiles (``benchmarks/database.py``)."""

from __future__ import annotations

import time


class StageTimer:
    """Accumulates wall seconds per named stage: each :meth:`lap` charges the time since the
    previous lap (or the start, or :meth:`restart`) to its stage.

    Parameters
    ----------
    seconds : the dict to accumulate into (shared with a caller), or None for a new one.
    """

    def __init__(self, seconds: dict[str, float] | None = None) -> None:
        self.seconds = {} if seconds is None else seconds
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._last
        self._last = now

    def restart(self) -> None:
        """Forget the time since the last lap (it was charged elsewhere)."""
        self._last = time.perf_counter()

    def rounded(self, digits: int = 3) -> dict[str, float]:
        return {k: round(v, digits) for k, v in self.seconds.items()}
