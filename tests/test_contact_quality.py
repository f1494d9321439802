"""Contacts that do not stomp: standing robots barely sink in, and convex MPC lands its feet softly."""

import pytest
from locobench.eval.runner import run_episode


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_a_standing_robot_penetrates_at_most_2_mm(robot):
    record = run_episode(robot, "stand", "flat:vx=0,duration=3")
    assert record["success"]
    assert record["penetration_max_mm"] <= 2.0
    assert record["slip_speed_median"] < 1e-3  # the feet stay where they are


def test_convex_mpc_trot_touches_down_below_half_a_metre_per_second():
    """A planned-stance foot still in the air keeps reaching down instead of being pushed: its
    landing is the swing's own (it was 2.9 m/s median when the stance force hit airborne feet)."""
    record = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=6")
    assert record["success"]
    assert record["touchdown_speed_median"] <= 0.5
    assert record["penetration_max_mm"] <= 10.0
