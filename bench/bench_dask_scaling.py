"""Campaign scaling on a Dask cluster started by hand, as a user would: tasks per minute with
1 and 2 (or ``--workers``) single-threaded worker processes, and the scaling efficiency
(rate with N workers / (N x the rate with 1)).

For each worker count this starts ``dask scheduler --port P`` and ``dask worker
tcp://127.0.0.1:P --nworkers N --nthreads 1`` as separate commands (what a user types in two
terminals), runs the campaign engine against ``--scheduler`` (``run_campaign``), then stops
both. Workers read each scene from the scene cache (``ROVER_MISSION_SCENE_CACHE``, a folder
here warmed first, shared by the workers of this machine) or build it: a task sends only its
parameter dict (its pickled size is printed), never a scene. A warm-up task per worker runs
before each timed campaign, so imports and compiled kernels are loaded.

Tasks: distinct small built-in scenes by default (512 m site, 100 m requirement: a few
seconds each), ``--extent-m 2560 --requirement-m 550 --band 250,750`` for default-size ones.
A machine's ceiling is printed too: a CPU-bound loop in N processes against 1 (N on N free
cores; less when the cores are shared with other work), and the median CPU seconds per task
with N workers against 1 (load distorts it far less than wall rates).

    python bench/bench_dask_scaling.py [--tasks 8] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import os
import pickle
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from campaign_common import add_grid_arguments, cpu_ceiling, grid_from_args

from sim.studies.campaign import (
    EngineOptions,
    TaskOptions,
    expand_grid,
    run_campaign,
    run_task,
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask() -> str:
    exe = Path(sys.executable).with_name("dask")
    found = str(exe) if exe.exists() else shutil.which("dask")
    if not found:
        raise SystemExit("the dask command is not installed (pip install 'dask[distributed]')")
    return found


class HandCluster:
    """``dask scheduler`` and ``dask worker`` as two child commands; stopped on exit."""

    def __init__(self, workers: int, env: dict[str, str], log_dir: Path) -> None:
        self.port = _free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        dask = _dask()
        self.logs = [open(log_dir / f"scheduler-{workers}.log", "w"),
                     open(log_dir / f"worker-{workers}.log", "w")]
        self.procs = [subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(self.port),
             "--no-dashboard"], stdout=self.logs[0], stderr=subprocess.STDOUT, env=env)]
        time.sleep(1.0)
        self.procs.append(subprocess.Popen(
            [dask, "worker", self.address, "--nworkers", str(workers), "--nthreads", "1",
             "--no-dashboard", "--memory-limit", "0"], stdout=self.logs[1],
            stderr=subprocess.STDOUT, env=env))
        self.workers = workers

    def wait(self, timeout_s: float = 300.0) -> None:
        from distributed import Client

        with Client(self.address, timeout=60, set_as_default=False) as c:
            c.wait_for_workers(self.workers, timeout=timeout_s)

    def close(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in reversed(self.procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
        for f in self.logs:
            f.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_grid_arguments(ap)
    ap.add_argument("--workers", default="1,2", help="worker counts, comma-separated")
    args = ap.parse_args()
    counts = [int(v) for v in args.workers.split(",")]
    tasks = expand_grid(grid_from_args(args))
    warm = expand_grid(grid_from_args(args, tuple(range(101, 101 + max(counts)))))
    topts = TaskOptions(timeout_s=0, replay_sample=0.0)
    payload = len(pickle.dumps((run_task, tasks[0], topts)))
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (the cores "
          f"are shared with other work: rates and efficiency are this machine's, now)")
    print(f"{len(tasks)} tasks ({args.extent_m:g} m scenes, {args.requirement_m:g} m "
          f"requirement); a task sends {payload} bytes (function, parameters, options): "
          f"workers read scenes from the cache or build them")
    rate: dict[int, float] = {}
    cpu: dict[int, float] = {}
    with tempfile.TemporaryDirectory(prefix="bench-dask-") as tmp:
        tmpd = Path(tmp)
        env = {**os.environ, "ROVER_MISSION_SCENE_CACHE": str(tmpd / "cache"),
               "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
        os.environ["ROVER_MISSION_SCENE_CACHE"] = env["ROVER_MISSION_SCENE_CACHE"]
        from sim.scene import SceneParams
        from sim.scene.cache import SceneCache

        cache = SceneCache(env["ROVER_MISSION_SCENE_CACHE"])
        t = time.perf_counter()
        for p in tasks + warm:
            cache.image(cache.scene(SceneParams(seed=p["scene_seed"], extent_m=args.extent_m)),
                        p["sun_elevation_deg"], p["sun_azimuth_deg"])
        print(f"  scene cache warmed: {cache.stats.scene_builds} scenes in "
              f"{time.perf_counter() - t:.1f} s")
        base = {"progress": False, "timeout_s": 0.0, "replay_sample": 0.0}
        for n in counts:
            cl = HandCluster(n, env, tmpd)
            try:
                t = time.perf_counter()
                cl.wait()
                start = time.perf_counter() - t
                opts = EngineOptions(scheduler=cl.address, **base)
                t = time.perf_counter()
                run_campaign(warm[:n], tmpd / f"warm-{n}", opts, log=lambda m: None)
                warmup = time.perf_counter() - t
                t = time.perf_counter()
                run = run_campaign(tasks, tmpd / f"run-{n}", opts, log=lambda m: None)
                wall = time.perf_counter() - t
            finally:
                cl.close()
            if not run.complete:
                raise SystemExit(f"the {n}-worker campaign did not finish every task")
            rate[n] = 60.0 * len(tasks) / wall
            tp = run.summary["throughput"]
            cpu[n] = tp["task_cpu_s"]["median"]
            causes = ", ".join(f"{c} {v}" for c, v in run.summary["causes"].items() if v)
            print(f"  {n} worker{'s' if n > 1 else ' '}: {wall:6.1f} s, {rate[n]:5.1f} tasks/min"
                  f", task median {tp['task_wall_s']['median']:.1f} s, "
                  f"{tp['runs_per_core_hour']:.0f} runs per core-hour, task CPU median "
                  f"{cpu[n]:.1f} s ({tp['runs_per_cpu_hour']:.0f} runs per CPU-hour), worker peak "
                  f"{tp['worker_peak_mb']:.0f} MB; cluster up in {start:.1f} s, warm-up "
                  f"{warmup:.1f} s; {causes}")
    one = rate.get(1)
    for n in counts:
        if one and n > 1:
            print(f"  scaling 1 -> {n} workers: {rate[n] / one:.2f}x tasks/min, efficiency "
                  f"{rate[n] / (n * one):.0%}; this machine's ceiling now (a CPU-bound loop "
                  f"in {n} processes vs 1): {cpu_ceiling(n):.2f}x; task CPU median "
                  f"{cpu[1]:.1f} -> {cpu[n]:.1f} s (the same work per task: what scales is "
                  f"the cores a cluster has free)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
