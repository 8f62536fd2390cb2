"""``rover-mission``: the command line. Each subcommand lives in ``sim/cli/<name>.py`` and
exposes ``register(subparsers)``; this module only dispatches, and is the one place where
an error becomes an exit code, so that no exception ever reaches the user as a traceback:

- 0: done (and the traverse passed); 1: the traverse failed (a verdict), or after a verdict
  was shown its outputs could not be written;
- 2: bad input (``InputError``, a bad option: one line naming it), or the environment refused
  (``OSError``: disk full, read-only, permission: one line naming the path);
- 130: interrupted (Ctrl-C, SIGTERM, SIGHUP), whatever the stage;
- 1 with an "internal error ... (please report)" line: anything else, a bug.

Only the module of the command being run is imported (``rover-mission --help`` lists the
commands from ``COMMANDS`` without loading NumPy, OpenCV, MuJoCo or rerun), and each command
module imports its heavy dependencies inside its ``main``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from planner.core.errors import InputError, one_line

# name -> one-line help; the order is the order shown in --help.
COMMANDS = {
    "run": "plan and simulate in one go (default: built-in scene)",
    "scene": "generate the synthetic Lacus Mortis site and its orbital image",
    "hazards": "detect craters, rocks and mounds (MSER) in an orbital image",
    "plan": "choose LZ, route and rim goal from an orbital image",
    "simulate": "drive a plan in MuJoCo with hidden rocks and replanning",
    "campaign": "Monte Carlo campaign of plan-and-simulate runs (Dask)",
    "bench": "reproduce the paper's results (table1)",
}


def _command_in(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), if any."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


class Parser(argparse.ArgumentParser):
    """argparse with a one-line error (usage is one ``--help`` away) and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser; with ``command`` only that subcommand's module is loaded and registered
    (the others are listed by name and help), with None every subcommand is."""
    parser = Parser(
        prog="rover-mission",
        description="Plan a lunar landing zone and rover route from an orbital image, "
        "then verify the traverse in a MuJoCo simulation.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, summary in COMMANDS.items():
        if command is None or name == command:
            importlib.import_module(f"sim.cli.{name}").register(sub)
        else:
            sub.add_parser(name, help=summary)
    return parser


def _os_error_line(exc: OSError) -> str:
    """An ``OSError`` as one line naming the path: what the environment refused."""
    what = exc.strerror or str(exc) or type(exc).__name__
    path = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        path = f"{path} -> {exc.filename2}"
    return one_line(f"{path}: {what}" if path else what)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (see the module doc), never raises."""
    from sim import outputs
    from sim.cli import _common
    from sim.interrupts import EXIT_INTERRUPTED, StopRequested, received, stop_on_signals

    argv = list(sys.argv[1:] if argv is None else argv)
    command = _command_in(argv)
    prog = f"rover-mission {command}" if command else "rover-mission"
    _common.VERDICT_SHOWN.clear()
    with stop_on_signals():
        try:
            # No command named (bare --help, or a typo): list the commands without loading any.
            parser = build_parser(command) if command is not None else build_parser("")
            args = parser.parse_args(argv)
            code = int(args.func(args) or 0)
        except SystemExit as exc:  # argparse: --help (0) or a bad option (2, line printed)
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except InputError as exc:
            print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
            code = 2
        except (KeyboardInterrupt, StopRequested) as exc:
            who = exc.reason if isinstance(exc, StopRequested) else "Ctrl-C"
            print(f"{prog}: interrupted ({who})", file=sys.stderr)
            code = EXIT_INTERRUPTED
        except OSError as exc:
            # After a verdict was shown the run's result is known: exit as a failed run (1)
            # rather than as bad input, and say the outputs are incomplete.
            after = " (the verdict above stands; its outputs are incomplete)" \
                if _common.VERDICT_SHOWN else ""
            print(f"{prog}: error: {_os_error_line(exc)}{after}", file=sys.stderr)
            code = 1 if _common.VERDICT_SHOWN else 2
        except MemoryError:
            print(f"{prog}: error: out of memory; try a smaller image or crop it to the site",
                  file=sys.stderr)
            code = 2
        except Exception as exc:  # a bug: one line to report, never a traceback
            print(f"{prog}: internal error: {type(exc).__name__}: {one_line(exc)} "
                  "(please report)", file=sys.stderr)
            code = 1
        finally:
            outputs.release_all()
        if received() is not None:
            code = EXIT_INTERRUPTED  # a stop signal came: 130 whatever the stage
    return code


if __name__ == "__main__":
    sys.exit(main())
