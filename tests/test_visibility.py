"""Every rock touched is explained by what the cameras had of it before contact: seen (a ray
above the threshold), under the threshold (rays, never above it), occluded (in view and
range, no ray reached it), in the blind zone (only ever near the rover out of view), or
outside the field of view; the report counts them, and the hidden rocks met but never seen."""

from __future__ import annotations

import math

import numpy as np

from sim.arena import Rocks
from sim.report import VISIBILITY, RockLedger
from sim.sensors import HazardSensorConfig

CFG = HazardSensorConfig()


def _camera(yaw: float, x: float = 0.0, y: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A front hazcam at 0.52 m looking ``yaw`` (rad) and 45 deg down."""
    c, s, p = math.cos(yaw), math.sin(yaw), math.radians(45.0)
    bore = np.array([c * math.cos(p), s * math.cos(p), -math.sin(p)])
    left = np.array([-s, c, 0.0])
    return np.array([x, y, 0.52]), np.stack([bore, left, np.cross(bore, left)], axis=1)


def _ledger(rocks: Rocks) -> RockLedger:
    n = len(rocks)
    return RockLedger(rocks, np.ones(n, bool), np.zeros(n, bool), np.ones(n, bool),
                      CFG.range_m, np.zeros(n), CFG.view_class)


def test_each_way_a_rock_can_be_missed_is_told_apart():
    # 0: ahead, hit above the threshold. 1: ahead, hit only low. 2: ahead, in view, never
    # hit. 3: beside the chassis, within the near field. 4: 20 m away, never within range.
    rocks = Rocks([3.0, 2.0, 4.0, 0.0, 20.0], [0.0, 1.0, -1.0, 1.0, 0.0], [0.6] * 5,
                  [0.3] * 5)
    led = _ledger(rocks)
    led.viewed(*_camera(0.0))
    led.scanned(1.0, 0.0, 0.0, np.array([0, -1]))
    led.hit(1.0, np.array([0, 1, 1, -1]))
    assert [led.visibility(i) for i in range(5)] == list(VISIBILITY)
    out = led.touched(2.0, 0.0, 0.0, [0, 1, 2, 3, 4])
    assert [c.visibility for c in out] == list(VISIBILITY)
    assert out[0].detected_before and not any(c.detected_before for c in out[1:])
    sec = led.visibility_section()
    assert sec["by_visibility"] == dict.fromkeys(VISIBILITY, 1)
    assert sec["in_view_before_contact"] == 3 and sec["never_seen"] == 4
    assert set(sec["definitions"]) == set(VISIBILITY)


def test_the_best_view_over_scans_counts():
    """A rock behind the rover at first, then ahead once it has turned: in view (so
    occluded, not outside, when no ray hit it); a view only ever from behind stays
    outside."""
    rocks = Rocks([-3.0, 0.0], [0.0, -30.0], [0.6, 0.6], [0.3, 0.3])
    led = _ledger(rocks)
    led.viewed(*_camera(0.0))
    assert led.visibility(0) == "outside_fov"
    led.viewed(*_camera(math.pi))
    assert led.visibility(0) == "occluded" and led.visibility(1) == "outside_fov"
    # Seen later does not undo having been in view.
    led.viewed(*_camera(0.0))
    assert led.visibility(0) == "occluded"


def test_hidden_rocks_met_but_never_seen_are_explained():
    rocks = Rocks([3.0, 2.5, 0.0], [0.0, -1.0, 1.0], [0.6] * 3, [0.3] * 3)
    led = _ledger(rocks)
    led.scanned(1.0, 0.0, 0.0, np.array([0]))  # met all three (within range), saw rock 0
    led.viewed(*_camera(0.0))
    led.hit(1.0, np.array([1]))
    sec = led.visibility_section()
    assert sec["hidden_met_never_seen"] == {"under_threshold": 1, "occluded": 0,
                                            "blind_zone": 1, "outside_fov": 0}
    assert sec["by_visibility"] == dict.fromkeys(VISIBILITY, 0)
