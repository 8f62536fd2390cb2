"""A small progress bar on stderr (no dependency): count, percentage, elapsed time, rate and
time left.

Redraws in place on a terminal (at most 10 times a second); elsewhere (CI logs, a campaign's
log file) prints a line at each tenth of the work and at least every ``log_every_s`` seconds,
so an hours-long campaign still says how it is going. The rate is per second, per minute or
per hour, whichever reads best; time left is the remaining count at the mean rate so far.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import TextIO


def format_duration(seconds: float) -> str:
    """``seconds`` as ``12s``, ``3m05s`` or ``2h07m`` (``?`` when not finite)."""
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    s = round(seconds)
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


def format_rate(per_s: float, unit: str = "") -> str:
    """A rate as ``4.2/s``, ``3.1/min`` or ``12/h`` (the first with a figure of at least 1)."""
    sep = f" {unit}" if unit else ""
    if not math.isfinite(per_s) or per_s <= 0:
        return f"-{sep}/s"
    if per_s >= 1.0:
        return f"{per_s:.1f}{sep}/s"
    if per_s * 60 >= 1.0:
        return f"{per_s * 60:.1f}{sep}/min"
    return f"{per_s * 3600:.1f}{sep}/h"


class Progress:
    """``update(n)`` after each unit of work; ``close()`` at the end. ``clock``: seconds
    (``time.perf_counter``; a test passes its own)."""

    def __init__(self, total: int, label: str, stream: TextIO | None = None,
                 enabled: bool = True, log_every_s: float = 60.0,
                 clock: Callable[[], float] = time.perf_counter) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.log_every_s = log_every_s
        self.count = 0
        self._clock = clock
        self._t0 = clock()
        self._tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_draw = self._t0
        self._next_decile = 0.1

    def rate_per_s(self, now: float | None = None) -> float:
        """Mean units per second so far (0 before the first)."""
        elapsed = (self._clock() if now is None else now) - self._t0
        return self.count / elapsed if elapsed > 0 else 0.0

    def eta_s(self, now: float | None = None) -> float:
        """Seconds left at the mean rate so far (inf before the first unit)."""
        rate = self.rate_per_s(now)
        return (self.total - self.count) / rate if rate > 0 else math.inf

    def status(self, now: float | None = None) -> str:
        """The progress line (without the line end)."""
        now = self._clock() if now is None else now
        frac = min(self.count / self.total, 1.0)
        bar = "#" * int(frac * 24)
        left = "done" if self.count >= self.total else f"{format_duration(self.eta_s(now))} left"
        return (f"  {self.label:<14} [{bar:<24}] {self.count}/{self.total} {frac:4.0%} "
                f"{format_duration(now - self._t0)} elapsed, {format_rate(self.rate_per_s(now))}"
                f", {left}")

    def update(self, n: int = 1) -> None:
        self.count += n
        if not self.enabled:
            return
        now = self._clock()
        frac = self.count / self.total
        if self._tty:
            if now - self._last_draw >= 0.1 or self.count >= self.total:
                self._draw(now, end="\r")
        elif (frac >= self._next_decile or self.count >= self.total
              or now - self._last_draw >= self.log_every_s):
            while self._next_decile <= frac:
                self._next_decile += 0.1
            self._draw(now, end="\n")

    def _draw(self, now: float, end: str) -> None:
        self._last_draw = now
        self.stream.write(self.status(now) + end)
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self._tty:
            self._draw(self._clock(), end="\n")
