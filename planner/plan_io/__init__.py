"""The plan product on disk, the only writer and reader of plan.json.

A plan folder holds ``plan.json`` (schema ``rover-mission/plan``, version 2: LZ, goal, route,
rim goals, lengths, config, seed, the optimiser and its trace, times), the plan's rasters as
lossless 8-bit PNGs on the image grid (255 = True: the rover and lander configuration spaces,
the hazard mask, the pit mask) and ``plan_arrays.npz`` (the LZ candidates with their viable
flags, the hazard regions' kinds and the optimiser's per-iteration paths), each named in
plan.json. ``save_plan`` writes them atomically, plan.json last (so it never names a missing
file); ``load_plan`` rebuilds the ``Plan`` without re-planning, checking everything it reads.

The hazard regions are the 8-connected components of the hazard mask (their cells and
outlines follow from it: ``HazardRegion.outline_px``); the costmap is rebuilt from the rover
C-space (its only layer today); lengths and path costs are recomputed from the waypoints and
the grid path, and a plan.json that disagrees with them is refused. ``provenance`` records
what the plan was made from (``planner.plan_io.provenance``: scene parameters, or the image's
and DEM's SHA-256) so that a plan is never driven on another world.
"""

from planner.plan_io.provenance import (
    Provenance,
    check_dem_file,
    check_image_file,
    check_scene,
    file_sha256,
    image_provenance,
    read_provenance,
    scene_provenance,
)
from planner.plan_io.read import load_plan, read_plan_document
from planner.plan_io.write import (
    ARRAYS_FILE,
    PLAN_FILE,
    PLAN_SCHEMA,
    PLAN_SCHEMA_VERSION,
    RASTERS,
    plan_document,
    save_plan,
)

__all__ = ["ARRAYS_FILE", "PLAN_FILE", "PLAN_SCHEMA", "PLAN_SCHEMA_VERSION", "RASTERS",
           "Provenance", "check_dem_file", "check_image_file", "check_scene", "file_sha256",
           "image_provenance", "load_plan", "plan_document", "read_plan_document",
           "read_provenance", "save_plan", "scene_provenance"]
