"""The replay's names and colours: the application id, the two timelines, the class ids of
the map's masks (one ``AnnotationContext`` on ``/orbit`` colours them all, the terrain layers'
classes with them), the colours of lines and points, and the rover's body box. No rerun
here."""

from __future__ import annotations

APP_ID = "rover-mission"
T_ITER = "iteration"
T_SIM = "sim_time"

# Class ids of the map masks (one AnnotationContext on /orbit colours them all). Class 0 is
# free ground: fully transparent, so the image shows through everywhere no layer claims. The
# C-spaces are faint (they cover much of the map), the hazards strong.
CLS_FREE, CLS_DETECTED, CLS_TRUTH, CLS_LANDER, CLS_ROVER = 0, 1, 2, 3, 4
# Slope layer classes (gentle ground stays class 0, transparent) and the viewshed's.
CLS_SLOPE_MID, CLS_SLOPE_HIGH, CLS_SLOPE_OVER, CLS_WALL, CLS_VIEW = 5, 6, 7, 8, 9
ANNOTATIONS = [
    (CLS_FREE, "free ground", (0, 0, 0, 0)),
    (CLS_DETECTED, "detected hazard", (255, 40, 40, 170)),
    (CLS_TRUTH, "truth hazard", (255, 170, 0, 140)),
    (CLS_LANDER, "lander C-space obstacle", (190, 90, 255, 45)),
    (CLS_ROVER, "rover C-space obstacle", (60, 140, 255, 70)),
    (CLS_SLOPE_MID, "slope 5 deg to half the plan's limit", (255, 230, 0, 60)),
    (CLS_SLOPE_HIGH, "slope half the limit to the limit", (255, 130, 0, 110)),
    (CLS_SLOPE_OVER, "slope over the plan's limit", (230, 0, 40, 150)),
    (CLS_WALL, "wall (steeper than terrain.wall_slope_deg)", (150, 0, 120, 190)),
    (CLS_VIEW, "pit surface in sight of the goal's camera", (120, 255, 255, 150)),
]
GREEN, RED, YELLOW, CYAN, BLUE, WHITE = ((40, 220, 60), (235, 50, 50), (255, 220, 0),
                                         (0, 220, 255), (90, 150, 255), (240, 240, 240))
GREY, ORANGE, MAGENTA = (150, 150, 150), (255, 140, 0), (255, 0, 200)
# Points are drawn opaque (an alpha only darkens them), so faint means a colour near the
# image's own greys: LZ candidates viable white, rejected mid-grey.
VIABLE, REJECTED = (250, 250, 250), (105, 105, 105)
LZ_CIRCLE_VERTICES = 72

# Chassis box of models/rover.xml (half sizes and offset above the chassis origin, m). The
# replay draws the body without loading MuJoCo; keep in step with the model.
ROVER_HALF_SIZES_M = (0.40, 0.30, 0.11)
ROVER_BOX_OFFSET_M = (0.0, 0.0, 0.14)
