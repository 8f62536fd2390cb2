"""The driven tilt on the built-in default scene before and after terrain-aware planning: the
same image (sun el 30 az 125), hidden rocks and draw as ``rover-mission run``, planned

- before: the paper's planner (``terrain.source = "none"``, ``goal.mode = "nearest-rim"``:
  no terrain, the rim cell nearest the LZ), as the default was before;
- after: the default planner on the scene's orbital DTM product (refined by the image's
  shading), goal a vantage;

each driven in MuJoCo and judged by the verdict that knows terrain. Prints per arm the plan
(length, worst slope on the planner's terrain and on the truth DEM along the route), the
verdict, and the tilt: median, p99, max, seconds above 10, 15 and 20 deg, where the worst was.

    .venv/bin/python bench/bench_tilt_default.py [--hidden-rocks 3] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.config import GoalConfig, MissionConfig, TerrainConfig
from planner.mission import plan_mission
from planner.terrain import slope_along, slope_deg, terrain_from_dem
from sim.episode import Mission, inputs_from_plan
from sim.scene import SceneParams, generate_scene, render_orbital
from sim.scene.dtm import orbital_dtm


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hidden-rocks", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0, help="plan and hidden-rock seed")
    args = ap.parse_args()
    scene = generate_scene(SceneParams())
    image = render_orbital(scene, 30.0, 125.0)
    truth = slope_deg(scene.surface_m(), scene.frame.mpp, 3.0)
    d = orbital_dtm(scene)
    dtm = terrain_from_dem(d.elevation_m, d.frame.mpp, scene.frame, d.description)
    arms = {"before": (MissionConfig(terrain=TerrainConfig(source="none"),
                                     goal=GoalConfig(mode="nearest-rim")), None),
            "after": (MissionConfig(), dtm)}
    for name, (cfg, terrain) in arms.items():
        t0 = time.perf_counter()
        plan = plan_mission(image, scene.frame.mpp, cfg, seed=args.seed, sun_elevation_deg=30.0,
                            terrain=terrain)
        t_plan = time.perf_counter() - t0
        _, along = slope_along(truth, plan.best.polyline_rc)
        rt = plan.route_terrain
        on_plan = "no terrain" if rt is None else f"{rt.worst_slope_deg:.1f} deg on its terrain"
        print(f"{name}: {plan.summary()}")
        print(f"  route worst slope {on_plan}, {along.max():.1f} deg on the truth DEM; "
              f"planned in {t_plan:.1f} s")
        t0 = time.perf_counter()
        res = Mission(inputs_from_plan(plan, scene), hidden_rocks=args.hidden_rocks,
                      seed=args.seed).run()
        rep = res.report
        tilt = np.degrees(res.steps.tilt_rad)
        tl = rep.tilt
        w = tl["worst"]
        above = ", ".join(f"{k} deg {v:.1f} s" for k, v in tl["seconds_above_deg"].items())
        print(f"  {rep.verdict} ({'PASS' if rep.passed else 'FAIL'}): {rep.reason}")
        print(f"  tilt median {np.median(tilt):.2f}, p99 {np.percentile(tilt, 99):.2f}, max "
              f"{tilt.max():.2f} deg; above {above}; worst at ({w['xy_m'][0]:.1f}, "
              f"{w['xy_m'][1]:.1f}) m, {w['odometer_m']:.0f} m into the drive, on "
              f"{w['on']} (truth slope there {w.get('terrain_slope_deg', float('nan')):.1f} "
              f"deg); odometer {rep.odometer_m:.1f} m, {len(rep.replans)} replans, "
              f"{rep.extra['goal_retargets']} retargets; drive {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
