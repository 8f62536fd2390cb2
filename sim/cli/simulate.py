"""``rover-mission simulate``: drive a plan's route with the MuJoCo rover on the truth terrain,
with hidden rocks, onboard sensing and D* Lite replanning; writes report.json, track.npz and
the replay (exit 0 = pass). The plan is read back from its folder (``planner.plan_io``), never
re-made; its replay shares the plan's recording id."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.core.errors import InputError
from sim.cli import COMMANDS
from sim.cli._common import run_dir, say

if TYPE_CHECKING:
    from planner.plan import Plan
    from sim.studies.run_once import RunResult

NO_TERRAIN = ("simulate needs terrain: --scene DIR for a synthetic scene, --dem FILE or "
              "--sun-elevation/--sun-azimuth for a plan on a real image")


def add_sim_arguments(p: argparse.ArgumentParser, with_seed: bool = True,
                      with_dem: bool = True) -> None:
    p.add_argument("--hidden-rocks", type=int, default=3, metavar="N",
                   help="rocks put on the planned route to exercise replanning (default 3)")
    if with_dem:
        p.add_argument("--dem", metavar="FILE", help="for a plan on a real image: a "
                       "co-registered elevation GeoTIFF (e.g. an LROC NAC DTM); without it the "
                       "terrain comes from the image by photoclinometry")
    if with_seed:
        p.add_argument("--seed", type=int, default=0,
                       help="seed for the hidden rocks (default 0)")


def register(sub: Any) -> None:
    p = sub.add_parser("simulate", help=COMMANDS["simulate"],
                       description=__doc__)
    p.add_argument("plan", help="plan.json written by 'rover-mission plan' (its rasters beside "
                   "it), or the plan's folder")
    p.add_argument("--scene", metavar="DIR", help="scene folder written by 'rover-mission "
                   "scene' (default: regenerate the built-in scene the plan names)")
    add_sim_arguments(p)
    p.add_argument("--sun-elevation", type=float, metavar="DEG", help="for photoclinometry of a "
                   "real image: the sun elevation of the image (default: the plan's)")
    p.add_argument("--sun-azimuth", type=float, metavar="DEG", help="for photoclinometry: sun "
                   "azimuth, degrees clockwise from image up (north) (default: the plan's)")
    p.add_argument("--no-replay", action="store_true",
                   help="do not write the rerun replay mission.rrd")
    p.add_argument("--out", help="output folder (default logs/sim-<time>)")
    p.set_defaults(func=main)


def read_plan(plan_path: str | Path) -> tuple[Plan, dict[str, Any]]:
    """The plan read back (``planner.plan_io.load_plan``, which checks it) and its plan.json
    document (for the provenance and the recording id)."""
    from planner.plan_io import PLAN_FILE, load_plan

    path = Path(plan_path)
    plan = load_plan(path)
    doc_path = path / PLAN_FILE if path.is_dir() else path
    return plan, json.loads(doc_path.read_text(encoding="utf-8"))


def plan_world(plan: Plan, doc: dict[str, Any], scene_dir: str | None = None,
               dem: str | None = None, sun_elevation_deg: float | None = None,
               sun_azimuth_deg: float | None = None) -> RunResult:
    """The world the plan is driven on, as a ``RunResult`` holding the plan, the image (for
    the replay) and the mission inputs: on the truth scene (``scene_dir``, or the built-in
    scene the provenance names), or for a real image on ``dem`` or on photoclinometry under
    the sun given here or recorded in the plan."""
    from sim.episode import inputs_from_plan, inputs_from_terrain
    from sim.studies.run_once import BuiltinScene, RunResult, build_scene, render_image

    prov = doc.get("provenance") or {}
    if not isinstance(prov, dict):
        raise InputError("plan.json: provenance must be an object naming the image or scene")
    r = RunResult(plan=plan)
    if scene_dir is not None:
        from sim.scene import load_scene

        r.scene, r.image, _ = load_scene(scene_dir)
        say(f"scene: {scene_dir}")
    elif "builtin_scene" in prov:
        from sim.scene import SceneParams

        b = prov["builtin_scene"]
        src = BuiltinScene(SceneParams(seed=int(b["seed"])), float(b["sun_elevation_deg"]),
                           float(b["sun_azimuth_deg"]))
        say(f"scene: built-in, seed {int(b['seed'])} (regenerated from the plan's provenance)")
        r.scene = build_scene(src)
        r.image = render_image(r.scene, src)
    elif "image" in prov:
        from planner.core.raster import load_image

        img = load_image(prov["image"]["path"], prov["image"].get("mpp"))
        r.image = img.pixels
        r.inputs = inputs_from_terrain(plan, *_terrain(plan, img.pixels, dem,
                                                       sun_elevation_deg, sun_azimuth_deg))
        say(f"terrain: {r.inputs.terrain_source}")
        return r
    else:
        raise InputError(NO_TERRAIN)
    r.inputs = inputs_from_plan(plan, r.scene)
    return r


def _terrain(plan: Plan, image: Any, dem: str | None, sun_elevation_deg: float | None,
             sun_azimuth_deg: float | None) -> tuple[Any, str]:
    """Terrain for a plan on a real image: the DEM when given, else photoclinometry under the
    sun given here or recorded in the plan."""
    from planner.orbital.dem import describe_source, load_dem
    from planner.orbital.photoclinometry import photoclinometry

    mpp = plan.frame.mpp
    if dem is not None:
        elev, _ = load_dem(dem, image.shape[:2], mpp)
        return elev, describe_source("dem", path=dem)
    sun = plan.config.illumination
    elev_deg = sun_elevation_deg if sun_elevation_deg is not None else sun.sun_elevation_deg
    az_deg = sun_azimuth_deg if sun_azimuth_deg is not None else sun.sun_azimuth_deg
    if elev_deg is None or az_deg is None:
        raise InputError(NO_TERRAIN)
    return (photoclinometry(image, mpp, elev_deg, az_deg),
            describe_source("photoclinometry", sun_elevation_deg=elev_deg,
                            sun_azimuth_deg=az_deg))


def write_results(result: RunResult, out: Path) -> int:
    """report.json and track.npz into ``out``; print the verdict, the replans and where the
    files went. Exit code 0 when the run passed, 1 when it did not."""
    from sim.report import write_track

    m = result.mission
    rep = m.report
    a = rep.arena
    say(f"arena: {a['hfield_shape'][1]} x {a['hfield_shape'][0]} cells at {a['hfield_mpp']:g} m, "
        f"{a['rock_geoms']} rock geoms; setup {a['setup_wall_s']:.2f} s")
    paths = {"report": rep.write(out / "report.json"),
             "track": write_track(out / "track.npz", m.steps, m.rays, m.routes)}
    say(rep.summary())
    for r in rep.replans:
        say(f"  replan t {r.t_s:7.1f} s at ({r.x_m:.1f}, {r.y_m:.1f}) m: {r.reason}, "
            f"remaining {r.old_remaining_m:.1f} -> {r.new_remaining_m:.1f} m, "
            f"{r.expanded} expanded")
    for name, p in paths.items():
        say(f"{name:>12}: {p}")
    return 0 if rep.passed else 1


def main(args: argparse.Namespace) -> int:
    from sim.cli.plan import write_replay
    from sim.replay_data import plan_recording_id
    from sim.studies.run_once import SimOptions, drive

    plan, doc = read_plan(args.plan)
    result = plan_world(plan, doc, args.scene, args.dem, args.sun_elevation, args.sun_azimuth)
    out = run_dir(args.out, "sim")
    inputs = result.inputs
    say(f"simulation: {len(inputs.waypoints_m)} waypoints, {inputs.planned_length_m:.1f} m "
        f"planned, {args.hidden_rocks} hidden rocks on the route (seed {args.seed})")
    drive(inputs, SimOptions(hidden_rocks=args.hidden_rocks, seed=args.seed), result, log=say)
    code = write_results(result, out)
    if not args.no_replay:
        write_replay(out / "mission.rrd", result, plan_recording_id(doc))
    return code
