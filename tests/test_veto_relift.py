"""The footprint vetoes are lifted once per place: lifted again where they were last lifted,
they reopen the ways they shut and the rover shuttles between them (a held-out run did for
1,900 s within 3 m until its time ran out)."""

from __future__ import annotations

import pytest

from planner.core.errors import InputError
from planner.onboard.recovery import RecoveryConfig, may_lift_vetoes


def test_the_first_lift_is_allowed_anywhere():
    assert may_lift_vetoes(None, (12.0, -3.0), 5.0)


def test_a_second_lift_needs_the_rover_to_have_moved_on():
    last = (-282.95, -183.34)
    # The run's cycle: lifted at the same spot within 0.2 m every 30 s.
    assert not may_lift_vetoes(last, (-282.87, -183.39), 5.0)
    assert not may_lift_vetoes(last, (last[0] + 4.99, last[1]), 5.0)
    assert may_lift_vetoes(last, (last[0] + 3.0, last[1] + 4.0), 5.0)  # exactly 5 m
    assert may_lift_vetoes(last, (last[0], last[1] + 40.0), 5.0)


def test_zero_relift_distance_lifts_every_time_and_negative_is_refused():
    assert may_lift_vetoes((1.0, 1.0), (1.0, 1.0), 0.0)
    assert RecoveryConfig().relift_m == 5.0
    with pytest.raises(InputError, match="recovery"):
        RecoveryConfig(relift_m=-1.0)
