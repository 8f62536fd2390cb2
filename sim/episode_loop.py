"""The episode loop (after dm_control's composer): ``run_episode`` drives an ``EpisodeTask``
(``sim.episode.Mission``) through its hooks: ``initialize_episode``; then, until a verdict,
``should_terminate`` (the stop rules on the state just observed), ``before_step`` (sensing,
planning and the command), ``physics_steps_per_control`` physics steps, ``after_step``
(observe). Then the ``report`` hook builds the result, also after Ctrl-C or a
``StopRequested`` (verdict ``interrupted``)."""

from __future__ import annotations

import math
import time
from typing import Protocol, TypeVar

from sim import stop_rules
from sim.interrupts import StopRequested
from sim.stop_rules import Verdict
from sim.world import World

R = TypeVar("R", covariant=True)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class EpisodeTask(Protocol[R]):
    """What ``run_episode`` drives. ``world``: the world stepped now (a task may swap it in
    ``after_step``); ``physics_steps_per_control``: physics steps between control steps."""

    world: World
    physics_steps_per_control: int

    def initialize_episode(self) -> None:
        """Reset the episode's records; anything before the first control step."""

    def should_terminate(self) -> Verdict | None:
        """The stop rules on the state last observed."""

    def before_step(self) -> Verdict | None:
        """Sense, plan and command the actuators; a verdict ends the episode before the
        physics steps (e.g. no route left)."""

    def after_step(self) -> None:
        """Observe the state the physics steps produced."""

    def report(self, verdict: Verdict, wall_s: float) -> R:
        """Build the result of the episode (also after an interruption)."""


def run_episode(task: EpisodeTask[R]) -> R:
    """Run ``task`` to a verdict and return its report (see the module doc). Ctrl-C and
    ``StopRequested`` end the episode with the verdict ``interrupted``; the report is still
    built."""
    t0 = time.perf_counter()
    try:
        task.initialize_episode()
        n = task.physics_steps_per_control
        while True:
            verdict = task.should_terminate()
            if verdict is not None:
                break
            verdict = task.before_step()
            if verdict is not None:
                break
            task.world.step(n)
            task.after_step()
    except (KeyboardInterrupt, StopRequested) as exc:
        who = exc.reason if isinstance(exc, StopRequested) else "Ctrl-C"
        p = task.world.rover.pose
        verdict = stop_rules.interrupted(who, (p.x, p.y), task.world.time_s)
    return task.report(verdict, time.perf_counter() - t0)
