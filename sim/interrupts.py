"""Requests to stop a running episode early, and still report.

Ctrl-C arrives as ``KeyboardInterrupt``; everything else that must end a drive cleanly (a
campaign task's wall-clock limit, SIGTERM from a batch scheduler, ``timeout`` or a container
stop) raises ``StopRequested``. The episode loop (``sim.episode.run_episode``) catches both,
gives the verdict ``interrupted`` and still builds the report (the task's ``report`` hook).
``StopRequested`` is an ``Exception``, not a ``KeyboardInterrupt``: code that must let Ctrl-C
through (``except Exception``) still catches a timeout as an ordinary failure.

``stop_on_signals`` turns SIGTERM and SIGHUP into ``StopRequested`` (and SIGINT into
``KeyboardInterrupt``) for the duration of a command, and remembers which signal came
(``received``), so the command exits 130 whatever stage it was in.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

EXIT_INTERRUPTED = 130  # 128 + SIGINT, what shells report for Ctrl-C


class StopRequested(Exception):
    """Stop the episode now and report; ``reason`` says who asked (e.g. ``"SIGTERM"``)."""

    def __init__(self, reason: str = "stop requested") -> None:
        super().__init__(reason)
        self.reason = reason


_received: list[str] = []


def received() -> str | None:
    """The name of the first stop signal received under ``stop_on_signals``, or None."""
    return _received[0] if _received else None


def _handler(signum: int, frame: FrameType | None) -> None:
    name = signal.Signals(signum).name
    _received.append(name)
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise StopRequested(name)


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGINT -> ``KeyboardInterrupt``, SIGTERM and SIGHUP -> ``StopRequested(name)``, raised
    in the main thread between bytecodes (a long compiled call finishes first); the previous
    handlers come back on exit. Outside the main thread it does nothing (Python only
    delivers signals there)."""
    _received.clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    wanted = [signal.SIGINT, signal.SIGTERM] + ([signal.SIGHUP] if hasattr(signal, "SIGHUP")
                                                else [])
    previous: dict[int, Any] = {}
    for s in wanted:
        previous[s] = signal.signal(s, _handler)
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
