"""Throughput of the campaign engine on this machine: tasks per minute on 1 and 2 local Dask
workers (the scaling ratio), and the engine's per-task overhead against a plain serial loop of
the same tasks in this process (the baseline), all measured here, one after the other.

Tasks: distinct built-in scenes (seeds 1..N, so no plan is shared and the per-process plan
cache is off in every mode), small by default (512 m site, 100 m requirement, LZ band
70-180 m: a task takes ~1-3 s); ``--extent-m 640 --requirement-m 130 --band 60,200`` gives
~6 s tasks. The scene cache is off here (see bench_throughput.py for it). A second part times
near-empty tasks (a function returning a stub row) to isolate the bookkeeping: part files, the
scheduler round trip.

    python bench/bench_campaign.py [--tasks 8] [--extent-m 512] ...
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
# Every mode builds its scenes (the scene cache would let the later modes read what the
# first built, and the comparison is of the engines); bench_throughput.py measures the cache.
os.environ["ROVER_MISSION_SCENE_CACHE"] = "off"

from campaign_common import add_grid_arguments, cpu_ceiling, grid_from_args

from sim.studies.campaign import (
    CampaignGrid,
    EngineOptions,
    TaskOptions,
    expand_grid,
    run_campaign,
    run_task,
    task_key,
)


def stub_task(params: dict, options: TaskOptions) -> dict:
    """A near-empty task with a real row shape (key, cause, times)."""
    now = time.time()
    return {"row": {"key": task_key(params), "cause": "pass", "passed": True, "wall_s": 0.0,
                    "started_unix_s": now, "finished_unix_s": now}, "replay": None}


def timed_campaign(tasks: list[dict], opts: EngineOptions, task_fn=run_task) -> float:
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as d:
        t = time.perf_counter()
        run = run_campaign(tasks, d, opts, task_fn=task_fn, log=lambda m: None)
        wall = time.perf_counter() - t
        assert run.complete and run.ran == len(tasks), "campaign did not finish every task"
    return wall


def dask_walls(tasks: list[dict], warm: list[dict], workers: int, base: dict
               ) -> tuple[float, float, float]:
    """(cluster start s, warm-up campaign s, measured campaign s) on a fresh local cluster;
    the warm-up runs one task per worker so the measured run sees warm processes."""
    from distributed import Client, LocalCluster

    t = time.perf_counter()
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    Client(cluster, set_as_default=False).wait_for_workers(workers)
    start = time.perf_counter() - t
    try:
        opts = EngineOptions(scheduler=cluster.scheduler_address, **base)
        warmup = timed_campaign(warm[:workers], opts)
        wall = timed_campaign(tasks, opts)
    finally:
        cluster.close()
    return start, warmup, wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(ap)
    ap.add_argument("--stub-tasks", type=int, default=60)
    args = ap.parse_args()
    grid = grid_from_args(args)
    tasks = expand_grid(grid)
    n = len(tasks)
    topts = TaskOptions(timeout_s=0, replay_sample=0.0, cache_plans=False)
    base = {"progress": False, "timeout_s": 0.0, "replay_sample": 0.0, "cache_plans": False}

    run_task(tasks[0], topts)  # warm this process (imports, numba caches) before timing
    t = time.perf_counter()
    causes = [run_task(p, topts)["row"]["cause"] for p in tasks]
    loop = time.perf_counter() - t
    print(f"{n} tasks ({args.extent_m:g} m scenes, {args.requirement_m:g} m requirement); "
          f"causes: {', '.join(f'{c} {causes.count(c)}' for c in sorted(set(causes)))}")
    print(f"  plain serial loop (baseline)  {loop:7.1f} s  {60 * n / loop:6.1f} tasks/min")
    wall = timed_campaign(tasks, EngineOptions(engine="serial", **base))
    print(f"  serial engine                 {wall:7.1f} s  {60 * n / wall:6.1f} tasks/min  "
          f"overhead {(wall - loop) / n:+6.2f} s/task  ({wall / loop:.2f}x the loop)")
    warm = expand_grid(dataclasses.replace(grid, scene_seeds=(101, 102)))
    rate = {}
    for w in (1, 2):
        start, warmup, wall = dask_walls(tasks, warm, w, base)
        rate[w] = 60 * n / wall
        print(f"  dask, {w} worker{'s' if w > 1 else ' '}                {wall:7.1f} s  "
              f"{rate[w]:6.1f} tasks/min  overhead {(wall - loop) / n:+6.2f} s/task  "
              f"({wall / loop:.2f}x the loop); cluster start {start:.1f} s, warm-up "
              f"{warmup:.1f} s")
    print(f"  scaling 1 -> 2 workers: {rate[2] / rate[1]:.2f}x tasks/min; this machine's "
          f"ceiling (a CPU-bound loop in 2 processes vs 1): {cpu_ceiling(2):.2f}x")

    m = args.stub_tasks
    stubs = expand_grid(CampaignGrid(scene_seeds=tuple(range(m))), validate=False)
    print(f"{m} near-empty tasks (bookkeeping only; dask includes starting the cluster):")
    for name, opts in (("serial engine", EngineOptions(engine="serial", **base)),
                       ("dask, 1 worker", EngineOptions(workers=1, **base)),
                       ("dask, 2 workers", EngineOptions(workers=2, **base))):
        wall = timed_campaign(stubs, opts, task_fn=stub_task)
        print(f"  {name:<29} {wall:7.2f} s  {1000 * wall / m:7.1f} ms/task")
    return 0


if __name__ == "__main__":
    sys.exit(main())
