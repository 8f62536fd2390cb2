"""Campaign throughput figures, each as before -> after, all measured in this one run.

1. Campaign tasks on the default-size scene (2560 m at 1 m/px, 550 m requirement): the same
   grid (scene seeds x hidden-rock draws) in a fresh worker process per mode, one task after
   the other as a single-threaded Dask worker runs them: median task wall and CPU seconds, the
   stage medians, and the worker's peak resident memory.
   before: no scene cache (every process builds each scene it meets; the per-process plan
   cache shares a plan across draws, as it did); after: the scene cache warm (a scene built
   once on this machine, by an earlier campaign or another worker).
2. Whole-process ``rover-mission plan`` and ``run`` on the default scene (``--no-replay``
   unless ``--replay``; 3 runs each, median wall and CPU, peak memory): ``no-cache`` (with
   ``--no-cache-too``):
   ``--scene-cache off --overlay`` (the scene built and the overlay PNG written, as every run
   did); ``this``: the defaults with the scene cache warm (its first run also fills the
   planner's memo of the refined DTM); ``baseline`` (with ``--baseline DIR``): an earlier
   tree's code the same way, timed in the same minutes, and this tree's ratios against it.

Wall-clock figures depend on the machine's load; CPU time (user + system) much less, so both
are printed. The cache used is a temporary folder (warmed here), never the user's.

    python bench/bench_throughput.py [--seeds 0] [--draws 0,1,2] [--runs 3] [--skip-cli]
        [--skip-campaign] [--baseline DIR] [--replay]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

STAGES = ("scene_s", "render_s", "plan_s", "setup_s", "sim_s", "replay_s")


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(",") if v.strip())


def worker(mode: str, seeds: tuple[int, ...], draws: tuple[int, ...], cache: str) -> None:
    """Run the grid's tasks here, one after the other; print one JSON line of figures."""
    from sim.studies.campaign import CampaignGrid, TaskOptions, expand_grid, run_task

    tasks = expand_grid(CampaignGrid(scene_seeds=seeds, draw_seeds=draws))
    opts = TaskOptions(timeout_s=0, replay_sample=0.1,
                       scene_cache="off" if mode == "before" else cache)
    rows = [run_task(p, opts)["row"] for p in tasks]
    out = {"tasks": len(rows), "causes": [r["cause"] for r in rows],
           "wall_s": [r["time.task_wall_s"] for r in rows],
           "cpu_s": [r["time.task_cpu_s"] for r in rows],
           "peak_mb": max(r["time.worker_peak_mb"] for r in rows),
           "stages": {k: [r.get(f"time.{k}") for r in rows] for k in STAGES}}
    print("RESULT " + json.dumps(out), flush=True)


def _child(argv: list[str], env: dict[str, str]) -> tuple[float, float, float, str]:
    """(wall s, CPU s, peak MB, stdout) of one child process (its own rusage: os.wait4)."""
    t0 = time.perf_counter()
    # A neutral working directory: ``python -c`` puts it ahead of PYTHONPATH on sys.path, so
    # started from a checkout the child would import that checkout, not the tree it times.
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env,
                         text=True, cwd=tempfile.gettempdir())
    assert p.stdout is not None
    text = p.stdout.read()
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.perf_counter() - t0
    if p.returncode not in (0, 1):  # run exits 1 on a failed traverse: still a figure
        raise SystemExit(f"{' '.join(argv)} failed ({p.returncode}):\n{text[-2000:]}")
    return wall, ru.ru_utime + ru.ru_stime, ru.ru_maxrss / 1024.0, text


def _med(v: list[float | None]) -> float | None:
    v = [x for x in v if x is not None]
    return statistics.median(v) if v else None


def _fmt(v: float | None, unit: str = "s") -> str:
    return "   -" if v is None else f"{v:6.1f} {unit}"


def warm_cache(cache: str, seeds: tuple[int, ...], env: dict[str, str]) -> float:
    """Build the scenes and their default-sun images into ``cache`` (a child process)."""
    code = ("from sim.scene.cache import SceneCache; from sim.scene import SceneParams; "
            f"c = SceneCache({cache!r}); "
            f"[c.image(c.scene(SceneParams(seed=s)), 30.0, 125.0) for s in {list(seeds)!r}]")
    warm = [sys.executable, "-c", code]
    return _child(warm, env)[0]


def campaign_part(args: argparse.Namespace, env: dict[str, str], cache: str) -> None:
    base = [sys.executable, str(Path(__file__).resolve()), "--seeds", args.seeds,
            "--draws", args.draws,
            "--cache", cache]
    print(f"campaign tasks: default-size scene, seeds {args.seeds}, draws {args.draws}, "
          f"one worker process per mode")
    w = warm_cache(cache, _ints(args.seeds), env)
    print(f"  (scene cache warmed in {w:.1f} s: what an earlier campaign or worker leaves)")
    res = {}
    for mode in ("before", "after"):
        _, _, _, text = _child([*base, "--worker", mode], env)
        line = [x for x in text.splitlines() if x.startswith("RESULT ")]
        if not line:
            raise SystemExit(f"worker {mode} printed no result:\n{text[-2000:]}")
        res[mode] = json.loads(line[-1][7:])
    for mode in ("before", "after"):
        r = res[mode]
        st = "  ".join(f"{k[:-2]} {_med(v) or 0:.1f}" for k, v in r["stages"].items())
        print(f"  {mode:<6} task median {_fmt(_med(r['wall_s']))} wall, "
              f"{_fmt(_med(r['cpu_s']))} CPU; worker peak {r['peak_mb']:5.0f} MB; "
              f"stage medians s: {st}; causes {','.join(r['causes'])}")
    b, a = res["before"], res["after"]
    print(f"  task median wall {_med(b['wall_s']):.1f} -> {_med(a['wall_s']):.1f} s, CPU "
          f"{_med(b['cpu_s']):.1f} -> {_med(a['cpu_s']):.1f} s; worker peak "
          f"{b['peak_mb']:.0f} -> {a['peak_mb']:.0f} MB; runs per core-hour "
          f"{3600 * len(b['wall_s']) / sum(b['wall_s']):.0f} -> "
          f"{3600 * len(a['wall_s']) / sum(a['wall_s']):.0f} (by task wall)")


def cli_part(args: argparse.Namespace, env: dict[str, str], cache: str) -> None:
    """Whole-process ``plan`` and ``run``: without the scene cache (what every run did before
    it), this tree with the cache warm, and with ``--baseline`` an earlier tree's code on
    its own warm cache, with this tree's ratios against it (same machine, same minutes)."""
    exe = [sys.executable, "-c", "import sys; from sim.cli import main; sys.exit(main())"]
    extra = [] if args.replay else ["--no-replay"]
    trees = [("this", env, ["--scene-cache", cache], cache)]
    if args.no_cache_too:
        trees.insert(0, ("no-cache", env, ["--scene-cache", "off", "--overlay"], cache))
    if args.baseline:
        base_cache = f"{cache}/baseline"  # its code's own keys, beside this tree's
        trees.insert(1, ("baseline", {**env, "PYTHONPATH": str(Path(args.baseline).resolve())},
                         ["--scene-cache", base_cache], base_cache))
    print(f"whole process, default scene, {args.runs} runs each ({' '.join(extra) or 'with replay'}"
          f"), median (the first run of a tree fills its cache's planner memo: walls listed)")
    for _, tenv, _, tcache in trees:
        warm_cache(tcache, (0,), tenv)
    with tempfile.TemporaryDirectory(prefix="bench-throughput-out-") as out:
        for cmd in ("plan", "run"):
            fig = {}
            for mode, tenv, flags, _ in trees:
                runs = [_child([*exe, cmd, *flags, *extra, "--out", f"{out}/{cmd}-{mode}-{i}"],
                               tenv) for i in range(args.runs)]
                fig[mode] = tuple(statistics.median(r[k] for r in runs) for k in range(3))
                print(f"  rover-mission {cmd:<4} {mode:<8} wall {fig[mode][0]:6.1f} s, CPU "
                      f"{fig[mode][1]:6.1f} s, peak {fig[mode][2]:5.0f} MB  (walls "
                      + ", ".join(f"{r[0]:.1f}" for r in runs) + ")")
            a = fig["this"]
            for ref in ("no-cache", "baseline"):
                if ref in fig:
                    b = fig[ref]
                    print(f"  rover-mission {cmd}: {ref} -> this: wall {b[0]:.1f} -> {a[0]:.1f} s "
                          f"({a[0] / b[0]:.2f}x), CPU {b[1]:.1f} -> {a[1]:.1f} s "
                          f"({a[1] / b[1]:.2f}x), peak {b[2]:.0f} -> {a[2]:.0f} MB")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0", help="scene seeds, comma-separated (default 0)")
    ap.add_argument("--draws", default="0,1,2", help="hidden-rock draw seeds (default 0,1,2)")
    ap.add_argument("--runs", type=int, default=3, help="whole-process runs per figure")
    ap.add_argument("--skip-cli", action="store_true", help="only the campaign figures")
    ap.add_argument("--skip-campaign", action="store_true", help="only the command figures")
    ap.add_argument("--baseline", metavar="DIR", help="an earlier tree of this project (e.g. "
                    "'git worktree add DIR REV' or 'git archive REV | tar -x -C DIR'): its "
                    "commands are timed beside this tree's, with ratios")
    ap.add_argument("--no-cache-too", action="store_true",
                    help="also time the commands with --scene-cache off --overlay")
    ap.add_argument("--replay", action="store_true",
                    help="time the commands with their replay (default: --no-replay)")
    ap.add_argument("--worker", choices=("before", "after"), help=argparse.SUPPRESS)
    ap.add_argument("--cache", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.worker, _ints(args.seeds), _ints(args.draws), args.cache)
        return 0
    load = os.getloadavg()[0]
    print(f"machine: {os.cpu_count()} cores, load average {load:.1f} at the start (other "
          f"work on the machine inflates wall times; CPU times much less)")
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": str(root)}
    with tempfile.TemporaryDirectory(prefix="bench-throughput-cache-") as cache:
        if not args.skip_campaign:
            campaign_part(args, env, cache)
        if not args.skip_cli:
            cli_part(args, env, cache)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
