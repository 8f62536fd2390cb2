"""The goal rule's one boundary the stop-rule tests left open (found by bench/mutation.py): a
goal site counts as the planned goal only when it is closer than ``SAME_POINT_M`` to it."""

from __future__ import annotations

import numpy as np

from sim import stop_rules as sr


def test_a_site_exactly_the_same_point_tolerance_away_is_another_site():
    planned = np.array([0.0, 0.0])
    away = np.array([5.0, 5.0])  # the current goal, out of reach: a rim site is what is reached
    for off_m, same in ((0.0, True), (0.5 * sr.SAME_POINT_M, True), (sr.SAME_POINT_M, False),
                        (1e-3, False)):
        site = np.array([[off_m, 0.0]])
        v = sr.goal_reached((0.0, 0.0), 2.0, away, 0.5, planned, site)
        assert v is not None and v.name == "goal_reached"
        assert ("of the planned goal" in v.reason) is same, (off_m, v.reason)
        assert ("a rim goal site" in v.reason) is not same, (off_m, v.reason)
