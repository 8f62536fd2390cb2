"""Locate the MJCF assets of ``models/`` in an installed package or a source checkout."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def model_path(name: str) -> Path:
    """Path of ``models/<name>`` (installed as ``sim.models``, or beside ``sim/`` in a checkout)."""
    local = Path(__file__).resolve().parents[1] / "models" / name
    if local.exists():
        return local
    return Path(str(resources.files("sim.models") / name))
