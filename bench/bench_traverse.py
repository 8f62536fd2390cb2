"""Wall time of the default simulated traverse (built-in scene seed 0, default plan, 3 hidden
rocks, seed 0), against the same drive with bare physics (no rock geoms, no sensing, no
replanning: the original polyline followed blind) and against raw stepping of the full arena
(no control at all), all in this process. Target: the whole default traverse in <= 15 s wall.

    /work/venv/bin/python bench/bench_traverse.py [--hidden-rocks 3] [--sim-seed 0] [plan options]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.arena import Rocks
from sim.commands.plan import add_plan_arguments, make_plan
from sim.task import Mission, SimConfig, inputs_from_plan


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hidden-rocks", type=int, default=3)
    ap.add_argument("--sim-seed", type=int, default=0)
    add_plan_arguments(ap)
    args = ap.parse_args()
    t = time.perf_counter()
    plan, _, _ = make_plan(args)
    print(f"plan (scene + planner): {time.perf_counter() - t:.2f} s; "
          f"route {plan.length_m:.1f} m")
    inputs = inputs_from_plan(plan, plan.scene)

    t = time.perf_counter()
    full = Mission(inputs, hidden_rocks=args.hidden_rocks, seed=args.sim_seed)
    setup = time.perf_counter() - t
    res = full.run()
    rep = res.report
    steps = rep.physics_steps
    print(f"full traverse: verdict {rep.verdict}, pass {rep.passed}, odometer "
          f"{rep.odometer_m:.1f} m, {len(rep.replans)} replans, {rep.arena['rock_geoms']} rock "
          f"geoms, {rep.scans} scans")
    print(f"  setup {setup:.2f} s; drive {rep.wall_time_s:.2f} s wall for {rep.sim_time_s:.0f} s "
          f"sim = {steps / rep.wall_time_s:,.0f} steps/s, real-time factor "
          f"{rep.real_time_factor:.0f}x; whole traverse {setup + rep.wall_time_s:.2f} s "
          f"(target <= 15 s)")

    bare_in = dataclasses.replace(inputs, rocks=Rocks(*(np.zeros(0),) * 4))
    bare = Mission(bare_in, hidden_rocks=0, seed=args.sim_seed,
                   config=SimConfig(sensing=False))
    brep = bare.run().report
    print(f"bare physics (no rocks, no sensing): {brep.wall_time_s:.2f} s wall for "
          f"{brep.sim_time_s:.0f} s sim = {brep.physics_steps / brep.wall_time_s:,.0f} steps/s, "
          f"{brep.real_time_factor:.0f}x real time; full / bare wall = "
          f"{rep.wall_time_s / brep.wall_time_s:.2f}x, per step "
          f"{(rep.wall_time_s / steps) / (brep.wall_time_s / brep.physics_steps):.2f}x")

    # Raw stepping of the full arena (rocks, no control, no sensing): the physics floor.
    w = full.world
    lz = inputs.waypoints_m[0]
    w.place_rover(float(lz[0]), float(lz[1]), 0.0, settle_s=0.1)
    w.rover.drive(0.3, 0.0)
    n = min(steps, 40_000) // 10
    t = time.perf_counter()
    for _ in range(n):
        w.step(10)
    raw = n * 10 / (time.perf_counter() - t)
    print(f"raw mj_step on the full arena: {raw:,.0f} steps/s; the mission loop runs at "
          f"{steps / rep.wall_time_s / raw:.2f}x of it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
