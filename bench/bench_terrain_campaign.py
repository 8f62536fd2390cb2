"""Terrain-aware plans on built-in scenes the tests do not use: plan on the image and the
scene's orbital DTM product (never the truth), drive the plan in MuJoCo with hidden rocks, and
judge it with the verdict that knows terrain (``unsafe_tilt``). Prints:

- plan coverage: a plan on every scene where the truth (truth hazard map and truth DEM) allows
  one; no-plan messages otherwise;
- the pass rate with its Wilson 95 % interval, failures by cause (rock collisions, the onboard
  software's, counted apart), passing runs above the rated slope and the largest tilt of a pass;
- the planned route's worst slope on the planner's terrain against the truth DEM along the
  same route (over the rover's footprint), and the truth slope the route crosses;
- with ``--arm paper`` the same tasks planned the old way (no terrain, the nearest rim cell),
  judged by the same verdict, for comparison.

Rows go to ``OUT/rows-<arm>.jsonl`` as tasks finish; run it again to resume (finished keys are
skipped). Tasks run in ``--workers`` processes (one numba thread each).

    .venv/bin/python bench/bench_terrain_campaign.py --out logs/terrain-campaign \\
        --seeds 11-18 --suns 15,30,45 --azimuth 135 --hidden-rocks 4 --workers 2
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ARMS = ("dtm", "paper", "pc")


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return out


def mission_config(arm: str):
    from planner.config import GoalConfig, MissionConfig, TerrainConfig

    cfg = MissionConfig()
    if arm == "paper":
        cfg = cfg.replace(terrain=TerrainConfig(source="none"),
                          goal=GoalConfig(mode="nearest-rim"))
    return cfg


def truth_allows(scene, cfg) -> str:
    """'' when the truth hazard map and truth DEM allow a plan, else why not."""
    import cv2
    import numpy as np

    from planner.core.errors import InputError
    from planner.mission import plan_on_map, site_from_masks
    from planner.terrain import Terrain

    pit = np.zeros(scene.frame.shape, np.uint8)
    cv2.fillPoly(pit, [np.rint(scene.pit.outline_px).astype(np.int32).reshape(-1, 1, 2)], 1)
    pit = pit.astype(bool)
    site = site_from_masks(scene.frame, scene.hazard_mask & ~pit, pit, source="truth")
    truth = Terrain(scene.surface_m(), scene.frame, "dem", "truth DEM", "truth")
    try:
        plan_on_map(site, cfg, 0, terrain=truth if cfg.terrain.source != "none" else None)
    except InputError as exc:
        return str(exc)
    return ""


def run_one(task: dict) -> dict:
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    import numpy as np

    from planner.core.errors import InputError
    from planner.mission import plan_mission
    from planner.terrain import slope_along, slope_deg, terrain_from_dem
    from sim.episode import Mission, SimConfig, inputs_from_plan
    from sim.scene import SceneParams, generate_scene, render_orbital
    from sim.scene.dtm import orbital_dtm

    row = dict(task)
    t0 = time.perf_counter()
    try:
        scene = generate_scene(SceneParams(seed=task["seed"]))
        image = render_orbital(scene, task["sun_el"], task["az"])
        cfg = mission_config(task["arm"])
        row["truth_no_plan"] = truth_allows(scene, cfg)
        terrain = None
        if task["arm"] == "dtm":
            dtm = orbital_dtm(scene)
            terrain = terrain_from_dem(dtm.elevation_m, dtm.frame.mpp, scene.frame,
                                       dtm.description)
        tp = time.perf_counter()
        try:
            plan = plan_mission(image, scene.frame.mpp, cfg, seed=task["planner_seed"],
                                sun_elevation_deg=task["sun_el"], terrain=terrain)
        except InputError as exc:
            row.update(cause="no_plan", error=str(exc), plan_s=time.perf_counter() - tp)
            return row
        row["plan_s"] = time.perf_counter() - tp
        truth_slope = slope_deg(scene.surface_m(), scene.frame.mpp,
                                cfg.terrain.rover_baseline_m)
        _, along = slope_along(truth_slope, plan.best.polyline_rc)
        rt = plan.route_terrain
        row.update(plan_length_m=plan.length_m, notes=plan.notes,
                   route_worst_slope_plan_deg=None if rt is None else rt.worst_slope_deg,
                   route_worst_slope_truth_deg=float(along.max()),
                   route_truth_m_above_20=float(np.sum(along > 20.0) * 0.5 * scene.frame.mpp),
                   goal_view=plan.goal_view)
        m = Mission(inputs_from_plan(plan, scene), hidden_rocks=task["hidden_rocks"],
                    seed=task["draw"], config=SimConfig(**task["sim"]))
        rep = m.run().report
        d = rep.to_dict()
        row.update(verdict=rep.verdict, passed=bool(rep.passed), reason=rep.reason,
                   cause=("pass" if rep.passed else
                          "short" if rep.verdict == "goal_reached" else rep.verdict),
                   max_tilt_deg=rep.max_tilt_deg, tilt=d["tilt"], odometer_m=rep.odometer_m,
                   replans=len(rep.replans), retargets=d["extra"]["goal_retargets"])
    except Exception as exc:  # a failed task is a row, not the end of the bench
        row.update(cause="error", error=f"{type(exc).__name__}: {exc}",
                   trace=traceback.format_exc(limit=3))
    row["wall_s"] = time.perf_counter() - t0
    return row


def key_of(t: dict) -> str:
    sim = "".join(f"-{k}{v:g}" for k, v in sorted(t["sim"].items()))
    return (f"{t['arm']}-s{t['seed']}-e{t['sun_el']:g}-a{t['az']:g}-p{t['planner_seed']}"
            f"-d{t['draw']}{sim}")


def summarize(rows: list[dict], rated_deg: float = 20.0) -> None:
    import numpy as np

    from sim.studies.campaign import wilson_interval

    n = len(rows)
    planned = [r for r in rows if r.get("cause") not in ("no_plan", "error")]
    allowed = [r for r in rows if not r.get("truth_no_plan")]
    missing = [r for r in allowed if r.get("cause") == "no_plan"]
    print(f"runs {n}; truth allows a plan on {len(allowed)}; planned {len(planned)}; "
          f"no plan where the truth allows one: {len(missing)}")
    for r in missing:
        print(f"  no plan {r['key']}: {r.get('error', '')[:160]}")
    for r in rows:
        if r.get("cause") == "error":
            print(f"  error {r['key']}: {r.get('error', '')[:200]}")
    runs = [r for r in planned if "verdict" in r]
    k = sum(bool(r["passed"]) for r in runs)
    ci = wilson_interval(k, len(runs))
    print(f"pass rate {k}/{len(runs)} = {100.0 * k / max(len(runs), 1):.1f} % (Wilson 95 % "
          f"{100 * ci[0]:.1f}-{100 * ci[1]:.1f} %)" if ci else "no runs")
    causes: dict[str, int] = {}
    for r in runs:
        causes[r["cause"]] = causes.get(r["cause"], 0) + 1
    coll = causes.pop("collision", 0)
    print(f"causes (collisions, the onboard software's, apart: {coll}): "
          + ", ".join(f"{c} {v}" for c, v in sorted(causes.items())))
    no_coll = [r for r in runs if r["cause"] != "collision"]
    k2 = sum(bool(r["passed"]) for r in no_coll)
    ci2 = wilson_interval(k2, len(no_coll))
    if ci2:
        print(f"pass rate without the rock collisions {k2}/{len(no_coll)} = "
              f"{100.0 * k2 / len(no_coll):.1f} % (Wilson 95 % {100 * ci2[0]:.1f}-"
              f"{100 * ci2[1]:.1f} %)")
    for r in runs:
        if not r["passed"]:
            print(f"  {r['cause']:<12} {r['key']}: {r.get('reason', '')[:150]}")
    passes = [r for r in runs if r["passed"]]
    if passes:
        tilts = np.array([r["max_tilt_deg"] for r in passes])
        over = [r for r in passes if r["max_tilt_deg"] > rated_deg]
        print(f"passes: max tilt median {np.median(tilts):.1f}, max {tilts.max():.1f} deg; "
              f"{len(over)} of {len(passes)} above the rated {rated_deg:g} deg"
              + ("" if not over else " (" + ", ".join(
                  f"{r['max_tilt_deg']:.1f} deg for {r['tilt']['seconds_above_rated']:.1f} s"
                  for r in over) + ")"))
    pl = [r for r in planned if r.get("route_worst_slope_plan_deg") is not None]
    if pl:
        a = np.array([r["route_worst_slope_plan_deg"] for r in pl])
        b = np.array([r["route_worst_slope_truth_deg"] for r in pl])
        print(f"route worst slope, planner's terrain: median {np.median(a):.1f} max "
              f"{a.max():.1f} deg; truth DEM along the same routes: median {np.median(b):.1f} "
              f"max {b.max():.1f} deg; truth minus planner median {np.median(b - a):+.1f} deg")
    if planned:
        b = np.array([r["route_worst_slope_truth_deg"] for r in planned])
        m20 = np.array([r["route_truth_m_above_20"] for r in planned])
        print(f"planned routes crossing truth slopes > 20 deg: {int((m20 > 0).sum())} of "
              f"{len(planned)} (metres: median {np.median(m20):.1f}, max {m20.max():.1f}); "
              f"truth worst median {np.median(b):.1f} deg")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="logs/terrain-campaign")
    ap.add_argument("--seeds", default="11-18")
    ap.add_argument("--suns", default="15,30,45")
    ap.add_argument("--azimuth", type=float, default=135.0)
    ap.add_argument("--hidden-rocks", type=int, default=4)
    ap.add_argument("--draws", type=int, default=1)
    ap.add_argument("--planner-seed", type=int, default=0)
    ap.add_argument("--arm", choices=ARMS, default="dtm",
                    help="dtm: the scene's orbital DTM (refined by the image's shading); "
                         "pc: photoclinometry only; paper: no terrain, nearest rim cell")
    ap.add_argument("--sim", action="append", default=[], metavar="KEY=VALUE",
                    help="a SimConfig override (a number), as a campaign's [sim] table")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--summary-only", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sim = {k: float(v) for k, _, v in (o.partition("=") for o in args.sim)}
    tag = "".join(f"-{k}{v:g}" for k, v in sorted(sim.items()))
    rows_path = out / f"rows-{args.arm}{tag}.jsonl"
    tasks = [{"arm": args.arm, "seed": s, "sun_el": float(e), "az": args.azimuth,
              "planner_seed": args.planner_seed, "draw": d, "hidden_rocks": args.hidden_rocks,
              "sim": sim}
             for s in _seeds(args.seeds) for e in (float(x) for x in args.suns.split(","))
             for d in range(args.draws)]
    for t in tasks:
        t["key"] = key_of(t)
    done = {}
    if rows_path.exists():
        for line in rows_path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                done[r["key"]] = r
    todo = [t for t in tasks if t["key"] not in done]
    print(f"{len(tasks)} tasks, {len(done)} done before, {len(todo)} to run "
          f"({args.workers} workers); rows: {rows_path}")
    if todo and not args.summary_only:
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=max(1, args.workers)) as pool, \
                rows_path.open("a") as fh:
            futs = {pool.submit(run_one, t): t for t in todo}
            for i, f in enumerate(as_completed(futs), 1):
                r = f.result()
                done[r["key"]] = r
                fh.write(json.dumps(r, default=float) + "\n")
                fh.flush()
                print(f"[{i}/{len(todo)} {time.perf_counter() - t0:6.0f} s] {r['key']}: "
                      f"{r.get('cause')} tilt {r.get('max_tilt_deg', math.nan):.1f} "
                      f"({r.get('wall_s', 0):.0f} s)", flush=True)
    summarize([done[t["key"]] for t in tasks if t["key"] in done])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
