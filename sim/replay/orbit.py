"""The replay's static map (``/orbit/**``, 2-D): the orbital image; detected hazards and, as a
separate layer, the truth hazards; the pit outline and its rim goals; LZ candidates (viable /
rejected); the lander and rover configuration spaces; the terrain layers; the final LZ disc,
route and goal. Overlays are shifted half a pixel to rerun's image coordinates (``map_xy``)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from planner.core.errors import InputError
from planner.core.frames import GridFrame
from planner.core.raster import to_uint8
from sim.replay import terrain_layers as rt_
from sim.replay.data import ReplayOptions, closed, map_xy, rc_xy
from sim.replay.style import (
    ANNOTATIONS,
    BLUE,
    CLS_DETECTED,
    CLS_LANDER,
    CLS_ROVER,
    CLS_TRUTH,
    CYAN,
    GREEN,
    GREY,
    LZ_CIRCLE_VERTICES,
    MAGENTA,
    ORANGE,
    REJECTED,
    VIABLE,
)

if TYPE_CHECKING:
    from planner.mission import Plan


def log_orbit_map(rec: rr.RecordingStream, plan: Plan, image: np.ndarray,
                  scene: Any | None = None, *, include_truth: bool = True,
                  opts: ReplayOptions | None = None) -> None:
    """Static 2-D layers under ``/orbit``: image, hazards (detected, truth), pit and rim goals,
    LZ candidates, configuration spaces, the final LZ-route-goal."""
    opts = opts or ReplayOptions()
    frame: GridFrame = plan.frame
    img = np.asarray(image)
    if img.shape[:2] != frame.shape:
        raise InputError(f"image: shape {img.shape[:2]} does not match the plan's grid "
                         f"{frame.shape}")
    img8 = img if img.dtype == np.uint8 else to_uint8(img)
    rec.log("/orbit", rr.AnnotationContext(ANNOTATIONS), static=True)
    rec.log("/orbit/image", rr.Image(img8).compress(jpeg_quality=opts.jpeg_quality),
            static=True)

    def mask(path: str, m: np.ndarray, cls: int, order: float) -> None:
        seg = np.asarray(m, dtype=bool).astype(np.uint8) * np.uint8(cls)
        rec.log(path, rr.SegmentationImage(seg, draw_order=order), static=True)

    # Bottom to top: the wide C-spaces, the truth, then what the planner detected (so a truth
    # hazard left showing in orange is one the detector missed).
    mask("/orbit/cspace/lander", plan.lander_obstacle, CLS_LANDER, 1.0)
    mask("/orbit/cspace/rover", plan.rover_obstacle, CLS_ROVER, 2.0)
    if scene is not None and include_truth:
        mask("/orbit/hazards/truth", scene.hazard_mask, CLS_TRUTH, 3.0)
    mask("/orbit/hazards/detected", plan.hazards.occupancy, CLS_DETECTED, 4.0)
    if scene is not None and include_truth:
        pit_truth = getattr(scene, "pit", None)
        if pit_truth is not None and getattr(pit_truth, "outline_px", None) is not None:
            rec.log("/orbit/truth/pit_outline",
                    rr.LineStrips2D([closed(map_xy(pit_truth.outline_px))], colors=[ORANGE],
                                    radii=[-1.5]), static=True)

    pit = plan.pit
    rec.log("/orbit/pit/outline", rr.LineStrips2D([closed(map_xy(pit.outline_px))],
                                                  colors=[MAGENTA], radii=[-1.5]), static=True)
    rec.log("/orbit/pit/rim_goals", rr.Points2D(rc_xy(plan.rim_goals_rc), colors=[BLUE],
                                                radii=[-1.5]), static=True)
    c = plan.candidates
    rec.log("/orbit/candidates/viable", rr.Points2D(map_xy(c.px[c.viable]), colors=[VIABLE],
                                                    radii=[-1.0]), static=True)
    rec.log("/orbit/candidates/rejected", rr.Points2D(map_xy(c.px[~c.viable]),
                                                      colors=[REJECTED], radii=[-0.6]),
            static=True)
    log_terrain(rec, plan)
    log_final_plan(rec, plan)


def log_terrain(rec: rr.RecordingStream, plan: Plan) -> None:
    """The terrain layers (``/orbit/terrain/**``, arrays from ``sim.replay.terrain_layers``): the
    slope layer, the viewshed of the goal's camera over the pit, the vantages coloured by
    their view, the route coloured by the slope under it. Nothing without terrain."""
    layers = plan.terrain
    if layers is None:
        return
    rec.log("/orbit/terrain/slope", rr.SegmentationImage(
        rt_.slope_classes(layers.rover_slope_deg, layers.slope_limit_deg, layers.wall),
        draw_order=2.5), static=True)
    seen = rt_.goal_viewshed(plan)
    if seen is not None:
        v = plan.goals.vantages
        rec.log("/orbit/terrain/viewshed", rr.SegmentationImage(seen, draw_order=4.5),
                static=True)
        rec.log("/orbit/pit/vantages", rr.Points2D(
            rc_xy(v.cells_rc), colors=rt_.vantage_colours(v.view, v.ok, CYAN, GREY),
            radii=[-1.2], labels=[f"view {x:.2f}" for x in v.view]), static=True)
    route = rt_.route_slope_strips(plan)
    if route is not None:
        strips, rgb, worst = route
        rec.log("/orbit/plan/route_slope", rr.LineStrips2D(strips, colors=rgb, radii=[-2.0]),
                static=True)
        rec.log("/orbit/plan/worst_slope", rr.Points2D(
            worst, radii=[-6.0], colors=[MAGENTA],
            labels=[f"worst slope {plan.route_terrain.worst_slope_deg:.1f} deg"]), static=True)


def log_final_plan(rec: rr.RecordingStream, plan: Plan) -> None:
    """The chosen LZ (its centre and the lander's footprint circle), waypoint route, grid path
    and goal."""
    b = plan.best
    r_px = plan.config.lander.diameter_m / 2.0 / plan.frame.mpp
    lz = rc_xy(np.array(b.start_rc))
    rec.log("/orbit/plan/lz", rr.Points2D(lz, radii=[-5.0], colors=[GREEN], labels=["LZ"]),
            static=True)
    ang = np.linspace(0.0, 2.0 * np.pi, LZ_CIRCLE_VERTICES, endpoint=False)
    circle = lz + r_px * np.stack([np.cos(ang), np.sin(ang)], axis=1).astype(np.float32)
    rec.log("/orbit/plan/lz_footprint", rr.LineStrips2D([closed(circle)], colors=[GREEN],
                                                        radii=[-1.5]), static=True)
    rec.log("/orbit/plan/goal", rr.Points2D(rc_xy(np.array(b.goal_rc)), radii=[-6.0],
                                            colors=[CYAN], labels=["goal"]), static=True)
    rec.log("/orbit/plan/grid_path", rr.LineStrips2D([rc_xy(b.path_rc)], colors=[GREY],
                                                     radii=[-1.0]), static=True)
    rec.log("/orbit/plan/route", rr.LineStrips2D(
        [rc_xy(b.polyline_rc)], colors=[GREEN], radii=[-2.5],
        labels=[f"{b.polyline_length_m:.1f} m"]), static=True)


# --------------------------------------------------------------------------------------------
# stage: optimisation
