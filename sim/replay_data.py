"""Moved to ``sim.replay.data``, ``sim.replay.views`` and ``sim.replay.recording_id``; this
module re-exports ``plan_recording_id`` for ``sim.cli`` (``plan`` and ``simulate`` import it
from here) until those imports name ``sim.replay``."""

from sim.replay.recording_id import plan_recording_id

__all__ = ["plan_recording_id"]
