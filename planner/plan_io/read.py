"""Reading the plan product back: ``load_plan`` rebuilds a ``Plan`` from plan.json, its rasters
and arrays without re-planning, checking every field (the format is described in
``planner.plan_io``). Here: the document read with its size and nesting bounded, its provenance
checked (``planner.plan_io.provenance``), and its sections (``planner.plan_io.sections``, on the
field checks of ``planner.plan_io.fields``) put together into the ``Plan``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planner.core.errors import InputError
from planner.core.illumination import Illumination
from planner.objective import make_objective
from planner.optimize.space import build_space
from planner.plan import Plan
from planner.plan_io.provenance import read_provenance
from planner.plan_io.sections import SectionReader
from planner.plan_io.write import PLAN_FILE
from planner.site import SiteMap, site_record

MAX_PLAN_BYTES = 256 * 2**20  # a real plan.json is a few MB (its SA trace)
MAX_DEPTH = 16  # plan.json nests 4 deep; a deeper document is not one

# ---------------------------------------------------------------------------------------------
# reading: every defect is one InputError line naming plan.json and the field


def _depth(doc: Any) -> int:
    """Nesting depth of a JSON value (iterative: a hostile document cannot blow the stack)."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if deepest > MAX_DEPTH:
            break
        if isinstance(node, dict):
            stack.extend((v, d + 1) for v in node.values())
        elif isinstance(node, list):
            stack.extend((v, d + 1) for v in node if isinstance(v, dict | list))
    return deepest


def read_plan_document(path: str | Path) -> tuple[Path, dict[str, Any]]:
    """plan.json (``path``: the file or its folder) parsed, with its size and nesting
    bounded: ``(file, document)``; ``InputError`` naming the file otherwise."""
    p = Path(path)
    if p.is_dir():
        p = p / PLAN_FILE
    if not p.is_file():
        raise InputError(f"{p}: no such file; expected a plan.json written by save_plan")
    if p.stat().st_size > MAX_PLAN_BYTES:
        raise InputError(f"{p}: {p.stat().st_size:,} bytes is over {MAX_PLAN_BYTES:,}; not a "
                         f"plan.json")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid JSON ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise InputError(f"{p}: nested too deep for a plan.json (limit {MAX_DEPTH})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{p}: document: expected a JSON object")
    if _depth(doc) > MAX_DEPTH:
        raise InputError(f"{p}: nested too deep for a plan.json (limit {MAX_DEPTH})")
    return p, doc


def load_plan(path: str | Path) -> Plan:
    """The ``Plan`` of a plan folder (``path`` is its plan.json or the folder), rebuilt
    without re-planning. Raises ``InputError`` naming plan.json and the field on any defect."""
    p, doc = read_plan_document(path)
    return _Reader(p, doc).plan()


class _Reader(SectionReader):
    """One plan.json read whole: its sections in order, then the ``Plan`` they make."""

    def plan(self) -> Plan:
        self.header()
        read_provenance(self.doc, str(self.path))
        f = self.frame
        cfg = self.config()
        seed = self.number("seed", 0, 2**63 - 1, integer=True)
        vantage_mode = self.version >= 3 and self.doc.get("vantages") is not None
        objective = make_objective(cfg.objective, cfg.requirement_m, cfg.length_margin_m,
                                   cfg.goal.min_view if vantage_mode else 0.0)
        name = self.get("objective.name", str)
        if name != objective.name:
            raise self.fail("objective.name", f"{name!r} disagrees with the config's "
                            f"{objective.name!r}")
        source = self.get("image.source", str)
        elev = self.get("image.sun_elevation_deg", (int, float, type(None)))
        if elev is not None:
            elev = self.number("image.sun_elevation_deg", 1e-9, 90.0)

        masks = self.masks()
        hazard, pit_mask = masks["hazard_mask"], masks["pit_mask"]
        occupancy = hazard | pit_mask
        terrain = self.terrain(cfg)
        costmap = self.costmap(masks["rover_map"], terrain, cfg)
        pit = self.pit(pit_mask)

        arrays = self.arrays()
        cands = self.candidates(arrays)

        hz = self.hazards(arrays, hazard, cfg, f)
        rim = self.points("rim_goals.px", 1, cells=True)
        best = self.route(costmap, objective)
        opt = self.optimizer(arrays, best)
        timings = self.get("timings_s", dict)
        t = {str(k): self.number(f"timings_s.{k}", 0.0, value=v) for k, v in timings.items()}

        goals = self.goals(arrays, rim, pit_mask, terrain, cfg)
        sun, resolution = site_record(self.doc.get("site"), self.fail)
        site = SiteMap(f, hz, pit, occupancy,
                       Illumination(cfg.illumination.sun_elevation_deg,
                                    cfg.illumination.sun_azimuth_deg), source,
                       sun=sun, resolution=resolution)
        space = build_space(costmap, ~np.isfinite(costmap), f.mpp, cands.viable_px, rim,
                            objective)
        notes = [str(n) for n in self.doc.get("notes") or []] if self.version >= 3 else []
        return Plan(f, cfg, seed, objective, best, opt, pit, hz, cands, rim,
                    masks["lander_map"], masks["rover_map"], costmap, t, source, elev, site,
                    space, terrain, goals, notes)
