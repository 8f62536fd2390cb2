"""What the campaign benchmarks share (not a benchmark itself): the small task grid they time,
from the same command-line options, and the machine's ceiling for N worker processes.

    from campaign_common import add_grid_arguments, cpu_ceiling, grid_from_args
"""

from __future__ import annotations

import argparse
import multiprocessing
import time
from typing import Any

from sim.studies.campaign import CampaignGrid

# LZ candidates of a benchmark task: fewer than a mission's 10,000, so a task takes seconds.
BENCH_CANDIDATES = 2000


def add_grid_arguments(ap: argparse.ArgumentParser) -> None:
    """``--tasks``, ``--extent-m``, ``--requirement-m``, ``--band`` and ``--hidden-rocks``:
    small built-in scenes by default (512 m site, 100 m requirement, LZ band 70-180 m)."""
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--extent-m", type=float, default=512.0)
    ap.add_argument("--requirement-m", type=float, default=100.0)
    ap.add_argument("--band", default="70,180")
    ap.add_argument("--hidden-rocks", type=int, default=1)


def mission_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The ``[mission]`` overrides of a task: the requirement and the LZ band."""
    inner, outer = (float(v) for v in args.band.split(","))
    return {"requirement_m": args.requirement_m,
            "band": {"inner_m": inner, "outer_m": outer, "candidates": BENCH_CANDIDATES}}


def grid_from_args(args: argparse.Namespace, seeds: tuple[int, ...] | None = None
                   ) -> CampaignGrid:
    """The grid of distinct built-in scenes (seeds ``1..--tasks`` unless ``seeds``), one
    task each."""
    return CampaignGrid(scene_seeds=seeds or tuple(range(1, args.tasks + 1)),
                        extent_m=args.extent_m, hidden_rocks=(args.hidden_rocks,),
                        mission=mission_from_args(args))


def _burn(n: int) -> float:
    t = time.perf_counter()
    x = 0
    for i in range(n):
        x += i
    return time.perf_counter() - t


def cpu_ceiling(workers: int, n: int = 10_000_000) -> float:
    """Throughput ratio of a CPU-bound pure-Python loop in ``workers`` processes against 1:
    what this machine allows any ``workers``-process engine at best (``workers`` on as many
    free cores)."""
    one = _burn(n)
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        t = time.perf_counter()
        pool.map(_burn, [n] * workers)
        many = time.perf_counter() - t
    return workers * one / many
