"""Progress reporting: a bar on a terminal, Open Job Description lines on a farm, or nothing.

With ``--progress openjd`` hairgraph prints ``openjd_progress: <percent>`` and
``openjd_status: <text>`` lines on stdout (the OpenJD stdout protocol), so the same graph runs
unchanged under a farm scheduler.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Reporter:
    """Silent reporter; subclasses show progress. ``fraction`` is overall, in [0, 1]."""

    def status(self, text: str) -> None:
        pass

    def progress(self, fraction: float, text: str = "") -> None:
        pass

    def done(self) -> None:
        pass


class BarReporter(Reporter):
    """A one-line bar on a terminal (stderr), redrawn at most ~20 times a second."""

    def __init__(self, stream: TextIO | None = None, width: int = 30) -> None:
        self.stream = stream or sys.stderr
        self.width = width
        self._last = 0.0
        self._text = ""
        self._shown = False

    def status(self, text: str) -> None:
        self._text = text
        self._draw(None, force=True)

    def progress(self, fraction: float, text: str = "") -> None:
        if text:
            self._text = text
        self._draw(fraction, force=fraction >= 1.0)

    def _draw(self, fraction: float | None, force: bool = False) -> None:
        now = time.monotonic()
        if not force and now - self._last < 0.05:
            return
        self._last = now
        if fraction is not None:
            self._fraction = min(max(fraction, 0.0), 1.0)
        f = getattr(self, "_fraction", 0.0)
        filled = int(round(f * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        line = f"[{bar}] {f * 100:5.1f}% {self._text}"[:120]
        self.stream.write("\r\x1b[2K" + line)
        self.stream.flush()
        self._shown = True

    def done(self) -> None:
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()


class OpenJDReporter(Reporter):
    """``openjd_progress`` / ``openjd_status`` lines on stdout, progress at most every 0.5 %."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream or sys.stdout
        self._last = -1.0

    def status(self, text: str) -> None:
        self.stream.write(f"openjd_status: {text}\n")
        self.stream.flush()

    def progress(self, fraction: float, text: str = "") -> None:
        percent = round(min(max(fraction, 0.0), 1.0) * 100.0, 1)
        if percent - self._last >= 0.5 or (percent == 100.0 and self._last != 100.0):
            self._last = percent
            self.stream.write(f"openjd_progress: {percent}\n")
            self.stream.flush()


def make_reporter(kind: str) -> Reporter:
    """``auto`` (bar if stderr is a terminal), ``bar``, ``openjd`` or ``none``."""
    if kind == "openjd":
        return OpenJDReporter()
    if kind == "bar" or (kind == "auto" and sys.stderr.isatty()):
        return BarReporter()
    return Reporter()
