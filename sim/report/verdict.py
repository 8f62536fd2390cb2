"""The verdicts and the pass rule: which verdicts a run can end with, when a run passes, and
the reason the report gives."""

from __future__ import annotations

VERDICTS = ("goal_reached", "stuck", "tipped_over", "unsafe_tilt", "collision", "time_limit",
            "interrupted")


def mission_passed(goal_reached: bool, odometer_m: float, requirement_m: float,
                   collisions: int) -> bool:
    """The pass rule: the goal reached, the odometer at least the requirement (the traverse
    the mission asked for), and no rock touched."""
    return bool(goal_reached and odometer_m >= requirement_m and collisions == 0)


def verdict_reason(reason: str, goal_reached: bool, passed: bool, odometer_m: float,
                   requirement_m: float) -> str:
    """The report's reason: the stop rule's, and why a reached goal is still no pass when
    the odometer fell short."""
    if goal_reached and not passed and odometer_m < requirement_m:
        return (f"{reason}; but odometer {odometer_m:.1f} m < requirement "
                f"{requirement_m:.0f} m")
    return reason
