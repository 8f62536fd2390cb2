"""Stop rules of a simulated mission: small pure functions of plain values (positions, tilt,
times, distances, contacts), each returning a ``Verdict`` when it ends the episode, else None
(in the manner of Nav2's regulated pure pursuit heuristics: one concern per function).

The episode (``sim.episode.Mission.should_terminate``) applies them at the control rate in the
order: ``collision``, ``goal_reached``, ``tipped_over``, ``unsafe_tilt``, ``stuck``,
``time_limit``; ``no_route`` after a failed replan and ``boxed_in`` when no motion is clear (each
once no recovery is left), ``interrupted`` when a stop is requested. Whether the run *passes* is a
separate rule on the whole run (``sim.report.mission_passed``).

Units: m, s, rad (degrees only in messages).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.report import Collision

# Two goal points closer than this are the same point (the planned goal itself).
SAME_POINT_M = 1e-6


@dataclass(frozen=True)
class Verdict:
    """How an episode ended: ``name`` (one of ``sim.report.VERDICTS``), a one-line
    ``reason``, ``where_xy_m`` the rover's position (site m) and ``t_s`` the sim time (s).
    ``site_xy_m``: for ``goal_reached``, the goal site reached."""

    name: str
    reason: str
    where_xy_m: tuple[float, float]
    t_s: float
    site_xy_m: np.ndarray | None = None


def collision(contacts: Sequence[Collision], t_s: float) -> Verdict | None:
    """A rover-rock contact: the first of ``contacts`` (this step's) names the rock."""
    if not contacts:
        return None
    c = contacts[0]
    return Verdict("collision",
                   f"rover touched rock {c.rock} (D {c.diameter_m:.2f} m, "
                   f"{'hidden' if c.hidden else 'mapped'}, "
                   f"{'seen' if c.detected_before else 'never seen'}) at "
                   f"({c.x_m:.1f}, {c.y_m:.1f}) m, t = {t_s:.1f} s",
                   (float(c.rover_xy_m[0]), float(c.rover_xy_m[1])), t_s)


def goal_reached(xy_m: tuple[float, float], t_s: float, goal_xy_m: np.ndarray, tol_m: float,
                 planned_goal_xy_m: np.ndarray, sites_xy_m: np.ndarray | None = None,
                 retargets: int = 0, goal_moves: int = 0) -> Verdict | None:
    """Within ``tol_m`` of the current goal, or of any goal site in ``sites_xy_m`` ``(K, 2)``
    (the goal is the rim: every rim goal site counts; None: none near). ``planned_goal_xy_m``
    and the counts of ``retargets`` and ``goal_moves`` only shape the message."""
    x, y = xy_m
    if math.hypot(goal_xy_m[0] - x, goal_xy_m[1] - y) <= tol_m:
        site = goal_xy_m
    elif sites_xy_m is not None and len(sites_xy_m):
        d = np.hypot(sites_xy_m[:, 0] - x, sites_xy_m[:, 1] - y)
        k = int(np.argmin(d))
        if d[k] > tol_m:
            return None
        site = sites_xy_m[k]
    else:
        return None
    off = math.dist(site, planned_goal_xy_m)
    which = ("the planned goal" if off < SAME_POINT_M else
             f"a rim goal site {off:.1f} m from the planned goal")
    reason = f"within {math.hypot(site[0] - x, site[1] - y):.2f} m of {which} at t = {t_s:.1f} s"
    if retargets:
        reason += f" (retargeted {retargets}x: planned goal cut off)"
    elif goal_moves:
        reason += (f" (goal moved {math.dist(goal_xy_m, planned_goal_xy_m):.1f} m off a rock "
                   f"found on it)")
    return Verdict("goal_reached", reason, (x, y), t_s, np.asarray(site, dtype=np.float64))


def tipped_over(tilt_rad: float, limit_rad: float, xy_m: tuple[float, float],
                t_s: float) -> Verdict | None:
    """Body z more than ``limit_rad`` from world z."""
    if not tilt_rad > limit_rad:
        return None
    return Verdict("tipped_over",
                   f"tilt {math.degrees(tilt_rad):.0f} deg at ({xy_m[0]:.1f}, {xy_m[1]:.1f}) m",
                   xy_m, t_s)


def unsafe_tilt(tilt_rad: float, rated_rad: float, margin_rad: float,
                xy_m: tuple[float, float], t_s: float, over_s: float = math.inf,
                dwell_s: float = 0.0) -> Verdict | None:
    """Body tilt more than ``margin_rad`` over the rover's rated slope ``rated_rad`` for longer
    than ``dwell_s`` (``over_s``: how long it has been over): the rover stands on ground it is
    not rated for. A rated slope is a quasi-static limit: a wheel riding over a rock tilts the
    body for a moment without the rover being on such a slope, and a moment's tilt that could
    tip it is ``tipped_over``'s to judge."""
    if not tilt_rad > rated_rad + margin_rad or not over_s >= dwell_s:
        return None
    return Verdict("unsafe_tilt",
                   f"tilt {math.degrees(tilt_rad):.1f} deg, over the rated "
                   f"{math.degrees(rated_rad):g} deg by more than the "
                   f"{math.degrees(margin_rad):g} deg margin, at ({xy_m[0]:.1f}, "
                   f"{xy_m[1]:.1f}) m, t = {t_s:.1f} s", xy_m, t_s)


def stuck(moved_m: float, still_s: float, move_m: float, stuck_s: float,
          xy_m: tuple[float, float], t_s: float) -> Verdict | None:
    """No progress: the rover moved only ``moved_m`` (at most ``move_m``) from where it was
    ``still_s`` ago, and that is more than ``stuck_s``. (The caller moves its anchor, the
    point progress is measured from, whenever ``moved_m`` exceeds ``move_m``.)"""
    if moved_m > move_m or not still_s > stuck_s:
        return None
    return Verdict("stuck",
                   f"moved less than {move_m:g} m in {stuck_s:g} s at ({xy_m[0]:.1f}, "
                   f"{xy_m[1]:.1f}) m", xy_m, t_s)


def time_limit(elapsed_s: float, limit_s: float, time_factor: float,
               xy_m: tuple[float, float], t_s: float) -> Verdict | None:
    """More than ``limit_s`` of sim time since the start (``time_factor`` x the nominal drive,
    for the message)."""
    if not elapsed_s > limit_s:
        return None
    return Verdict("time_limit",
                   f"{limit_s:.0f} s ({time_factor:g}x the nominal drive) elapsed", xy_m, t_s)


def no_route(route_found: bool, n_goal_sites: int, xy_m: tuple[float, float],
             t_s: float) -> Verdict | None:
    """A replan (and the retarget after it) found no route to the goal or any goal site."""
    if route_found:
        return None
    return Verdict("stuck",
                   f"no collision-free route to the goal or any of the {n_goal_sites} rim goal "
                   f"sites in the map from ({xy_m[0]:.1f}, {xy_m[1]:.1f}) m on the rover's map",
                   xy_m, t_s)


def boxed_in(status: str, xy_m: tuple[float, float], t_s: float) -> Verdict:
    """The local planner found no clear motion for the footprint (``status``: what stopped
    it, e.g. ``obstacle``) and no recovery was left."""
    return Verdict("stuck",
                   f"no clear motion for the footprint ({status}) at ({xy_m[0]:.1f}, "
                   f"{xy_m[1]:.1f}) m", xy_m, t_s)


def interrupted(who: str, xy_m: tuple[float, float], t_s: float) -> Verdict:
    """A stop was requested (``who``: Ctrl-C, a task timeout, SIGTERM ...)."""
    return Verdict("interrupted", f"interrupted ({who}) at t = {t_s:.1f} s", xy_m, t_s)
