"""``rover-mission campaign``: a Monte Carlo validation campaign, many plan-and-simulate runs
over a grid of scenes, plans and hidden-obstacle draws, on this machine's cores (a local Dask
cluster), an existing Dask cluster (--scheduler) or a plain loop (--workers 0). Results go to
OUT/results.parquet (streamed as OUT/parts/*.parquet), OUT/summary.json and, for failed runs
and a sample of passes, OUT/replays/<key>.rrd. Run the same command again to resume.
Exit 0 when every task of the grid has a result, 1 otherwise, 130 when interrupted.

A Dask scheduler (--scheduler) and its workers are trusted code: results come back as
pickles, and unpickling runs whatever the sender chose. Connect only to a cluster you control,
over TLS (--tls-ca-file, --tls-cert, --tls-key) when it is not on this machine."""

from __future__ import annotations

import argparse
import dataclasses
import math
from typing import Any

from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG
from sim.cli import COMMANDS
from sim.cli._common import existing_file, finite_float, int_in, nonneg_float, run_dir, say


def _list(cast: Any) -> Any:
    def parse(text: str) -> tuple:
        try:
            vals = tuple(cast(v) for v in text.split(",") if v.strip())
            if cast is float and not all(math.isfinite(v) for v in vals):
                raise ValueError
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a comma list of {cast.__name__}, got {text!r}") from None
        if not vals:
            raise argparse.ArgumentTypeError("expected at least one value")
        return vals
    return parse


def register(sub: Any) -> None:
    p = sub.add_parser("campaign", help=COMMANDS["campaign"],
                       description=__doc__)
    p.add_argument("--spec", metavar="TOML", type=existing_file,
                   help="campaign file ([grid], [scene], [mission], "
                   "[sim], [run]); options given here override it")
    g = p.add_argument_group("grid (comma lists; the product is run)")
    g.add_argument("--scene-seeds", type=_list(int), help="built-in scene seeds (default 0)")
    g.add_argument("--sun-elevations", type=_list(float), metavar="DEG",
                   help=f"sun elevations (default {DEFAULT_SUN_ELEVATION_DEG:g})")
    g.add_argument("--sun-azimuths", type=_list(float), metavar="DEG",
                   help=f"sun azimuths, clockwise from north (default "
                   f"{DEFAULT_SUN_AZIMUTH_DEG:g})")
    g.add_argument("--rock-k", type=_list(float), metavar="K",
                   help="Golombek-Rapp rock abundance k (default 0.04)")
    g.add_argument("--planner-seeds", type=_list(int), help="planner seeds (default 0)")
    g.add_argument("--optimizers", type=_list(str), help="field, sa, exhaustive (default field)")
    g.add_argument("--hidden-rocks", type=_list(int), metavar="N",
                   help="rocks put on the route per run (default 3)")
    g.add_argument("--draws", type=int_in(1, 10**15), metavar="N",
                   help="hidden-rock draws per plan: draw seeds 0..N-1 (default 1)")
    g.add_argument("--draw-seeds", type=_list(int), help="explicit draw seeds (instead of --draws)")
    c = p.add_argument_group("constants")
    c.add_argument("--extent-m", type=finite_float, help="scene side in metres (default 2560)")
    c.add_argument("--mpp", type=finite_float, help="scene metres per pixel (default 1)")
    c.add_argument("--requirement-m", type=finite_float, help="traverse requirement (default 550)")
    c.add_argument("--band", metavar="INNER,OUTER", help="LZ band radii in metres "
                   "(default 250,750)")
    c.add_argument("--candidates", type=int_in(1, 1_000_000), help="LZ candidates (default 10000)")
    e = p.add_argument_group("engine (not part of the task keys)")
    e.add_argument("--workers", type=int_in(0, 1024),
                   help="local Dask worker processes (default 2; 0 = "
                   "serial loop in this process)")
    e.add_argument("--engine", choices=("dask", "serial"), help="default dask")
    e.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="use an existing Dask cluster instead of starting one; the scheduler "
                   "is trusted code (results are pickles): connect only to your own, with "
                   "TLS off this machine")
    e.add_argument("--tls-ca-file", metavar="PEM", type=existing_file,
                   help="Dask TLS: certificate authority of the cluster")
    e.add_argument("--tls-cert", metavar="PEM", type=existing_file,
                   help="Dask TLS: this client's certificate")
    e.add_argument("--tls-key", metavar="PEM", type=existing_file,
                   help="Dask TLS: this client's private key")
    e.add_argument("--retry", type=int_in(0, 100), metavar="N",
                   help="run a task that timed out or errored up to N more times (also the "
                   "ones a previous run recorded so; default 0)")
    e.add_argument("--timeout-s", type=nonneg_float, help="wall-clock limit per task, 0 = none "
                   "(default 900)")
    e.add_argument("--max-tasks", type=int_in(0, 10**15), metavar="N",
                   help="run at most N new tasks, then stop (resume by running again)")
    e.add_argument("--replay-sample", type=finite_float, metavar="FRACTION",
                   help="fraction of passed runs that also get a replay (default 0.1; "
                   "failed runs always do)")
    e.add_argument("--flush-every", type=int_in(1, 10**6), metavar="N",
                   help="rows per part file (default 1)")
    e.add_argument("--no-progress", action="store_true", help="no progress bar")
    e.add_argument("--scene-cache", metavar="DIR", help="scene cache folder on the workers, or "
                   "'off' (default: $ROVER_MISSION_SCENE_CACHE, else ~/.cache/rover-mission)")
    e.add_argument("--dry-run", action="store_true", help="list the grid size and exit")
    p.add_argument("--out", help="campaign folder (default logs/campaign-<time>); give an "
                   "existing one to resume")
    p.set_defaults(func=main)


def build(args: argparse.Namespace) -> tuple[Any, Any]:
    """(CampaignGrid, EngineOptions) from the spec file and the options."""
    from sim.studies.campaign import CampaignGrid, EngineOptions, load_campaign_toml

    grid_kw, run = load_campaign_toml(args.spec) if args.spec else ({}, {})
    cli = {"scene_seeds": args.scene_seeds, "sun_elevations_deg": args.sun_elevations,
           "sun_azimuths_deg": args.sun_azimuths, "rock_k": args.rock_k,
           "planner_seeds": args.planner_seeds, "optimizers": args.optimizers,
           "hidden_rocks": args.hidden_rocks, "draw_seeds": args.draw_seeds,
           "extent_m": args.extent_m, "mpp": args.mpp}
    if args.draws is not None:
        if args.draw_seeds is not None:
            raise InputError("give --draws or --draw-seeds, not both")
        from sim.studies.campaign.grid import draw_seeds

        cli["draw_seeds"] = draw_seeds(args.draws)  # lazy when huge
    grid_kw.update({k: v for k, v in cli.items() if v is not None})
    mission = dict(grid_kw.get("mission", {}))
    if args.requirement_m is not None:
        mission["requirement_m"] = args.requirement_m
    if args.band is not None or args.candidates is not None:
        band = dict(mission.get("band", {}))
        if args.band is not None:
            parts = args.band.split(",")
            try:
                if len(parts) != 2:
                    raise ValueError
                band["inner_m"], band["outer_m"] = float(parts[0]), float(parts[1])
            except ValueError:
                raise InputError(f"--band {args.band!r}: expected INNER,OUTER metres") from None
        if args.candidates is not None:
            band["candidates"] = args.candidates
        mission["band"] = band
    grid_kw["mission"] = mission
    grid = CampaignGrid(**grid_kw)
    for k, v in (("timeout_s", args.timeout_s), ("replay_sample", args.replay_sample),
                 ("workers", args.workers), ("scheduler", args.scheduler),
                 ("flush_every", args.flush_every), ("engine", args.engine),
                 ("scene_cache", args.scene_cache),
                 ("retry", args.retry), ("tls_ca_file", args.tls_ca_file),
                 ("tls_cert", args.tls_cert), ("tls_key", args.tls_key)):
        if v is not None:
            run[k] = v
    fields = {f.name for f in dataclasses.fields(EngineOptions)}
    opts = EngineOptions(**{k: v for k, v in run.items() if k in fields},
                         max_tasks=args.max_tasks, progress=not args.no_progress)
    return grid, opts


def main(args: argparse.Namespace) -> int:
    from sim.cli._common import check_out
    from sim.studies.campaign import format_summary, run_campaign
    from sim.studies.campaign.grid import iter_tasks, unique_size, validate_grid

    check_out(args.out)
    grid, opts = build(args)
    validate_grid(grid)
    if args.dry_run:  # counted, not expanded: bounded memory and time for any grid
        say(f"campaign: {unique_size(grid)} tasks (grid {grid.size})")
        return 0
    if opts.scheduler and opts.engine == "dask":
        from sim.studies.campaign.engine import CONNECT_TIMEOUT_S, check_reachable

        check_reachable(opts.scheduler, CONNECT_TIMEOUT_S)  # before the folder is made
    tasks = iter_tasks(grid, validate=False)
    out = run_dir(args.out, "campaign")  # locked; an existing campaign folder is resumed
    run = run_campaign(tasks, out, opts, log=say)
    say(format_summary(run.summary))
    say(f"this run: {run.ran} tasks run, {run.skipped} already done"
        + (f", {run.lost} lost (rerun to retry)" if run.lost else ""))
    for name, path in run.paths.items():
        say(f"{name:>8}: {path}")
    if not run.complete:
        say(f"incomplete: {run.summary['missing']} tasks left; run the same command with "
            f"--out {out} to resume")
    return 0 if run.complete else 1
