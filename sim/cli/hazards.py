"""``rover-mission hazards IMAGE --mpp M --out DIR``: MSER hazard detection alone.

Writes ``hazards.geojson`` (a FeatureCollection, one Polygon per hazard in pixel coordinates
``(col, row)``, vertices at the centres of the region's boundary cells) and ``hazard_mask.png``
(255 = hazard), both atomically; and for a GIS, ``hazard_mask.tif`` and ``hazards.gpkg`` in the
image's CRS and map coordinates (site metres for an image without georeference). 8-bit
images go to MSER as they are; 16-bit images are mapped to 8 bits linearly from their 0.5 to
their 99.5 percentile (robust to hot and dead pixels), compressing only, never spreading fewer
than 256 used levels apart (see ``planner.core.raster.to_uint8``). With the image's sun
(``--sun-elevation``, ``--sun-azimuth``, from its metadata or its PDS/ISIS label), detection
keeps only features whose shading implies a steep wall.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.orbital.hazards.params import HazardParams
from sim.cli import COMMANDS
from sim.cli._common import (
    HAZARD_OUTPUTS,
    add_overwrite,
    check_out,
    existing_file,
    finite_float,
    positive_float,
    run_dir,
    say,
)

if TYPE_CHECKING:
    from planner.orbital.hazards import HazardMap


def register(sub: Any) -> None:
    p = sub.add_parser("hazards", help=COMMANDS["hazards"], description=__doc__)
    p.add_argument("image", type=existing_file,
                   help="orbital image, 8 or 16 bit: any raster GDAL reads (GeoTIFF, "
                   "ISIS3 cube, PDS3, JPEG2000, PNG)")
    p.add_argument("--mpp", type=positive_float,
                   help="metres per pixel (required unless the image is a GeoTIFF with a scale)")
    p.add_argument("--min-diameter", type=positive_float, default=HazardParams.min_diameter_m,
                   metavar="M", help="smallest obstacle in metres (default %(default)s)")
    p.add_argument("--max-diameter", type=positive_float, default=HazardParams.max_diameter_m,
                   metavar="M", help="features wider than this are terrain, not obstacles "
                   "(default %(default)s)")
    p.add_argument("--sun-elevation", type=finite_float, default=None, metavar="DEG",
                   help="sun elevation in degrees, from the image's metadata (e.g. 90 - LROC's "
                   "incidence angle): keeps only features whose shading implies a steep wall")
    p.add_argument("--sun-azimuth", type=finite_float, default=None, metavar="DEG",
                   help="sun azimuth, degrees clockwise from image up, for the kind guess "
                   "(default: estimated from the image)")
    p.add_argument("--out", help="output folder (default logs/hazards-<time>)")
    add_overwrite(p)
    p.set_defaults(func=main)


def geojson(hm: HazardMap) -> dict:
    """FeatureCollection of the hazards; geometry in pixel (col, row), centre also in metres."""
    frame = GridFrame(shape=hm.occupancy.shape, mpp=hm.mpp)
    features = []
    for i, r in enumerate(hm.regions):
        ring = r.outline_px().astype(float)
        if len(ring) < 3:  # a one- or two-cell-wide sliver: use its cells' bounding box
            (c0, r0), (c1, r1) = r.pixels.min(axis=0), r.pixels.max(axis=0)
            ring = np.array([[c0, r0], [c1, r0], [c1, r1], [c0, r1]], float)
        coords = [[float(x), float(y)] for x, y in ring]
        coords.append(coords[0])  # GeoJSON rings are closed
        centre_m = frame.px_to_m(np.array(r.center_px))
        features.append({
            "type": "Feature",
            "id": i + 1,
            "geometry": {"type": "Polygon", "coordinates": [coords]},
            "properties": {
                "kind": r.kind,
                "polarity": r.polarity,
                "centre_px": [round(r.center_px[0], 2), round(r.center_px[1], 2)],
                "centre_m": [round(float(centre_m[0]), 3), round(float(centre_m[1]), 3)],
                "equivalent_diameter_m": round(r.equivalent_diameter_m, 3),
                "area_px": len(r.pixels),
            },
        })
    params = hm.params_dict()
    params["stretch_percentiles"] = list(params["stretch_percentiles"])
    return {"type": "FeatureCollection", "features": features,
            "properties": {"coordinates": "pixel (col, row), row 0 at the top (north)",
                           "mpp": hm.mpp, "shape": list(hm.occupancy.shape),
                           "sun_azimuth_deg": hm.sun_azimuth_deg, "params": params,
                           "counts": hm.counts}}


def _write_png(path: Path, mask: np.ndarray) -> None:
    import cv2

    from planner.core.atomic import atomic_write_with

    def writer(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), np.where(mask, 255, 0).astype(np.uint8)):
            raise InputError(f"{path}: could not write the PNG")
    atomic_write_with(path, writer)


def main(args: Any) -> int:
    from planner.core.atomic import atomic_write_json
    from planner.core.illumination import Illumination
    from planner.core.raster import load_image
    from planner.orbital.hazards import detect_hazards

    check_out(args.out)
    given = Illumination(args.sun_elevation, args.sun_azimuth)  # validates before any work
    if args.min_diameter >= args.max_diameter:
        raise InputError(f"--min-diameter {args.min_diameter:g} m: expected less than "
                         f"--max-diameter {args.max_diameter:g} m")
    img = load_image(args.image, args.mpp)
    sun = given.filled_from(img.illumination)  # an angle not given: the image's label/sidecar
    # No feature is wider than the image: a larger limit means "drop none" (and a huge one
    # would overflow MSER's area bound).
    diag_m = float(np.hypot(*img.shape)) * img.mpp
    max_d = min(args.max_diameter, diag_m)
    if args.min_diameter >= max_d:
        raise InputError(f"--min-diameter {args.min_diameter:g} m: expected less than the "
                         f"image's {diag_m:.0f} m diagonal ({args.image})")
    params = HazardParams(min_diameter_m=args.min_diameter, max_diameter_m=max_d,
                          sun_elevation_deg=sun.sun_elevation_deg,
                          sun_azimuth_deg=sun.sun_azimuth_deg)
    out = run_dir(args.out, "hazards", HAZARD_OUTPUTS, args.overwrite)
    say(f"hazards: {img.source} ({img.shape[1]} x {img.shape[0]} px, {img.mpp:g} m/px)")
    t0 = time.perf_counter()
    hm = detect_hazards(img.pixels, img.mpp, params)
    dt = time.perf_counter() - t0
    gj_path = out / "hazards.geojson"
    mask_path = out / "hazard_mask.png"
    atomic_write_json(gj_path, geojson(hm), indent=None)
    _write_png(mask_path, hm.occupancy)
    from planner.products.write import GEOTIFFS, write_hazards_gpkg, write_mask_geotiff

    tif_path = write_mask_geotiff(out / GEOTIFFS["hazard_mask"][0], hm.occupancy,
                                  img.map_georef, GEOTIFFS["hazard_mask"][1])
    gpkg_path = write_hazards_gpkg(out / "hazards.gpkg", hm, img.map_georef)
    c = hm.counts
    sun = "unknown" if hm.sun_azimuth_deg is None else f"{hm.sun_azimuth_deg:.0f} deg"
    say(f"  {c['total']} hazards in {dt:.2f} s: {c['crater']} crater, {c['rock']} rock, "
        f"{c['mound']} mound, {c['unknown']} unknown; {c['terrain_dropped']} terrain-size "
        f"regions dropped; sun azimuth {sun}")
    say(f"  occupancy {100.0 * hm.occupancy.mean():.2f} % of the image")
    say(f"  wrote {gj_path}")
    say(f"  wrote {mask_path}")
    crs = img.map_georef.authority or ("its CRS" if img.map_georef.has_crs else "site metres")
    say(f"  wrote {tif_path} and {gpkg_path} ({crs})")
    return 0
