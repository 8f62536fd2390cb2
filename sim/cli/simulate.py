"""``rover-mission simulate``: drive a plan's route with the MuJoCo rover on the truth terrain,
with hidden rocks, onboard sensing and D* Lite replanning; writes report.json, track.npz and
the replay (exit 0 = pass). The plan is read back from its folder (``planner.plan_io``), never
re-made; its replay shares the plan's recording id."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.core.errors import InputError
from sim.cli import COMMANDS
from sim.cli._common import (
    SIM_OUTPUTS,
    add_overwrite,
    check_out,
    existing_dir,
    existing_file,
    finite_float,
    int_in,
    run_dir,
    say,
    seed_int,
    show_verdict,
)

if TYPE_CHECKING:
    from planner.plan import Plan
    from sim.studies.run_once import RunResult

NO_TERRAIN = ("simulate needs terrain: --scene DIR for a synthetic scene, --dem FILE or "
              "--sun-elevation/--sun-azimuth for a plan on a real image")


def add_sim_arguments(p: argparse.ArgumentParser, with_seed: bool = True,
                      with_dem: bool = True) -> None:
    p.add_argument("--hidden-rocks", type=int_in(0, 1000), default=3, metavar="N",
                   help="rocks put on the planned route to exercise replanning (default 3)")
    if with_dem:
        p.add_argument("--dem", metavar="FILE", type=existing_file, help="for a plan on a "
                       "real image: a co-registered elevation GeoTIFF (e.g. an LROC NAC DTM); "
                       "without it the terrain comes from the image by photoclinometry")
    p.add_argument("--no-track", action="store_true",
                   help="do not write track.npz (the per-step track, rays and routes)")
    if with_seed:
        p.add_argument("--seed", type=seed_int, default=0,
                       help="seed for the hidden rocks (default 0)")


def register(sub: Any) -> None:
    p = sub.add_parser("simulate", help=COMMANDS["simulate"],
                       description=__doc__)
    p.add_argument("plan", help="plan.json written by 'rover-mission plan' (its rasters beside "
                   "it), or the plan's folder")
    p.add_argument("--scene", metavar="DIR", type=existing_dir,
                   help="scene folder written by 'rover-mission "
                   "scene' (default: regenerate the built-in scene the plan names)")
    add_sim_arguments(p)
    p.add_argument("--sun-elevation", type=finite_float, metavar="DEG",
                   help="for photoclinometry of a "
                   "real image: the sun elevation of the image (default: the plan's)")
    p.add_argument("--sun-azimuth", type=finite_float, metavar="DEG",
                   help="for photoclinometry: sun "
                   "azimuth, degrees clockwise from image up (north) (default: the plan's)")
    p.add_argument("--no-replay", action="store_true",
                   help="do not write the rerun replay mission.rrd")
    p.add_argument("--out", help="output folder (default logs/sim-<time>)")
    add_overwrite(p)
    p.set_defaults(func=main)


def read_plan(plan_path: str | Path) -> tuple[Plan, dict[str, Any]]:
    """The plan read back (``planner.plan_io.load_plan``, which checks it) and its plan.json
    document (for the provenance and the recording id)."""
    from planner.plan_io import load_plan, read_plan_document

    _, doc = read_plan_document(plan_path)
    return load_plan(plan_path), doc


def plan_world(plan: Plan, doc: dict[str, Any], scene_dir: str | None = None,
               dem: str | None = None, sun_elevation_deg: float | None = None,
               sun_azimuth_deg: float | None = None) -> RunResult:
    """The world the plan is driven on, as a ``RunResult`` holding the plan, the image (for
    the replay) and the mission inputs: on the truth scene (``scene_dir``, or the built-in
    scene the provenance names), or for a real image on ``dem`` or on photoclinometry under
    the sun given here or recorded in the plan. The world must be the plan's
    (``planner.plan_io.provenance``): another scene, image or DEM is an ``InputError``."""
    from planner.plan_io import check_dem_file, check_image_file, read_provenance
    from sim.episode import inputs_from_plan, inputs_from_terrain
    from sim.studies.run_once import BuiltinScene, RunResult, build_scene, render_image

    prov = read_provenance(doc)
    r = RunResult(plan=plan)
    if scene_dir is not None:
        from sim.scene import load_scene

        r.scene, r.image, _ = load_scene(scene_dir)
        _check_scene(prov, scene_dir, r.scene)
        say(f"scene: {scene_dir}")
    elif prov.kind == "builtin_scene":
        from sim.scene import SceneParams

        try:
            params = (SceneParams(seed=prov.scene_seed) if prov.scene_params is None
                      else SceneParams.from_dict(prov.scene_params))
            params.validate()
        except (TypeError, ValueError, KeyError) as exc:
            raise InputError(f"plan.json: provenance.builtin_scene.params: {exc}") from None
        d = BuiltinScene()  # an older plan without the sun: the default one
        src = BuiltinScene(params, d.sun_elevation_deg if prov.sun_elevation_deg is None
                           else prov.sun_elevation_deg,
                           d.sun_azimuth_deg if prov.sun_azimuth_deg is None
                           else prov.sun_azimuth_deg)
        say(f"scene: built-in, seed {params.seed} (regenerated from the plan's provenance)")
        r.scene = build_scene(src)
        r.image = render_image(r.scene, src)
    elif prov.kind == "image":
        from planner.core.raster import load_image

        img = load_image(check_image_file(prov), prov.image.get("mpp"))
        r.image = img.pixels
        r.inputs = inputs_from_terrain(plan, *_terrain(plan, img.pixels,
                                                       check_dem_file(prov, dem),
                                                       sun_elevation_deg, sun_azimuth_deg,
                                                       img.georef))
        say(f"terrain: {r.inputs.terrain_source}")
        return r
    else:
        raise InputError(NO_TERRAIN)
    r.inputs = inputs_from_plan(plan, r.scene)
    return r


def _check_scene(prov: Any, scene_dir: str, scene: Any) -> None:
    """The scene folder must be the plan's world (its parameters, or the plan's image)."""
    from planner.plan_io import check_scene

    d = Path(scene_dir)
    check_scene(prov, d, scene.params.to_dict(), [d / "image.png", d / "image.tif"])


def _terrain(plan: Plan, image: Any, dem: str | None, sun_elevation_deg: float | None,
             sun_azimuth_deg: float | None, georef: Any = None) -> tuple[Any, str]:
    """Terrain for a plan on a real image: the DEM when given, else photoclinometry under the
    sun given here or recorded in the plan."""
    from planner.orbital.dem import describe_source, read_dem
    from planner.orbital.photoclinometry import photoclinometry

    mpp = plan.frame.mpp
    if dem is not None:
        grid = read_dem(dem, image.shape[:2], mpp, georef)
        return grid.elevation_m, describe_source("dem", path=dem, note=grid.note)
    sun = plan.config.illumination
    elev_deg = sun_elevation_deg if sun_elevation_deg is not None else sun.sun_elevation_deg
    az_deg = sun_azimuth_deg if sun_azimuth_deg is not None else sun.sun_azimuth_deg
    if elev_deg is None or az_deg is None:
        raise InputError(NO_TERRAIN)
    return (photoclinometry(image, mpp, elev_deg, az_deg),
            describe_source("photoclinometry", sun_elevation_deg=elev_deg,
                            sun_azimuth_deg=az_deg))


def write_results(result: RunResult, out: Path, track: bool = True) -> int:
    """report.json and (with ``track``) track.npz into ``out``; print the verdict, the replans
    and where the files went. Exit code 0 when the run passed, 130 when it was interrupted
    (Ctrl-C, a stop signal), 1 when it failed."""
    from sim.interrupts import EXIT_INTERRUPTED
    from sim.report import write_track

    m = result.mission
    rep = m.report
    a = rep.arena
    say(f"arena: {a['hfield_shape'][1]} x {a['hfield_shape'][0]} cells at {a['hfield_mpp']:g} m, "
        f"{a['rock_geoms']} rock geoms; setup {a['setup_wall_s']:.2f} s")
    # The verdict first: a disk that refuses the files must not hide it.
    show_verdict(rep.summary())
    for r in rep.replans:
        say(f"  replan t {r.t_s:7.1f} s at ({r.x_m:.1f}, {r.y_m:.1f}) m: {r.reason}, "
            f"remaining {r.old_remaining_m:.1f} -> {r.new_remaining_m:.1f} m, "
            f"{r.expanded} expanded")
    paths = {"report": rep.write(out / "report.json")}
    if track:
        paths["track"] = write_track(out / "track.npz", m.steps, m.rays, m.routes)
    for name, p in paths.items():
        say(f"{name:>12}: {p}")
    if rep.verdict == "interrupted":
        return EXIT_INTERRUPTED
    return 0 if rep.passed else 1


def main(args: argparse.Namespace) -> int:
    from sim.cli.plan import write_replay
    from sim.replay_data import plan_recording_id
    from sim.studies.run_once import SimOptions, drive

    check_out(args.out)
    plan, doc = read_plan(args.plan)
    result = plan_world(plan, doc, args.scene, args.dem, args.sun_elevation, args.sun_azimuth)
    out = run_dir(args.out, "sim", SIM_OUTPUTS, args.overwrite)
    inputs = result.inputs
    say(f"simulation: {len(inputs.waypoints_m)} waypoints, {inputs.planned_length_m:.1f} m "
        f"planned, {args.hidden_rocks} hidden rocks on the route (seed {args.seed})")
    drive(inputs, SimOptions(hidden_rocks=args.hidden_rocks, seed=args.seed), result, log=say)
    code = write_results(result, out, track=not args.no_track)
    if not args.no_replay:
        write_replay(out / "mission.rrd", result, plan_recording_id(doc))
    return code
