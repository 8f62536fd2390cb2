"""Short of the traverse requirement at the rim, the rover drives on: the goal site it picks
is at least the shortfall away in a straight line (so any route there makes it up), and of
those the cheapest to reach on its map (not merely the nearest); none when none is
reachable."""

from __future__ import annotations

import numpy as np

from planner.core.frames import GridFrame
from planner.onboard.goal_sites import GoalSites


def _ring(frame: GridFrame, r_m: float, n: int = 72) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([r_m * np.cos(a), r_m * np.sin(a)], axis=1)


def test_the_site_driven_on_to_makes_the_shortfall_up_and_is_the_cheapest():
    frame = GridFrame((121, 121), 1.0)
    sites = GoalSites(frame, (60, 20), _ring(frame, 40.0))
    start = (60, 20)  # on the ring, west (x = -40 m)
    cost = np.ones(frame.shape, np.float32)
    got = sites.nearest_beyond(cost, 1.0, start, 12.0)
    x0, y0 = frame.rc_to_xy(np.array([start]))[0]
    gx, gy = frame.rc_to_xy(np.array([got]))[0]
    assert np.hypot(gx - x0, gy - y0) >= 12.0
    # the nearest such site on open ground: barely beyond the shortfall
    assert np.hypot(gx - x0, gy - y0) < 12.0 + 4.0
    # Ground north of the start made dear: it drives on the other way round the rim.
    north = cost.copy()
    north[:60, :] = 20.0
    got2 = sites.nearest_beyond(north, 1.0, start, 12.0)
    assert frame.rc_to_xy(np.array([got2]))[0][1] < y0
    # Nothing reachable beyond the shortfall: none.
    walled = np.full(frame.shape, np.inf, np.float32)
    walled[55:66, 15:26] = 1.0
    assert sites.nearest_beyond(walled, 1.0, start, 12.0) is None
    # No site that far at all: none.
    assert sites.nearest_beyond(cost, 1.0, start, 200.0) is None
