"""The ROS 2 example deployment checks on any machine (no ROS needed to check it)."""

from __future__ import annotations

from pathlib import Path

from distarch.runtime.deployment import load_deployment

REPO = Path(__file__).resolve().parents[2]


def test_the_turtlebot_deployment_checks() -> None:
    # What `distarch check deploy/ros2/turtlebot.yaml` does and prints.
    text = load_deployment(REPO / "deploy" / "ros2" / "turtlebot.yaml").describe()
    assert "host robot: clock; devices ros2; mutexes motor; drives motor" in text
    assert "goal teleop -> teleop (FixedLevelVelocity; mutexes motor)" in text
    assert "goal nav2 -> nav2 (VelocityFromInput; mutexes motor)" in text
