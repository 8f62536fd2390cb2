"""Mission replay: every stage of a mission logged with rerun (0.41, pinned) to one ``.rrd``.

This package is the only importer of rerun (import-linter contract 3), and only its logging
modules import it; importing the package itself does not (the recording names below load their
module on first use), so a run without a replay never pays rerun's import. A reviewer opens
one file and sees, in order, how the plan was made and how the rover drove it:

- ``/orbit/**`` (2-D, static): the orbital image; detected hazards and, as a separate layer,
  the truth hazards; the pit outline and its rim goals; LZ candidates (viable / rejected); the
  lander and rover configuration spaces; the final LZ disc, route and goal; with terrain, the
  slope layer (``/orbit/terrain/slope``: bins up to the plan's limit, beyond it, walls), the
  viewshed of the goal's camera over the pit (``/orbit/terrain/viewshed``), the vantages by
  view and the route coloured by the slope under it.
- timeline ``iteration`` (SA only): each iteration's candidate start, goal and grid path on the
  map (``/orbit/sa/**``, green accepted, red rejected) and the energies as time series
  (``/optimize/**``: candidate, current, best - the paper's Figs. 5 and 6).
- timeline ``sim_time`` (duration, s): ``/sim/world/**`` in 3-D, site metres ENU (the MuJoCo
  world frame): the truth terrain as a decimated ``Mesh3D`` coloured by the orbital image, the
  rover pose and body, its track, sensor rays, hidden rocks when first detected, each route
  (planned and replanned); ``/sim/plots/**``: odometer against the requirement, speed, tilt,
  distance to goal; ``/events/**``: replans, detections, verdict as ``TextLog``.

One concern a module:

- ``style``: the app id, the timelines, the map's class ids and the colours;
- ``data``: what is drawn as plain arrays (``SimLog``, ``Terrain``, ``terrain_mesh``);
  ``terrain_layers``: the plan's terrain layers as arrays; ``views``: where the views open;
  ``recording_id``: one recording id for every replay of one plan (none of these imports rerun);
- ``orbit``, ``optimization``, ``drive``: each stage logged; ``record``: the layout
  (``blueprint``) and the facade ``record_mission``.

Masks are ``SegmentationImage`` (run-length friendly, the file's LZ4 squeezes them), the image a
JPEG.
"""

from __future__ import annotations

import importlib
from typing import Any

from sim.replay.data import ReplanEvent, ReplayOptions, SimLog, Terrain, sim_log_from, terrain_mesh
from sim.replay.recording_id import plan_recording_id
from sim.replay.style import (
    APP_ID,
    CLS_DETECTED,
    CLS_FREE,
    CLS_LANDER,
    CLS_ROVER,
    CLS_TRUTH,
    T_ITER,
    T_SIM,
)
from sim.replay.views import ViewDefaults, view_defaults

# The names that need rerun, and the module of each: loaded when first asked for.
_RECORDING = {"blueprint": "record", "record_mission": "record", "log_orbit_map": "orbit",
              "log_terrain": "orbit", "log_final_plan": "orbit",
              "log_optimization": "optimization", "log_simulation": "drive"}

# The replay's public names, whichever module holds them.
__all__ = ["APP_ID", "CLS_DETECTED", "CLS_FREE", "CLS_LANDER", "CLS_ROVER", "CLS_TRUTH",
           "T_ITER", "T_SIM", "ReplanEvent", "ReplayOptions", "SimLog", "Terrain",
           "ViewDefaults", "blueprint", "log_final_plan", "log_optimization", "log_orbit_map",
           "log_simulation", "log_terrain", "plan_recording_id", "record_mission",
           "sim_log_from", "terrain_mesh", "view_defaults"]


def __getattr__(name: str) -> Any:
    module = _RECORDING.get(name)
    if module is None:
        raise AttributeError(f"module 'sim.replay' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"sim.replay.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_RECORDING))
