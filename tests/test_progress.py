"""The progress bar (planner.core.progress): rate and time left from a controlled clock, the
units that read best, and how often a log (not a terminal) gets a line."""

from __future__ import annotations

import io
import math

from planner.core.progress import Progress, format_duration, format_rate


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_rate_and_time_left_follow_the_work():
    clock, out = Clock(), io.StringIO()
    bar = Progress(10, "campaign", stream=out, clock=clock)
    assert bar.rate_per_s() == 0.0 and math.isinf(bar.eta_s())
    clock.t += 30.0
    bar.update(3)  # 3 units in 30 s: 0.1/s, 7 left -> 70 s
    assert math.isclose(bar.rate_per_s(), 0.1)
    assert math.isclose(bar.eta_s(), 70.0)
    line = bar.status()
    assert "3/10" in line and "30%" in line and "6.0/min" in line and "1m10s left" in line
    assert "30s elapsed" in line
    clock.t += 70.0
    bar.update(7)
    assert bar.status().endswith("done") and "10/10" in bar.status()


def test_units_that_read_best():
    assert format_rate(4.25) == "4.2/s"
    assert format_rate(0.05) == "3.0/min"
    assert format_rate(1 / 600) == "6.0/h"
    assert format_rate(0.0) == "-/s"
    assert format_rate(2.0, "tasks") == "2.0 tasks/s"
    assert [format_duration(s) for s in (0, 59.4, 61, 3599, 3600 * 2 + 7 * 60)] == \
        ["0s", "59s", "1m01s", "59m59s", "2h07m"]
    assert format_duration(math.inf) == "?"


def test_a_log_gets_a_line_per_tenth_and_every_minute():
    clock, out = Clock(), io.StringIO()
    bar = Progress(1000, "campaign", stream=out, clock=clock, log_every_s=60.0)
    for _ in range(50):  # 5 %: no tenth reached, 50 s: under a minute
        clock.t += 1.0
        bar.update()
    assert out.getvalue() == ""
    clock.t += 15.0
    bar.update()  # 65 s since the start: a line though no tenth was reached
    assert out.getvalue().count("\n") == 1 and "51/1000" in out.getvalue()
    for _ in range(49):
        bar.update()  # 100 = a tenth
    assert out.getvalue().count("\n") == 2 and "100/1000" in out.getvalue().splitlines()[-1]
    quiet = Progress(10, "x", stream=io.StringIO(), enabled=False, clock=clock)
    quiet.update(10)
    assert quiet.stream.getvalue() == ""


def test_a_terminal_redraws_in_place():
    clock, out = Clock(), Tty()
    bar = Progress(4, "table1 tasks", stream=out, clock=clock)
    for _ in range(4):
        clock.t += 1.0
        bar.update()
    bar.close()
    text = out.getvalue()
    assert text.count("\r") == 4 and text.endswith("done\n")
