"""``rover-mission scene``: generate the built-in synthetic Lacus Mortis site, render its
orbital image and write the scene folder (default ``logs/scene-seed<N>/``)."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

from planner.core.errors import InputError
from planner.core.illumination import DEFAULT_SUN_AZIMUTH_DEG, DEFAULT_SUN_ELEVATION_DEG
from sim.cli import COMMANDS
from sim.cli._common import SEED_MAX, finite_float, run_dir


def register(subparsers: argparse._SubParsersAction) -> None:
    sub = subparsers.add_parser(
        "scene", help=COMMANDS["scene"],
        description="Generate the default synthetic lunar site (truth terrain, rocks, hazards) "
        "and render its orbital image. Default sun: a Lacus Mortis morning, "
        f"{DEFAULT_SUN_ELEVATION_DEG:g} deg high at azimuth {DEFAULT_SUN_AZIMUTH_DEG:g} deg "
        "(clockwise from north, toward the sun).")
    sub.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sub.add_argument("--sun-elevation", type=finite_float, default=DEFAULT_SUN_ELEVATION_DEG,
                     metavar="DEG", help="sun elevation in degrees, 0.5..90 (default %(default)g)")
    sub.add_argument("--sun-azimuth", type=finite_float, default=DEFAULT_SUN_AZIMUTH_DEG,
                     metavar="DEG",
                     help="azimuth toward the sun, degrees clockwise from north "
                     "(default %(default)g)")
    sub.add_argument("--off-nadir", type=finite_float, default=0.0, metavar="DEG",
                     help="camera emission angle, 0..45 degrees (default 0, nadir)")
    sub.add_argument("--view-azimuth", type=finite_float, default=0.0, metavar="DEG",
                     help="azimuth the camera looks along when off nadir (default 0)")
    sub.add_argument("--mpp", type=finite_float, default=1.0, metavar="M",
                     help="metres per pixel, 0.5..4 (default 1)")
    sub.add_argument("--extent", type=finite_float, default=2560.0, metavar="M",
                     help="side of the square site in metres (default 2560)")
    sub.add_argument("--out", default=None, metavar="DIR",
                     help="output folder (default logs/scene-seed<N>/)")
    sub.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sim.scene.generate import SceneParams, generate_scene
    from sim.scene.io import save_scene
    from sim.scene.render import check_view_angles, render_orbital

    if not 0 <= args.seed <= SEED_MAX:
        raise InputError(f"--seed must be in [0, {SEED_MAX}], got {args.seed}")
    check_view_angles(args.sun_elevation, args.sun_azimuth, args.off_nadir, args.view_azimuth)
    params = dataclasses.replace(SceneParams(), seed=args.seed, mpp=args.mpp,
                                 extent_m=args.extent)
    params.validate()
    out = Path(args.out) if args.out is not None else Path("logs") / f"scene-seed{args.seed}"
    from sim.outputs import check_out_path

    check_out_path(out)
    print(f"scene: seed {args.seed}, {args.extent:g} m at {args.mpp:g} m/px")
    t = time.perf_counter()
    scene = generate_scene(params, progress=lambda line: print(f"  {line}", flush=True))
    print(f"  generated in {time.perf_counter() - t:.1f} s")
    t = time.perf_counter()
    image = render_orbital(scene, args.sun_elevation, args.sun_azimuth, args.off_nadir,
                           args.view_azimuth)
    print(f"  rendered (sun {args.sun_elevation:g} deg at azimuth {args.sun_azimuth:g} deg, "
          f"off-nadir {args.off_nadir:g} deg) in {time.perf_counter() - t:.1f} s", flush=True)
    t = time.perf_counter()
    sun = {"elevation_deg": args.sun_elevation, "azimuth_deg": args.sun_azimuth,
           "off_nadir_deg": args.off_nadir, "view_azimuth_deg": args.view_azimuth}
    # Locked while written (a second writer is refused); a scene folder is rewritten whole
    # (the same seed and options give the same scene), so its files are not "stale".
    out = run_dir(str(out), "scene")
    paths = save_scene(scene, out, image=image, sun=sun)
    print(f"  wrote {len(paths)} files in {time.perf_counter() - t:.1f} s")
    print(f"scene written to {out}/ ({', '.join(sorted(paths))})")
    return 0
