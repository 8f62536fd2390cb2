"""The rock ledger: truth attribution of the arena's rocks over the drive (met, detected,
touched, and what the cameras had of each), for the report only, and the sections built from
it (``report.hidden``, ``report.contacts``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.arena import Rocks
from sim.report.document import DECIMALS, Collision, Detection

# A hidden on-route rock counts as left behind once the rover ended this much closer to the
# goal than the rock is (or reached the goal).
PASSED_BY_M = 2.0

# Why a rock the rover touched was, or was not, on its map (RockLedger.visibility): the first
# that applies. The first three had the rock in the field of view in at least one scan.
VISIBILITY = ("seen", "under_threshold", "occluded", "blind_zone", "outside_fov")
VISIBILITY_NOTES = {
    "seen": "a ray hit it above the obstacle threshold before contact",
    "under_threshold": "rays hit it, but never above the obstacle threshold",
    "occluded": "in the field of view and range in a scan, but no ray reached it (terrain or "
                "another rock in front, or between the rays)",
    "blind_zone": "across the view but only ever nearer than the minimum range or below the "
                  "lowest ray (the near field beside and under the chassis)",
    "outside_fov": "never in the field of view within range (beside or behind the view)",
}


class RockLedger:
    """Truth attribution of the arena's rocks, for the report only (the rover's software sees
    only points): when each rock first came within sensor range (met) and was first hit by a
    ray above the obstacle threshold (detected, a ``Detection``), and the contacts
    (``Collision``). ``hidden``, ``placed``, ``on_route``: per-rock flags."""

    def __init__(self, rocks: Rocks, hidden: np.ndarray, placed: np.ndarray,
                 on_route: np.ndarray, range_m: float, ground_z_m: np.ndarray | None = None,
                 view_class: Any = None) -> None:
        self.rocks = rocks
        self.hidden, self.placed, self.on_route = hidden, placed, on_route
        self.range_m = float(range_m)
        self.first_met = np.full(len(rocks), np.nan)
        self.first_det = np.full(len(rocks), np.nan)
        self.first_hit = np.full(len(rocks), np.nan)  # any ray hit, above the threshold or not
        # Best view class so far (0 in view, 1 blind zone, 2 outside; 3: never within range).
        self.best_view = np.full(len(rocks), 3, dtype=np.int8)
        self._radius = rocks.diameter_m / 2.0
        self._ground = (np.zeros(len(rocks)) if ground_z_m is None
                        else np.asarray(ground_z_m, dtype=np.float64))
        self._view_class = view_class
        self.detections: list[Detection] = []
        self.collisions: list[Collision] = []

    def _rock(self, i: int) -> tuple[float, float, float, float]:
        """Rock ``i``'s centre and size as a ``RockEvent`` holds them: x, y, diameter, height."""
        r = self.rocks
        return (float(r.x_m[i]), float(r.y_m[i]), float(r.diameter_m[i]),
                float(r.height_m[i]))

    def scanned(self, t_s: float, x_m: float, y_m: float, hit_rocks: np.ndarray) -> None:
        """A scan from ``(x, y)`` at ``t_s``; ``hit_rocks``: rock index of each obstacle ray
        that hit a rock geom (-1: not one of the arena's rocks)."""
        r = self.rocks
        d = np.hypot(r.x_m - x_m, r.y_m - y_m) - self._radius
        met = np.isnan(self.first_met) & (d <= self.range_m)
        self.first_met[met] = t_s
        for i in np.unique(hit_rocks):
            if i >= 0 and np.isnan(self.first_det[i]):
                self.first_det[i] = t_s
                self.detections.append(Detection(
                    t_s, int(i), *self._rock(i), float(max(d[i], 0.0)), [x_m, y_m],
                    bool(self.hidden[i]), bool(self.placed[i]), bool(self.on_route[i])))

    def hit(self, t_s: float, rock_ids: np.ndarray) -> None:
        """Rays of a scan at ``t_s`` hit rocks ``rock_ids`` (indices; -1 ignored), at any
        height."""
        ids = np.unique(rock_ids)
        ids = ids[ids >= 0]
        fresh = ids[np.isnan(self.first_hit[ids])]
        self.first_hit[fresh] = t_s

    def viewed(self, cam_xyz_m: np.ndarray, cam_rot: np.ndarray) -> None:
        """A scan by a camera at ``cam_xyz_m`` (rotation ``cam_rot``): where each rock within
        range stood in its view (``view_class``, the sensor's), the best kept per rock. A rock
        is judged by its top and by the point of its flank facing the camera at half its
        height."""
        if self._view_class is None or not len(self.rocks):
            return
        r = self.rocks
        dx, dy = r.x_m - cam_xyz_m[0], r.y_m - cam_xyz_m[1]
        dist = np.hypot(dx, dy)
        # Rocks already in view once need no more looking at.
        near = np.flatnonzero((dist - self._radius <= self.range_m) & (self.best_view > 0))
        if not len(near):
            return
        d = np.maximum(dist[near], 1e-9)
        k = len(near)
        pts = np.empty((2 * k, 3))
        pts[:k, 0], pts[:k, 1] = r.x_m[near], r.y_m[near]
        pts[:k, 2] = self._ground[near] + r.height_m[near]
        pts[k:, 0] = r.x_m[near] - dx[near] / d * self._radius[near]
        pts[k:, 1] = r.y_m[near] - dy[near] / d * self._radius[near]
        pts[k:, 2] = self._ground[near] + 0.5 * r.height_m[near]
        cls = self._view_class(cam_xyz_m, cam_rot, pts)
        self.best_view[near] = np.minimum(self.best_view[near], np.minimum(cls[:k], cls[k:]))

    def visibility(self, i: int) -> str:
        """What the cameras had of rock ``i`` so far (see ``VISIBILITY``)."""
        if np.isfinite(self.first_det[i]):
            return "seen"
        if np.isfinite(self.first_hit[i]):
            return "under_threshold"
        return ("occluded", "blind_zone", "outside_fov", "outside_fov")[int(self.best_view[i])]

    def touched(self, t_s: float, x_m: float, y_m: float,
                rock_ids: list[int]) -> list[Collision]:
        """Record contacts with rocks ``rock_ids`` (indices) now; returns the new records."""
        new = [Collision(t_s, i, *self._rock(i), bool(self.hidden[i]),
                         bool(np.isfinite(self.first_det[i])), [x_m, y_m], self.visibility(i))
               for i in rock_ids]
        self.collisions.extend(new)
        return new

    def visibility_section(self) -> dict[str, Any]:
        """``report.contacts_by_visibility``: the rocks touched by what the cameras had of
        them before contact (``VISIBILITY``), and how many of them were in the field of view
        in at least one scan."""
        by = {k: 0 for k in VISIBILITY}
        for c in self.collisions:
            by[c.visibility or self.visibility(c.rock)] += 1
        # Hidden on-route rocks that came within range but were never detected, and why.
        met = dict.fromkeys(VISIBILITY[1:], 0)
        for i in np.flatnonzero(self.hidden & self.on_route & np.isfinite(self.first_met)
                                & ~np.isfinite(self.first_det)):
            met[self.visibility(int(i))] += 1
        return {"by_visibility": by,
                "in_view_before_contact": by["seen"] + by["under_threshold"] + by["occluded"],
                "never_seen": sum(by.values()) - by["seen"],
                "hidden_met_never_seen": met,
                "definitions": VISIBILITY_NOTES}

    def hidden_section(self, placed_arc_m: np.ndarray, goal_reached: bool,
                       final_dist_to_goal_m: float, goal_xy_m: np.ndarray) -> dict[str, Any]:
        """``report.hidden``: counts of the hidden rocks met, detected and avoided."""
        r = self.rocks
        hidden, placed = self.hidden, self.placed
        touched = np.zeros(len(r), bool)
        for c in self.collisions:
            touched[c.rock] = True
        dist_goal_rock = np.hypot(r.x_m - goal_xy_m[0], r.y_m - goal_xy_m[1])
        passed_by = goal_reached | (final_dist_to_goal_m < dist_goal_rock - PASSED_BY_M)
        target = hidden & self.on_route
        avoided = target & ~touched & passed_by
        met, det = np.isfinite(self.first_met), np.isfinite(self.first_det)
        return {
            "placed": int(placed.sum()),
            "placed_arc_m": np.round(placed_arc_m, DECIMALS).tolist(),
            "hidden_rocks_total": int(hidden.sum()),
            "hidden_on_route": int(target.sum()),
            "met": int((target & met).sum()),
            "detected": int((target & det).sum()),
            "avoided": int(avoided.sum()),
            "placed_detected": int((placed & det).sum()),
            "placed_avoided": int((placed & avoided).sum()),
            "hidden_met_anywhere": int((hidden & met).sum()),
            "hidden_detected_anywhere": int((hidden & det).sum()),
            "definitions": {
                "hidden": "rock geom whose centre cell is free in the planner's rover map "
                          "(too small for orbit, or missed), or placed on the route",
                "on_route": "the planned route passes within the rover's half-width of it",
                "met": "hidden on-route rock came within sensor range",
                "detected": "hidden on-route rock hit by a sensor ray above the threshold",
                "avoided": "hidden on-route rock never touched and left behind",
            },
        }
