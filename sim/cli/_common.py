"""Helpers shared by the subcommands: output folders, option types checked at parse time (an
error there is one line and exit 2 before any work), the verdict flag, printing."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from planner.core.errors import InputError

LOGS = Path("logs")
SEED_MAX = 2**63 - 1  # what a plan.json seed may hold
# Set once a command has printed a verdict: an error after it must not hide it (exit 1).
VERDICT_SHOWN: list[str] = []

# What each command writes into its folder: a reused folder holding one of these is refused
# (or cleared with --overwrite), so one folder never mixes two runs.
PLAN_OUTPUTS = ("plan.json", "plan_arrays.npz", "rover_map.png", "lander_map.png",
                "hazard_mask.png", "pit_mask.png", "plan_overlay.png", "mission.rrd")
SIM_OUTPUTS = ("report.json", "track.npz", "mission.rrd")
HAZARD_OUTPUTS = ("hazards.geojson", "hazard_mask.png")


def run_dir(out: str | None, name: str, writes: Iterable[str] = (),
            overwrite: bool = False) -> Path:
    """The output folder, made and locked for this command (``sim.outputs.claim``): ``--out``
    if given, else ``logs/<name>-<UTC time>``."""
    from sim.outputs import claim

    if out:
        path = Path(out)
    else:
        path = LOGS / f"{name}-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"
    return claim(path, f"rover-mission {name}", writes, overwrite)


def check_out(out: str | None) -> None:
    """Check ``--out`` before any work (a file in its way); it is made later."""
    from sim.outputs import check_out_path

    if out:
        check_out_path(Path(out))


def add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true", help="replace the outputs of an "
                   "earlier run in --out (default: refuse a folder that holds them)")


def parse_xy(text: str | None, name: str) -> tuple[float, float] | None:
    """``"X,Y"`` -> (X, Y) finite floats, or an error naming the option."""
    if text is None:
        return None
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        x, y = float(parts[0]), float(parts[1])
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ValueError
        return x, y
    except ValueError:
        raise InputError(f"{name} {text!r}: expected two finite numbers X,Y") from None


def finite_float(text: str) -> float:
    """argparse type: a finite number (no nan, no inf)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive_float(text: str) -> float:
    v = finite_float(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
    return v


def int_in(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer in ``[lo, hi]``."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected an integer in [{lo}, {hi}], got {v}")
        return v
    parse.__name__ = "integer"
    return parse


seed_int = int_in(0, SEED_MAX)


def existing_file(text: str) -> str:
    """argparse type: a path to a readable file (found at parse time, not after the work)."""
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"{text}: no such file")
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"{text}: not a file")
    try:
        with open(p, "rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"{text}: cannot read ({exc.strerror})") from None
    return text


def existing_dir(text: str) -> str:
    p = Path(text)
    if not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: no such folder")
    return text


def naming(source: str | None, exc: InputError) -> InputError:
    """``exc`` with the input it is about in front when its message does not name it (a
    planner error says what is wrong, not in which file)."""
    name = source or "built-in scene"
    return exc if name in str(exc) else InputError(f"{name}: {exc}")


def show_verdict(line: str) -> None:
    """Print the verdict line and remember that it was shown (see ``VERDICT_SHOWN``)."""
    VERDICT_SHOWN.append(line)
    say(line)


def say(msg: str) -> None:
    print(msg, flush=True)
