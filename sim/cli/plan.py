"""``rover-mission plan``: the paper's LZ-path-goal optimisation on an image (or on the
built-in default scene). Writes the plan product (``planner.plan_io``: plan.json, its rasters;
plan_overlay.png with --overlay) and the replay ``mission.rrd``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG
from sim.cli import COMMANDS
from sim.cli._common import (
    PLAN_OUTPUTS,
    add_overwrite,
    check_out,
    existing_file,
    finite_float,
    naming,
    parse_xy,
    positive_float,
    run_dir,
    say,
    seed_int,
)

if TYPE_CHECKING:  # the heavy modules load when a command runs, not for --help
    from sim.studies.run_once import RunResult, RunSpec

# The planner's stages take the optimiser names from planner.optimize.registry; the parser
# lists them without importing the registry's optimisers.
OPTIMIZER_CHOICES = ("field", "sa", "exhaustive")
OBJECTIVE_CHOICES = ("at-least", "deviation")


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("image", nargs="?", type=existing_file,
                   help="orbital image: any grayscale raster GDAL reads (GeoTIFF, ISIS3 .cub, "
                   "PDS3 .IMG/.LBL, JPEG2000, PNG); omit to plan on the built-in default scene")
    p.add_argument("--mpp", type=positive_float, help="metres per pixel (required unless the "
                   "file has a georeference or a GeoTIFF pixel scale)")
    p.add_argument("--pit-center", metavar="X,Y", help="pit centre in pixels (col,row); default: "
                   "found automatically near the image centre")
    p.add_argument("--pit-center-m", metavar="X,Y", help="pit centre in site metres (x east, "
                   "y north from the image centre)")
    p.add_argument("--optimizer", choices=OPTIMIZER_CHOICES, help="default from the config: field")
    p.add_argument("--objective", choices=OBJECTIVE_CHOICES,
                   help="default from the config: at-least")
    p.add_argument("--config", type=existing_file,
                   help="mission config TOML (requirement, band, footprints, SA, "
                   "[hazards], [illumination])")
    p.add_argument("--seed", type=seed_int, default=0,
                   help="seed for LZ sampling and SA (default 0)")
    p.add_argument("--scene-seed", type=seed_int, default=0,
                   help="seed of the built-in scene when no image is given (default 0)")
    p.add_argument("--sun-elevation", type=finite_float, metavar="DEG",
                   help="sun elevation in degrees: of the built-in scene's rendering (default "
                   f"{DEFAULT_SUN_ELEVATION_DEG:g}), or of a real image (omitted: from "
                   "IMAGE.json beside it, else estimated from the shadows, see plan.json "
                   "site.sun); sharpens hazard detection and drives photoclinometry")
    p.add_argument("--sun-azimuth", type=finite_float, metavar="DEG",
                   help="sun azimuth in degrees clockwise from north (image up): of the "
                   f"built-in scene (default {DEFAULT_SUN_AZIMUTH_DEG:g}) or of a real image")
    p.add_argument("--dem", metavar="FILE", type=existing_file,
                   help="co-registered orbital DTM (GeoTIFF, e.g. an "
                   "LROC NAC DTM) to plan on, and for run to drive on; without it a given image "
                   "is planned on photoclinometry (the plan's notes say so) and the built-in "
                   "scene on its orbital DTM product (dtm.tif beside its truth)")
    p.add_argument("--allow-unresolved", action="store_true",
                   help="plan even when the image's pixels cannot show hazards of "
                   "hazards.min_diameter_m; the plan records it")
    p.add_argument("--no-replay", action="store_true",
                   help="do not write the rerun replay mission.rrd")
    p.add_argument("--no-products", action="store_true", help="do not write the GIS products "
                   "(hazard_mask/rover_cspace/lander_cspace.tif, plan.gpkg, route.geojson)")
    p.add_argument("--overlay", action="store_true",
                   help="also write plan_overlay.png, the plan drawn over the image (a large "
                   "PNG for people; the replay shows the same)")
    p.add_argument("--scene-cache", metavar="DIR", help="folder of the built-in scene cache, or "
                   "'off' (default: $ROVER_MISSION_SCENE_CACHE, else ~/.cache/rover-mission)")


def register(sub: Any) -> None:
    p = sub.add_parser("plan", help=COMMANDS["plan"],
                       description=__doc__)
    add_plan_arguments(p)
    p.add_argument("--out", help="output folder (default logs/plan-<time>)")
    add_overwrite(p)
    p.set_defaults(func=main)


def run_spec(args: argparse.Namespace, with_sim: bool) -> tuple[RunSpec, dict[str, Any]]:
    """The run the options describe (image or built-in scene, config, seed, pit hint), and the
    plan's provenance (what it was made from, recorded in plan.json)."""
    from planner.config import load_config
    from planner.core.frames import GridFrame
    from planner.core.illumination import Illumination
    from planner.core.raster import load_image
    from planner.plan_io import image_provenance, scene_provenance
    from sim.studies.run_once import BuiltinScene, GivenImage, RunSpec, SimOptions

    cfg = load_config(args.config)
    changes = {k: v for k, v in (("optimizer", args.optimizer), ("objective", args.objective))
               if v is not None}
    if args.allow_unresolved:
        changes["allow_unresolved"] = True
    cfg = cfg.replace(**changes) if changes else cfg
    centre = parse_xy(args.pit_center, "--pit-center")
    centre_m = parse_xy(args.pit_center_m, "--pit-center-m")
    if centre is not None and centre_m is not None:
        raise InputError("give --pit-center or --pit-center-m, not both")
    source: BuiltinScene | GivenImage
    if args.image is None:
        if args.mpp is not None:
            raise InputError("--mpp applies to a given IMAGE; the built-in scene has its own scale")
        if args.dem is not None:
            raise InputError("--dem applies to a given IMAGE; the built-in scene has its own "
                             "orbital DTM product")
        from sim.scene import SceneParams

        elev = DEFAULT_SUN_ELEVATION_DEG if args.sun_elevation is None else args.sun_elevation
        az = DEFAULT_SUN_AZIMUTH_DEG if args.sun_azimuth is None else args.sun_azimuth
        Illumination(elev, az)  # validates the angles before any work
        params = SceneParams(seed=args.scene_seed)
        params.validate()
        source = BuiltinScene(params, sun_elevation_deg=elev, sun_azimuth_deg=az)
        frame = GridFrame((round(params.extent_m / params.mpp),) * 2, params.mpp)
        provenance: dict[str, Any] = scene_provenance(params.to_dict(), elev, az)
    else:
        if args.dem is not None and not Path(args.dem).is_file():
            raise InputError(f"--dem {args.dem}: no such file; expected a co-registered "
                             "elevation GeoTIFF")
        img = load_image(args.image, args.mpp)
        # An angle not given on the command line comes from the image's metadata (its sidecar),
        # else stays unknown for detect_site to estimate from the shadows (plan.json site.sun).
        sun = Illumination(args.sun_elevation, args.sun_azimuth).filled_from(img.illumination)
        if sun.known:
            cfg = cfg.replace(illumination=sun)
        source = GivenImage(img.pixels, img.mpp, sun_elevation_deg=sun.sun_elevation_deg,
                            sun_azimuth_deg=sun.sun_azimuth_deg, source=img.source,
                            dem_path=args.dem, georef=img.georef)
        frame = GridFrame(img.pixels.shape[:2], img.mpp)
        if args.dem is not None:
            from planner.orbital.dem import load_dem

            load_dem(args.dem, img.pixels.shape[:2], img.mpp)  # a bad DEM fails before any work
        provenance = image_provenance(args.image, img.mpp, img.mpp_from, args.dem)
    if centre_m is not None:
        centre = tuple(float(v) for v in frame.m_to_px(centre_m))
    provenance["pit_center_px"] = None if centre is None else [float(v) for v in centre]
    sim = (SimOptions(hidden_rocks=args.hidden_rocks, seed=args.seed) if with_sim else None)
    return RunSpec(source, cfg, args.seed, centre, sim,
                   scene_cache=getattr(args, "scene_cache", None)), provenance


def write_plan(result: RunResult, provenance: dict[str, Any], out: Path,
               georef: Any = None, overlay: bool = False) -> str:
    """Save the plan product into ``out`` (plan.json last, with the LZ and goal in the map
    coordinates of ``georef``, the image's; with ``overlay`` plan_overlay.png too), print where
    each file went, and return the plan's recording id (its replays share it)."""
    from planner.plan_io import PLAN_FILE, save_plan
    from sim.replay_data import plan_recording_id

    paths = save_plan(result.plan, out, provenance, overlay=overlay, image=result.image,
                      georef=georef)
    for name, path in paths.items():
        say(f"{name:>12}: {path}")
    return plan_recording_id(json.loads((out / PLAN_FILE).read_text(encoding="utf-8")))


def write_replay(path: Path, result: RunResult, recording_id: str) -> Path:
    """The rerun replay of the run (the plan, and the drive when there was one)."""
    import time

    from sim.studies.run_once import record_replay

    t0 = time.perf_counter()
    out = record_replay(result, path, recording_id)
    say(f"      replay: {out} ({out.stat().st_size / 1e6:.1f} MB, "
        f"{time.perf_counter() - t0:.1f} s); open it with: rerun {out}")
    return out


def main(args: argparse.Namespace) -> int:
    from sim.studies.run_once import run_once

    check_out(args.out)
    spec, provenance = run_spec(args, with_sim=False)
    out = run_dir(args.out, "plan", PLAN_OUTPUTS, args.overwrite)
    say(f"planning: optimizer {spec.mission.optimizer}, objective {spec.mission.objective}, "
        f"requirement {spec.mission.requirement_m:g} m")
    try:
        result = run_once(spec, log=say, progress=True,
                          products_to=None if args.no_products else out)
    except InputError as exc:
        raise naming(args.image, exc) from None
    say(result.plan.summary())
    rec_id = write_plan(result, provenance, out, getattr(spec.source, "georef", None),
                        overlay=args.overlay)
    if not args.no_replay:
        write_replay(out / "mission.rrd", result, rec_id)
    return 0
