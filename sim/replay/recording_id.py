"""One recording id for every replay of one plan (the viewer merges recordings that share
it). No rerun here."""

from __future__ import annotations

import json
import uuid
from typing import Any

import numpy as np

from planner.core.errors import InputError


def plan_recording_id(plan_doc: dict[str, Any]) -> str:
    """The recording id of a plan's replays: a name-based UUID of the plan's content (the
    ``plan.json`` document, less its wall-clock timings), so the replay ``plan`` writes and the
    one ``simulate`` writes for the same plan share it and the viewer shows them as one
    recording. The same document in memory or read back from the file gives the same id."""
    if not isinstance(plan_doc, dict) or "lz" not in plan_doc:
        raise InputError("plan_doc: expected the plan.json document (a dict with an 'lz'), got "
                         f"{type(plan_doc).__name__}")
    doc = {k: v for k, v in plan_doc.items() if k not in _VOLATILE_PLAN_KEYS}
    prov = doc.get("provenance")
    if isinstance(prov, dict):  # wall seconds of stages (scene_s): not part of the plan
        doc["provenance"] = {k: v for k, v in prov.items() if not k.endswith("_s")}
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"), default=_json_default)
    return str(uuid.uuid5(_PLAN_NAMESPACE, text))


_VOLATILE_PLAN_KEYS = frozenset({"timings_s"})
_PLAN_NAMESPACE = uuid.uuid5(uuid.NAMESPACE_URL, "rover-mission/plan")


def _json_default(v: Any) -> Any:
    """numpy values as the JSON file would hold them (so memory and file agree)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    raise TypeError(f"plan_doc: {type(v).__name__} is not JSON")
