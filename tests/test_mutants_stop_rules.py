"""The goal rule's one boundary the stop-rule tests left open (found by bench/mutation.py): a
goal site counts as the planned goal only when it is closer than ``SAME_POINT_M`` to it."""

from __future__ import annotations

import numpy as np

from sim import stop_rules as sr


def _named(off_m: float) -> str:
    """The reason given on reaching a rim site ``off_m`` from the planned goal."""
    planned = np.array([0.0, 0.0])
    away = np.array([5.0, 5.0])  # the current goal, out of reach: a rim site is what is reached
    v = sr.goal_reached((0.0, 0.0), 2.0, away, 0.5, planned, np.array([[off_m, 0.0]]))
    assert v is not None and v.name == "goal_reached"
    return v.reason


def test_a_site_exactly_the_same_point_tolerance_away_is_another_site():
    for off_m, same in ((0.0, True), (0.5 * sr.SAME_POINT_M, True), (sr.SAME_POINT_M, False),
                        (1e-3, False)):
        reason = _named(off_m)
        assert ("of the planned goal" in reason) is same, (off_m, reason)
        assert ("a rim goal site" in reason) is not same, (off_m, reason)


def test_the_same_point_tolerance_is_one_micrometre():
    # Written in metres, not through SAME_POINT_M: a tolerance grown to 2 um would call a site
    # 1.5 um off the planned goal itself (the test above follows the constant wherever it goes).
    assert "of the planned goal" in _named(0.9e-6)
    assert "a rim goal site" in _named(1.5e-6)
