"""``rover-mission run``: plan, then simulate the plan, in one process (the built-in default
scene when no image is given). Writes the plan product (plan.json, its rasters,
plan_overlay.png), report.json, track.npz and the replay mission.rrd into one run folder; exit
0 only when the simulated traverse passes."""

from __future__ import annotations

import argparse
from typing import Any

from sim.cli import COMMANDS
from sim.cli._common import run_dir, say
from sim.cli.plan import add_plan_arguments, run_spec, write_plan, write_replay
from sim.cli.simulate import add_sim_arguments, write_results


def register(sub: Any) -> None:
    p = sub.add_parser("run", help=COMMANDS["run"],
                       description=__doc__)
    add_plan_arguments(p)  # includes --seed, used for the plan and the hidden rocks
    add_sim_arguments(p, with_seed=False, with_dem=False)  # --dem is a plan argument
    p.add_argument("--out", help="run folder (default logs/run-<time>)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from sim.studies.run_once import RunResult, run_once

    spec, provenance = run_spec(args, with_sim=True)
    out = run_dir(args.out, "run")
    say(f"planning: optimizer {spec.mission.optimizer}, objective {spec.mission.objective}, "
        f"requirement {spec.mission.requirement_m:g} m")
    saved: dict[str, str] = {}

    def on_stage(name: str, r: RunResult) -> None:
        if name == "plan":  # the plan is on disk before the drive starts
            say(r.plan.summary())
            saved["recording_id"] = write_plan(r, provenance, out)
        elif name == "setup":
            say(f"simulation: {len(r.inputs.waypoints_m)} waypoints, "
                f"{r.inputs.planned_length_m:.1f} m planned, {spec.sim.hidden_rocks} hidden "
                f"rocks on the route (seed {spec.sim.seed}); terrain: {r.inputs.terrain_source}")

    result = run_once(spec, log=say, progress=True, on_stage=on_stage)
    code = write_results(result, out)
    if not args.no_replay:
        write_replay(out / "mission.rrd", result, saved["recording_id"])
    return code
