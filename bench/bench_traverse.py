"""Wall time of the default simulated traverse (built-in scene seed 0, default plan, 3 hidden
rocks, seed 0), against, in this process: the same drive with bare physics (no rock geoms, no
sensing, no replanning: the original polyline followed blind), the same traverse with every
rock in one world (``tile_m = 0``: what the rock tiles save), and raw stepping (no control at
all) of a tile world, of the one-world arena and of the bare terrain. Target: the whole default
traverse (setup + drive) in <= 15 s wall on one core, and within 3x the CPU time of the bare
drive (issue 14: whatever the onboard navigation costs).

CPU seconds are printed beside wall seconds: on a shared machine wall time includes waiting
for a core, CPU time does not. ``uptime`` before a run gives the load.

    .venv/bin/python bench/bench_traverse.py [--hidden-rocks 3] [--sim-seed 0]
        [--skip-compare] [plan options]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.arena import Arena, Rocks
from sim.cli.plan import add_plan_arguments, run_spec
from sim.episode import Mission, MissionInputs, SimConfig, inputs_from_plan
from sim.studies.run_once import run_once
from sim.world import World


def traverse(inputs: MissionInputs, hidden: int, seed: int, cfg: SimConfig | None = None
             ) -> tuple[Mission, dict[str, float], object]:
    """Set up and run one mission; returns it, its timings and the report."""
    t, c = time.perf_counter(), time.process_time()
    mission = Mission(inputs, hidden_rocks=hidden, seed=seed, config=cfg)
    setup_wall, setup_cpu = time.perf_counter() - t, time.process_time() - c
    c = time.process_time()
    rep = mission.run().report
    drive_cpu = time.process_time() - c
    return mission, {"setup_wall": setup_wall, "setup_cpu": setup_cpu,
                     "drive_wall": rep.wall_time_s, "drive_cpu": drive_cpu,
                     "whole_wall": setup_wall + rep.wall_time_s,
                     "whole_cpu": setup_cpu + drive_cpu}, rep


def raw_steps_per_s(world: World, xy: np.ndarray, steps: int = 20_000) -> float:
    """mj_step rate (CPU time) of a world with the rover driving straight from ``xy``."""
    world.place_rover(float(xy[0]), float(xy[1]), 0.0, settle_s=0.1)
    world.rover.drive(0.3, 0.0)
    c = time.process_time()
    for _ in range(steps // 10):
        world.step(10)
    return steps / (time.process_time() - c)


def describe(label: str, rep: object, tm: dict[str, float]) -> None:
    steps = rep.physics_steps
    print(f"{label}: verdict {rep.verdict}, pass {rep.passed}, odometer {rep.odometer_m:.1f} m, "
          f"{len(rep.replans)} replans, {rep.scans} scans, {rep.control_steps} control steps, "
          f"{rep.arena['rock_geoms']} rocks as geoms (at most "
          f"{rep.arena['rock_geoms_per_world_max']} per world, {rep.arena['tile_worlds']} "
          f"worlds)")
    print(f"  setup {tm['setup_wall']:.2f} s; drive {tm['drive_wall']:.2f} s wall "
          f"({tm['drive_cpu']:.2f} s CPU) for {rep.sim_time_s:.0f} s sim = "
          f"{steps / tm['drive_wall']:,.0f} steps/s, real-time factor "
          f"{rep.real_time_factor:.0f}x; whole traverse {tm['whole_wall']:.2f} s wall "
          f"({tm['whole_cpu']:.2f} s CPU)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hidden-rocks", type=int, default=3)
    ap.add_argument("--sim-seed", type=int, default=0)
    ap.add_argument("--skip-compare", action="store_true",
                    help="only the default traverse and the bare drive")
    add_plan_arguments(ap)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    t = time.perf_counter()
    spec, _ = run_spec(args, with_sim=False)
    res = run_once(spec)
    plan = res.plan
    print(f"plan (scene + planner): {time.perf_counter() - t:.2f} s; "
          f"route {plan.length_m:.1f} m")
    inputs = inputs_from_plan(plan, res.scene)

    full, tm, rep = traverse(inputs, args.hidden_rocks, args.sim_seed)
    describe("default traverse", rep, tm)
    print(f"  target <= 15 s wall: {'met' if tm['whole_wall'] <= 15.0 else 'NOT met'}")

    bare_in = dataclasses.replace(inputs, rocks=Rocks(*(np.zeros(0),) * 4))
    _, btm, brep = traverse(bare_in, 0, args.sim_seed, SimConfig(sensing=False, tile_m=0))
    per_step = (tm["drive_cpu"] / rep.physics_steps) / (btm["drive_cpu"] / brep.physics_steps)
    print(f"bare physics (no rocks, no sensing): {btm['drive_wall']:.2f} s wall "
          f"({btm['drive_cpu']:.2f} s CPU) for {brep.sim_time_s:.0f} s sim = "
          f"{brep.physics_steps / btm['drive_wall']:,.0f} steps/s, "
          f"{brep.real_time_factor:.0f}x real time; default / bare: whole traverse "
          f"{tm['whole_cpu'] / btm['whole_cpu']:.2f}x CPU, per physics step {per_step:.2f}x")
    ratio = tm["whole_cpu"] / btm["whole_cpu"]
    print(f"  target <= 3x the bare drive (CPU, whole traverse): "
          f"{'met' if ratio <= 3.0 else 'NOT met'} ({ratio:.2f}x)")
    if args.skip_compare:
        return 0

    one, otm, orep = traverse(inputs, args.hidden_rocks, args.sim_seed, SimConfig(tile_m=0))
    describe("same traverse, every rock in one world (tile_m = 0)", orep, otm)
    print(f"  tiles / one world: whole traverse {tm['whole_cpu'] / otm['whole_cpu']:.2f}x CPU; "
          f"same outcome: {orep.verdict == rep.verdict} (odometer "
          f"{orep.odometer_m - rep.odometer_m:+.3f} m, replans "
          f"{len(orep.replans) - len(rep.replans):+d})")

    # Raw stepping: the physics floor of each kind of world, from the LZ.
    lz = inputs.waypoints_m[0]
    bare_world = World(Arena(full.terrain))
    base = raw_steps_per_s(bare_world, lz)
    tile = raw_steps_per_s(full.tiles.world(full.tiles.key_at(*lz)), lz)
    single = raw_steps_per_s(one.world, lz)
    print(f"raw mj_step (CPU): bare terrain {base:,.0f} steps/s; LZ tile world {tile:,.0f} "
          f"({tile / base:.2f}x); one world with all {len(one.rocks)} rocks {single:,.0f} "
          f"({single / base:.2f}x)")
    print(f"the default mission loop runs at {rep.physics_steps / tm['drive_cpu'] / tile:.2f}x "
          f"of raw tile stepping (CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
