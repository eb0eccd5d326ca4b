"""The ROS 2 example deployment checks on any machine (no ROS needed to check it)."""

from __future__ import annotations

from pathlib import Path

import pytest

from distarch.runtime.deployment import DeploymentError, load_deployment, parse_deployment

REPO = Path(__file__).resolve().parents[2]


def test_the_turtlebot_deployment_checks() -> None:
    # What `distarch check deploy/ros2/turtlebot.yaml` does and prints.
    text = load_deployment(REPO / "deploy" / "ros2" / "turtlebot.yaml").describe()
    assert "host robot: clock; devices ros2; mutexes motor; drives motor" in text
    assert "goal teleop -> teleop (FixedLevelVelocity; mutexes motor)" in text
    assert "goal nav2 -> nav2 (VelocityFromInput; mutexes motor)" in text


def test_the_realtime_keys_of_a_robots_file_reach_the_layout() -> None:
    text = (REPO / "deploy" / "ros2" / "turtlebot.yaml").read_text()
    cycle = parse_deployment(text, "turtlebot.yaml").layout().cycle
    assert (cycle.period, cycle.deadline, cycle.max_missed, cycle.command_max_age) == (
        0.1, 0.5, 3, 0.3)
    bad = text.replace("command_max_age: 0.3", "command_max_age: -1")
    with pytest.raises(DeploymentError, match=r"turtlebot.yaml:\d+: cycle.command_max_age: "):
        parse_deployment(bad, "turtlebot.yaml")
