"""``rover-mission bench table1``: the paper's experiment (Table I, Figs. 5-6), reproduced and
extended; regenerates docs/results.md and docs/figures (see sim/studies/experiment)."""

from __future__ import annotations

import argparse
import dataclasses
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from planner.core.errors import InputError
from sim.cli import COMMANDS
from sim.cli._common import int_in, seed_int

TITLE = "The paper's experiment (Lavin, Sec. IV, Table I, Figs. 5-6), reproduced and extended."


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--small", action="store_true", help="the reduced experiment (2 images x 2 "
                   "SA seeds, 1280 m scene, 300 m requirement), as in the tests")
    p.add_argument("--images", type=int_in(1, 1000),
                   help="use only the first N of the 15 conditions")
    p.add_argument("--sa-runs", type=int_in(1, 10_000), help="SA runs per image (default 3)")
    p.add_argument("--workers", type=int_in(1, 1024), default=2,
                   help="worker processes (default 2)")
    p.add_argument("--no-sim", action="store_true", help="skip the MuJoCo traverses")
    p.add_argument("--sim-objectives", default=None,
                   help="objectives whose SA plans are simulated, comma-separated "
                        "(default deviation,at-least)")
    p.add_argument("--sim-runs", type=int_in(0, 10_000),
                   help="simulate only the first N SA runs of each "
                   "image (default all)")
    p.add_argument("--seed", type=seed_int, default=0, help="scene seed (default 0)")
    p.add_argument("--out", help="folder for the CSV/JSON results, relative to the current "
                   "folder (default logs/table1-<UTC time>)")
    p.add_argument("--docs", default="docs",
                   help="folder for results.md and figures/, relative to the current folder "
                   "(default docs/: run from the checkout to regenerate its docs)")


def config_from_args(args: argparse.Namespace) -> Any:
    """The ``ExperimentConfig`` the options describe."""
    from sim.studies.experiment import ExperimentConfig, small_config

    changes: dict[str, Any] = {"workers": args.workers, "simulate": not args.no_sim,
                               "scene_seed": args.seed}
    if args.sim_objectives:
        changes["sim_objectives"] = tuple(s.strip() for s in args.sim_objectives.split(",")
                                          if s.strip())
    if args.sa_runs is not None:
        changes["sa_runs"] = args.sa_runs
    if args.sim_runs is not None:
        changes["sim_runs"] = args.sim_runs
    cfg = small_config(**changes) if args.small else ExperimentConfig(**changes)
    if args.images is not None:
        if not 1 <= args.images <= len(cfg.conditions):
            raise InputError(f"--images: expected 1..{len(cfg.conditions)}, got {args.images}")
        fig = cfg.fig_condition if cfg.fig_condition < args.images else 0
        cfg = dataclasses.replace(cfg, conditions=cfg.conditions[:args.images],
                                  fig_condition=fig, label=f"{cfg.label}, {args.images} images")
    return cfg


def main_from_args(args: argparse.Namespace, command: str | None = None) -> int:
    """Run, write, print where everything went."""
    from sim.outputs import check_out_path
    from sim.studies.experiment import (
        OBJECTIVES,
        PAPER,
        all_runs,
        fmt,
        run_experiment,
        summarize,
        write_outputs,
    )

    cfg = config_from_args(args)
    # Both relative to the current folder: an installed package must never write into
    # site-packages.
    out = Path(args.out) if args.out else Path("logs") / \
        f"table1-{time.strftime('%Y%m%d-%H%M%S', time.gmtime())}"
    check_out_path(out)
    check_out_path(Path(args.docs), "--docs")
    cmd = command or shlex.join(["python", *sys.argv])

    def say(msg: str) -> None:
        print(msg, flush=True)

    say(f"table1: {len(cfg.conditions)} images x {cfg.sa_runs} SA runs x "
        f"{len(OBJECTIVES)} objectives, simulate {cfg.simulate and list(cfg.sim_objectives)}, "
        f"{cfg.workers} workers")
    result = run_experiment(cfg, log=say)
    write_outputs(result, out, Path(args.docs), cmd, log=say)
    t = summarize(all_runs(result), "sa", "deviation")
    say(f"headline (detected map): SA deviation from {cfg.mission.requirement_m:.0f} m avg/min/max "
        f"{fmt(t['avg_dev_m'])}/{fmt(t['min_dev_m'])}/{fmt(t['max_dev_m'])} m (paper "
        f"{PAPER['avg_dev_m']}/{PAPER['min_dev_m']}/{PAPER['max_dev_m']}), unique start-goals "
        f"{t['unique_start_goals']} of {t['planned']}, unique paths {t['unique_paths']} of "
        f"{t['planned']}; {result['wall_s']:.0f} s")
    return 0


def table1_main(argv: Sequence[str] | None = None) -> int:
    """``python bench/table1.py [options]``: the same as ``rover-mission bench table1``."""
    from sim.cli import Parser

    p = Parser(prog="table1", description=TITLE)
    add_arguments(p)
    args = p.parse_args(argv)
    try:
        cmd = shlex.join(["python", "bench/table1.py", *(sys.argv[1:] if argv is None
                                                          else argv)])
        return main_from_args(args, cmd)
    except InputError as exc:
        print(f"table1: error: {exc}", file=sys.stderr)
        return 2


def register(sub: Any) -> None:
    p = sub.add_parser("bench", help=COMMANDS["bench"],
                       description=__doc__)
    which = p.add_subparsers(dest="bench", metavar="BENCH", required=True)
    t = which.add_parser("table1", help="Table I, Figs. 5-6, detection and closed-loop figures",
                         description=__doc__)
    add_arguments(t)

    def run(args: argparse.Namespace) -> int:
        return main_from_args(args, "rover-mission bench table1")

    t.set_defaults(func=run)
