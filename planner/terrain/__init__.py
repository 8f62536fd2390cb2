"""The terrain the planner plans on: an elevation estimate (``Terrain``: a co-registered
orbital DTM, or photoclinometry from the image) and its layers (``terrain_layers``: slope over
the rover's and the lander's footprints, step, steep walls as hazards). ``planner.costmap``
composes the rover's layers into the costmap; ``planner.vantage`` looks into the pit from the
rim on the same elevation."""

from planner.terrain.layers import TerrainLayers, cost_layers, slope_along, terrain_layers
from planner.terrain.source import (
    DTM_SLOPE_RMS_DEG,
    KINDS,
    PC_SLOPE_RMS_DEG,
    REFINED_SLOPE_RMS_DEG,
    Terrain,
    load_terrain,
    refine_with_shading,
    terrain_from_dem,
    terrain_from_image,
)
from planner.terrain.surface import (
    plane_gradient,
    slope_and_step,
    slope_deg,
    step_m,
    window_cells,
)

__all__ = ["DTM_SLOPE_RMS_DEG", "KINDS", "PC_SLOPE_RMS_DEG", "REFINED_SLOPE_RMS_DEG", "Terrain",
           "TerrainLayers", "cost_layers", "load_terrain", "plane_gradient", "refine_with_shading",
           "slope_along", "slope_and_step", "slope_deg", "step_m", "terrain_from_dem",
           "terrain_from_image", "terrain_layers", "window_cells"]
