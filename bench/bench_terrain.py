"""How far the planner's terrain can be trusted, on built-in scenes (default: the default scene):
the slope over the rover's footprint (3 m on the 1 m grid) from each elevation source against
the truth DEM, where the planner plans (its window around the pit) but away from the pit
(> 150 m from its centre), and everywhere:

- ``dtm``: the scene's orbital DTM product (``sim.scene.dtm``: 2 m posts, 6 m effective
  resolution, 0.25 m noise), resampled onto the image grid;
- ``pc``: photoclinometry on the rendered image (the planner's terrain without a DTM);
- ``dtm+pc``: the DTM refined by photoclinometry below ``terrain.refine_m`` (what the planner
  uses when it has both);

with RMS and median error, the correlation, how much of the truth steeper than the rated slope
(20 deg) each one puts over the plan's limit (14 deg: rated less the margin), its false alarms,
and the time each takes. Then, planning on each source, the route's worst slope on that source
against the truth DEM along the same route.

    .venv/bin/python bench/bench_terrain.py [--seeds 0] [--sun-elevation 30] [--plans]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from planner.config import MissionConfig
from planner.core.illumination import Illumination
from planner.mission import detect_site, plan_on_map, planning_window
from planner.terrain import (
    refine_with_shading,
    slope_along,
    slope_deg,
    terrain_from_dem,
    terrain_from_image,
)
from sim.scene import SceneParams, generate_scene, render_orbital
from sim.scene.dtm import orbital_dtm

AWAY_FROM_PIT_M = 150.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--sun-elevation", type=float, default=30.0)
    ap.add_argument("--sun-azimuth", type=float, default=125.0)
    ap.add_argument("--plans", action="store_true", help="also plan on each source")
    args = ap.parse_args()
    cfg = MissionConfig()
    limit = cfg.rover.max_slope_deg - cfg.terrain.slope_margin_deg
    rated = cfg.rover.max_slope_deg
    base = cfg.terrain.rover_baseline_m
    sun = Illumination(args.sun_elevation, args.sun_azimuth)
    for seed in (int(s) for s in args.seeds.split(",")):
        scene = generate_scene(SceneParams(seed=seed))
        f = scene.frame
        image = render_orbital(scene, args.sun_elevation, args.sun_azimuth)
        truth = slope_deg(scene.surface_m(), f.mpp, base)
        rr, cc = np.indices(f.shape)
        centre = f.xy_to_rc(np.array(scene.pit.center_m))
        window = planning_window(f.m_to_px(np.array(scene.pit.center_m)), f, cfg)
        r0, r1, c0, c1 = window
        # Scored where the planner plans (its window around the pit), away from the pit.
        away = ((np.hypot(rr - centre[0], cc - centre[1]) * f.mpp > AWAY_FROM_PIT_M)
                & (rr >= r0) & (rr < r1) & (cc >= c0) & (cc < c1))
        t0 = time.perf_counter()
        d = orbital_dtm(scene)
        dtm = terrain_from_dem(d.elevation_m, d.frame.mpp, f, d.description)
        t_dtm = time.perf_counter() - t0
        t0 = time.perf_counter()
        pc = terrain_from_image(image, f, sun)
        t_pc = time.perf_counter() - t0
        t0 = time.perf_counter()
        # refined over the planner's window around the pit, as plan_mission does
        ref = refine_with_shading(dtm, image, sun, cfg.terrain.refine_m, window)
        t_ref = time.perf_counter() - t0
        print(f"scene {seed}, sun el {args.sun_elevation:g} az {args.sun_azimuth:g}; slope over "
              f"a {base:g} m footprint against the truth DEM (plan limit {limit:g}, rated "
              f"{rated:g} deg)")
        print(f"{'source':<8} {'rms away':>9} {'rms all':>8} {'median':>7} {'r':>5} "
              f"{'>rated caught':>14} {'false >limit':>13} {'time s':>7}")
        sources = {"dtm": (dtm, t_dtm), "pc": (pc, t_pc), "dtm+pc": (ref, t_ref)}
        for name, (terr, dt) in sources.items():
            s = slope_deg(terr.elevation_m, f.mpp, base)
            e = s - truth
            steep = truth > rated
            rms_away, rms_all = np.sqrt(np.mean(e[away] ** 2)), np.sqrt(np.mean(e ** 2))
            print(f"{name:<8} {rms_away:9.2f} {rms_all:8.2f} "
                  f"{np.median(e[away]):+7.2f} "
                  f"{np.corrcoef(s[away][::7], truth[away][::7])[0, 1]:5.2f} "
                  f"{100 * (s[steep & away] > limit).mean():13.1f}% "
                  f"{100 * (s[(truth < limit - 4) & away] > limit).mean():12.2f}% {dt:7.2f}")
        if not args.plans:
            continue
        site = detect_site(image, f.mpp, Illumination(args.sun_elevation, None))
        for name, (terr, _) in sources.items():
            t0 = time.perf_counter()
            plan = plan_on_map(site, cfg, 0, terrain=terr)
            _, along = slope_along(truth, plan.best.polyline_rc)
            rt = plan.route_terrain
            print(f"plan on {name:<7}: route worst slope {rt.worst_slope_deg:5.1f} deg on it, "
                  f"{along.max():5.1f} deg on the truth DEM along the same route "
                  f"({np.sum(along > rated) * 0.5 * f.mpp:.1f} m over {rated:g}); length "
                  f"{plan.length_m:.1f} m, view {plan.goal_view:.2f} "
                  f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
