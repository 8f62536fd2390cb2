"""The experiment's work: each image (detection, the planner's stages through
``sim.studies.run_once``, the optimisers, the simulated traverses), the truth-map arm per
resolution, and the whole experiment over a process pool (one task per image or map)."""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from planner.core.errors import InputError
from planner.core.progress import Progress
from planner.optimize.problem import Evaluation, PairProblem
from planner.orbital.hazards import HazardParams, detect_hazards
from sim.studies.experiment.config import (
    FIG5_ITERATIONS,
    OBJECTIVES,
    Condition,
    ExperimentConfig,
)
from sim.studies.experiment.detection import real_image_detection, score_detection
from sim.studies.experiment.records import unplanned_records
from sim.studies.experiment.space import SAJob, Space, make_space, optimise, truth_space
from sim.studies.experiment.tables import fmt
from sim.studies.run_once import (
    BuiltinScene,
    RunResult,
    RunSpec,
    SimOptions,
    drive,
    render_image,
    run_once,
)

_SCENES: dict[tuple[int, float, float], Any] = {}


def _scene(seed: int, extent_m: float, mpp: float) -> Any:
    """The scene at one resolution, once per worker process, through the scene cache (read
    back when an earlier run or another worker built it; its images then come from the cache
    too, ``sim.scene.cache``)."""
    from sim.scene import SceneParams
    from sim.scene.cache import SceneCache

    key = (seed, float(extent_m), float(mpp))
    if key not in _SCENES:
        _SCENES[key] = SceneCache.from_option(None).scene(
            SceneParams(seed=seed, extent_m=extent_m, mpp=mpp))
    return _SCENES[key]


def _view(cfg: ExperimentConfig, cond: Condition) -> BuiltinScene:
    """The built-in scene of the experiment at ``cond``'s resolution, seen under its view."""
    from sim.scene import SceneParams

    return BuiltinScene(SceneParams(seed=cfg.scene_seed, extent_m=cfg.extent_m, mpp=cond.mpp),
                        sun_elevation_deg=cond.sun_elevation_deg,
                        sun_azimuth_deg=cond.sun_azimuth_deg, off_nadir_deg=cond.off_nadir_deg,
                        view_azimuth_deg=cond.view_azimuth_deg)


def _simulate(ev: Evaluation, space: Space, scene: Any, cfg: ExperimentConfig,
              seed: int) -> dict[str, Any]:
    """Drive one plan with hidden rocks (seeded); the report's figures as a flat record."""
    from sim.episode import MissionInputs, scene_rocks

    t0 = time.perf_counter()
    try:
        inputs = MissionInputs(
            frame=scene.frame, elevation_m=scene.elevation_m, rocks=scene_rocks(scene),
            rover_obstacle=space.rover_obstacle,
            waypoints_m=scene.frame.px_to_m(ev.polyline_rc[:, ::-1]),
            requirement_m=cfg.mission.requirement_m, margin_m=cfg.mission.rover.margin_m,
            planned_length_m=float(ev.polyline_length_m),
            # the goal is the rim: a rover cut off from its goal cell retargets along it
            rim_goals_m=scene.frame.px_to_m(space.rim_goals_rc[:, ::-1].astype(float)))
        rep = drive(inputs, SimOptions(hidden_rocks=cfg.hidden_rocks, seed=seed)).report
    except InputError as exc:
        return {"sim_verdict": "error", "sim_error": str(exc),
                "sim_wall_s": time.perf_counter() - t0}
    return {"sim_verdict": rep.verdict, "sim_passed": bool(rep.passed),
            "sim_reached": rep.verdict == "goal_reached", "sim_driven_m": rep.odometer_m,
            "sim_planned_m": rep.planned_length_m, "sim_replans": len(rep.replans),
            "sim_collisions": len(rep.collisions),
            "sim_detour_ratio": rep.odometer_m / rep.planned_length_m
            if rep.planned_length_m > 0 else math.nan,
            "sim_time_s": rep.sim_time_s, "sim_wall_s": time.perf_counter() - t0}


def run_image(index: int, cfg: ExperimentConfig) -> dict[str, Any]:
    """Everything for one image: detection, the three optimisers under both objectives on the
    detected map, the simulations. Returns plain, picklable data."""
    from planner.cspace import lander_cspace

    t_img = time.perf_counter()
    cond = cfg.conditions[index]
    out: dict[str, Any] = {"image": index, "condition": dataclasses.asdict(cond), "runs": [],
                           "traces": [], "error": None, "timings_s": {}}
    tm = out["timings_s"]
    t0 = time.perf_counter()
    scene = _scene(cfg.scene_seed, cfg.extent_m, cond.mpp)
    tm["scene"] = time.perf_counter() - t0
    # The planner's stages once, through the one run (its field optimum of the first objective
    # comes with them); the planner sees only the image, its scale and its sun elevation (as
    # its metadata would give it).
    spec = RunSpec(_view(cfg, cond),
                   # The paper plans its 2 m/px images too, though 2 px cannot resolve a 2 m
                   # hazard: the experiment goes on as told (the plan records it).
                   mission=cfg.mission.replace(optimizer="field", objective=OBJECTIVES[0],
                                               allow_unresolved=True),
                   seed=cfg.candidate_seed, sim=None)
    run = RunResult(scene=scene)
    try:
        run_once(spec, run)
    except InputError as exc:
        if run.image is None:
            raise  # the render failed: not a planning outcome
        out["error"] = str(exc)
        out["shape"] = list(run.image.shape)
        tm["render"] = run.timings_s["render_s"]
        hz = detect_hazards(run.image, float(scene.frame.mpp),
                            HazardParams(sun_elevation_deg=cond.sun_elevation_deg))
        out["detection"] = score_detection(hz.occupancy, scene, cond)
        out["runs"] = unplanned_records(index, cond, cfg, scene.frame)
        tm["total"] = time.perf_counter() - t_img
        return out
    image, plan = run.image, run.plan
    tm["render"] = run.timings_s["render_s"]
    mpp = float(scene.frame.mpp)
    out["shape"] = list(image.shape)
    tm.update({f"stage_{k}": v for k, v in plan.timings_s.items()})
    tm["stages"] = sum(v for k, v in plan.timings_s.items() if k != "optimize")
    out["detection"] = score_detection(plan.hazards.occupancy, scene, cond)
    out["viable_lz"] = int(plan.candidates.viable.sum())
    out["candidates"] = len(plan.candidates.viable)
    out["rim_goals"] = len(plan.rim_goals_rc)
    space = make_space(f"image {index}", "detected", plan.frame, plan.costmap,
                       plan.rover_obstacle, plan.rim_goals_rc, plan.candidates.viable_px,
                       len(plan.candidates.viable), plan.hazards.occupancy, plan.pit.mask)
    truth = {"mask": scene.hazard_mask,
             "lander": lander_cspace(scene.hazard_mask, mpp, cfg.mission.lander.diameter_m)}
    jobs = [SAJob(index, cond, k, cfg.sa_seed(index, k)) for k in range(cfg.sa_runs)]

    def on_sa(job: SAJob, o: str, prob: PairProblem, res: Any, rec: dict[str, Any]) -> None:
        if (cfg.simulate and o in cfg.sim_objectives and res.best is not None
                and (cfg.sim_runs is None or job.run < cfg.sim_runs)):
            rec.update(_simulate(res.best, space, scene, cfg, job.seed))
        if index == cfg.fig_condition and job.run == 0 and o == OBJECTIVES[0]:
            out["fig5"] = _fig5_data(image, space, prob, res, f"image '{cond.name}'")

    runs, traces, t_opt = optimise(space, cfg, jobs, (index, cond), truth,
                                   field_first=(plan.optimizer, plan.timings_s["optimize"]),
                                   on_sa=on_sa)
    out["runs"], out["traces"] = runs, traces
    tm.update(t_opt)
    tm["total"] = time.perf_counter() - t_img
    return out


def run_truth(mpp: float, cfg: ExperimentConfig) -> dict[str, Any]:
    """The truth-map arm at one resolution: the SA runs of every image at that resolution
    (same seeds) and the optima, on the truth hazard map (no detection error)."""
    from planner.cspace import lander_cspace

    t0 = time.perf_counter()
    idx = [i for i, c in enumerate(cfg.conditions) if c.mpp == mpp]
    out: dict[str, Any] = {"mpp": mpp, "images": idx, "runs": [], "traces": [], "error": None,
                           "timings_s": {}}
    scene = _scene(cfg.scene_seed, cfg.extent_m, mpp)
    try:
        space = truth_space(scene, cfg.mission, cfg.candidate_seed)
    except InputError as exc:
        out["error"] = str(exc)
        return out
    out["viable_lz"] = len(space.starts_rc)
    out["candidates"] = space.candidates
    truth = {"mask": scene.hazard_mask,
             "lander": lander_cspace(scene.hazard_mask, mpp, cfg.mission.lander.diameter_m)}
    jobs = [SAJob(i, cfg.conditions[i], k, cfg.sa_seed(i, k)) for i in idx
            for k in range(cfg.sa_runs)]
    fig_i = cfg.fig_condition if cfg.fig_condition in idx else None

    def on_sa(job: SAJob, o: str, prob: PairProblem, res: Any, rec: dict[str, Any]) -> None:
        if job.image == fig_i and job.run == 0 and o == OBJECTIVES[0]:
            c = cfg.conditions[job.image]
            # nadir, the truth map's own frame
            img = render_image(scene, BuiltinScene(sun_elevation_deg=c.sun_elevation_deg,
                                                   sun_azimuth_deg=c.sun_azimuth_deg))
            out["fig5"] = _fig5_data(img, space, prob, res, f"truth map, image '{c.name}'")

    first = cfg.conditions[idx[0]]
    ref = (-1, dataclasses.replace(first, name=f"truth map {mpp:g} m/px", family="truth"))
    out["runs"], out["traces"], tm = optimise(space, cfg, jobs, ref, truth, on_sa=on_sa)
    out["timings_s"] = {**tm, "total": time.perf_counter() - t0}
    return out


def _crop_box(points_rc: np.ndarray, shape: tuple[int, int], pad: int) -> tuple[int, ...]:
    r0, c0 = np.maximum(points_rc.min(axis=0) - pad, 0)
    r1, c1 = np.minimum(points_rc.max(axis=0) + pad + 1, shape)
    return int(r0), int(r1), int(c0), int(c1)


def _fig5_data(image: np.ndarray, space: Space, prob: PairProblem, res: Any,
               title: str) -> dict[str, Any]:
    """The current SA solution at iterations 1 and 10 and, at the last, the solution SA
    returns (the best it visited: the paper's "final"), with an image crop."""
    n = len(res.trace)
    steps = []
    for it in sorted({i for i in FIG5_ITERATIONS if i <= n} | {n}):
        ev = res.best if it == n else prob.evaluate(int(res.trace[it - 1]["current"]))
        if ev is not None and ev.reachable:
            steps.append({"iteration": it, "path_rc": ev.path_rc, "polyline_rc": ev.polyline_rc,
                          "start_rc": ev.start_rc, "goal_rc": ev.goal_rc,
                          "length_m": ev.polyline_length_m, "energy_m": ev.energy,
                          "final": it == n})
    pts = np.concatenate([s["path_rc"] for s in steps] + [np.argwhere(space.pit_mask)])
    pad = round(60.0 / space.frame.mpp)
    r0, r1, c0, c1 = _crop_box(pts, image.shape, pad)
    return {"box": (r0, r1, c0, c1), "image": image[r0:r1, c0:c1].copy(),
            "occupancy": space.occupancy[r0:r1, c0:c1].copy(),
            "pit": space.pit_mask[r0:r1, c0:c1].copy(), "steps": steps,
            "mpp": float(space.frame.mpp), "title": title}


def _task(args: tuple[str, Any, ExperimentConfig]) -> dict[str, Any]:
    kind, key, cfg = args
    if kind == "truth":
        return {"kind": "truth", **run_truth(key, cfg)}
    return {"kind": "image", **run_image(key, cfg)}


def run_experiment(cfg: ExperimentConfig,
                   log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every image, the truth-map arm (one task per resolution) and the real-image
    detection, in a pool of ``cfg.workers`` processes.
    Returns ``{"config", "images", "truth", "real", "wall_s"}``."""
    say = log or (lambda _m: None)
    t0 = time.perf_counter()
    n = len(cfg.conditions)
    tasks: list[tuple[str, Any, ExperimentConfig]] = [("image", i, cfg) for i in range(n)]
    if cfg.truth_map:
        tasks += [("truth", m, cfg) for m in sorted({c.mpp for c in cfg.conditions})]
    # Slowest first (the truth map's 5,000-start exhaustive pass, then full resolution), so
    # the workers finish together.
    tasks.sort(key=lambda t: (t[0] != "truth", t[0] == "image" and cfg.conditions[t[1]].mpp))
    bar = Progress(len(tasks), "table1 tasks", enabled=log is not None)
    images: list[dict[str, Any]] = []
    truth: list[dict[str, Any]] = []

    def done(res: dict[str, Any]) -> None:
        bar.update()
        if res["kind"] == "truth":
            truth.append(res)
            if res["error"]:
                say(f"  truth map {res['mpp']:g} m/px: no plan: {res['error']}")
            else:
                say(f"  truth map {res['mpp']:g} m/px: {res['viable_lz']} viable LZ, "
                    f"{sum(r['method'] == 'sa' for r in res['runs'])} SA runs, "
                    f"{res['timings_s']['total']:.0f} s")
            return
        images.append(res)
        c = res["condition"]["name"]
        if res["error"]:
            say(f"  image {res['image'] + 1:2d} ({c}): no plan: {res['error']}")
            return
        sa = [r for r in res["runs"] if r["method"] == "sa" and r["objective"] == "deviation"]
        lens = ", ".join(fmt(r.get("length_m")) for r in sa)
        say(f"  image {res['image'] + 1:2d} ({c}): {res['viable_lz']} viable LZ, "
            f"recall {res['detection']['recall']:.3f}, SA lengths {lens} m, "
            f"{res['timings_s']['total']:.0f} s")

    workers = min(cfg.workers, len(tasks))
    if workers == 1:
        for t in tasks:
            done(_task(t))
    else:
        # spawn: workers start clean (no forked MuJoCo/numba state from the parent).
        with mp.get_context("spawn").Pool(workers) as pool:
            for res in pool.imap_unordered(_task, tasks, chunksize=1):
                done(res)
    bar.close()
    images.sort(key=lambda r: r["image"])
    truth.sort(key=lambda r: r["mpp"])
    real = real_image_detection(cfg.real_image_dir)
    if real is not None:
        say(f"  real image (Mars, Nanedi): recall {real['recall']:.3f}, "
            f"precision {real['precision']:.3f}")
    return {"config": cfg, "images": images, "truth": truth, "real": real,
            "wall_s": time.perf_counter() - t0}
