"""What a simulated traverse produced, and the report built from it: per-step records (numpy
columns, for columnar logging), the replans, the first detection of each obstacle, sensor rays
at a reduced rate, the routes, and the ``SimReport`` written as ``report.json`` with its
sections (hidden-rock accounting, arena, extra).

Verdicts: ``goal_reached``, ``stuck``, ``tipped_over``, ``unsafe_tilt``, ``collision``,
``time_limit``, ``interrupted`` (the stop rules: ``sim.stop_rules``). ``tilt_section``: how
long the rover tilted past 10, 15 and 20 deg, and where its worst tilt was and on what. A run
passes when the goal is reached, the odometer reaches the requirement, and no rock was touched
(``mission_passed``).

One concern a module:

- ``sim.report.verdict``: the verdicts, the pass rule and the reason the report gives;
- ``sim.report.ledger``: the rock ledger (met, detected, touched, what the cameras had of each)
  and its sections ``hidden`` and ``contacts``;
- ``sim.report.sections``: the computed sections ``arena``, ``tilt`` and ``extra``;
- ``sim.report.document``: ``SimReport`` and the dataclasses it lists, and their JSON;
- ``sim.report.track``: the per-step records, rays and routes, and ``track.npz``.

Every public name is importable from ``sim.report`` as well.

Units: m, s, rad in arrays; degrees only where the name says ``_deg``.
"""

from sim.report.document import (
    DECIMALS,
    REPORT_SCHEMA,
    REPORT_SCHEMA_VERSION,
    Collision,
    Detection,
    Replan,
    RockEvent,
    SimReport,
)
from sim.report.ledger import PASSED_BY_M, VISIBILITY, VISIBILITY_NOTES, RockLedger
from sim.report.sections import (
    COVERAGE_EVERY_STEPS,
    TILT_THRESHOLDS_DEG,
    _longest_spell_s,  # tests/test_stop_rules.py checks it from here
    arena_section,
    corridor_covers_track,
    extra_section,
    terrain_slope_deg,
    tilt_section,
)
from sim.report.track import STEP_FIELDS, RayLog, Route, StepLog, write_track
from sim.report.verdict import VERDICTS, mission_passed, verdict_reason

__all__ = ["COVERAGE_EVERY_STEPS", "DECIMALS", "PASSED_BY_M", "REPORT_SCHEMA",
           "REPORT_SCHEMA_VERSION", "STEP_FIELDS", "TILT_THRESHOLDS_DEG", "VERDICTS",
           "VISIBILITY", "VISIBILITY_NOTES", "Collision", "Detection", "RayLog", "Replan",
           "RockEvent", "RockLedger", "Route", "SimReport", "StepLog", "_longest_spell_s",
           "arena_section", "corridor_covers_track", "extra_section", "mission_passed",
           "terrain_slope_deg", "tilt_section", "verdict_reason", "write_track"]
