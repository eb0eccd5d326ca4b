"""The params of the device set ``ros2`` and of ``ros2_velocity``: one clear line per
problem, from ``distarch check`` too. No ROS needed (nothing is built)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from distarch.errors import ConfigError
from distarch.ros2.devices import ROS2
from distarch.runtime.deployment import DeploymentError, parse_deployment

from .helpers import REPO


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"odom": {"topic": "odom topic"}}, "odom.topic: String should match pattern"),
        ({"stamped": "sometimes"}, "stamped: Input should be a valid boolean"),
        ({"cmd_vel": {"topic": "cmd_vel", "qos": {"reliability": "maybe"}}},
         "cmd_vel.qos.reliability: Input should be 'reliable' or 'best_effort'"),
        ({"inputs": {"laser": {"topic": "x"}}}, "inputs may not be named as a device"),
        ({"domain_id": 500}, "domain_id: Input should be less than or equal to 232"),
        ({"max_speed": float("nan")}, "max_speed: Input should be a finite number"),
        ({"frobnicate": 1}, "frobnicate: Extra inputs are not permitted"),
        ({"namespace": "/rover1/"}, "namespace: String should match pattern"),
    ],
)
def test_bad_params_are_one_clear_line(params: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError, match=f"devices ros2: .*{message}"):
        ROS2.check(**params)


@pytest.mark.parametrize(
    "scan",
    [{"topic": "sensors/lidar/scan"}, {"topic": "scan", "qos": {"depth": 20}}],
    ids=["renamed", "depth only"],
)
def test_a_reading_topic_stays_best_effort_unless_the_file_says(scan: dict[str, Any]) -> None:
    # The first thing a user with their own robot does is rename the scan topic; a
    # renamed topic used to be reliable, and heard nothing from a best-effort lidar.
    from distarch.ros2.params import parse_params

    p = parse_params({"scan": scan, "odom": {"topic": "wheel/odometry"}})
    assert p.scan is not None and p.scan.qos.reliability == "best_effort"
    assert p.odom.qos.reliability == "best_effort" and p.odom.qos.depth == 5
    assert p.cmd_vel.qos.reliability == "reliable"
    given = parse_params({"scan": {"topic": "s", "qos": {"reliability": "reliable"}}})
    assert given.scan is not None and given.scan.qos.reliability == "reliable"


def _deployment(robot_params: dict[str, Any], goal_params: dict[str, Any]) -> str:
    return yaml.safe_dump({
        "name": "bad",
        "cycle": {"mode": "realtime", "period": 0.1},
        "hosts": [
            {"name": "robot", "mutexes": ["motor"],
             "devices": {"type": "ros2", "params": robot_params}},
            {"name": "nav", "goals": [
                {"name": "joy", "factory": {"type": "ros2_velocity", "params": goal_params}}]},
        ],
    }, sort_keys=False)


def test_distarch_check_names_the_file_line_and_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(_deployment({"namespace": "tb3 robot"}, {"input": "joy", "level": 0.9}))
    out = subprocess.run([sys.executable, "-m", "distarch.cli", "check", str(path)],
                         capture_output=True, text=True, timeout=60, cwd=REPO)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "Traceback" not in out.stderr
    assert "bad.yaml:9: hosts[0].devices: devices ros2: namespace: String should match" \
        in out.stderr


@pytest.mark.parametrize(
    ("goal", "message"),
    [
        ({"input": "joy", "level": 1.5},
         "ros2_velocity 'joy': level: Input should be less than or equal to 1"),
        ({"input": "joy"},
         "give the activation inputs: distances, counters, denial, or a fixed level"),
        ({"input": "joy", "level": 0.5, "distances": {"distance_m": 1}},
         "give a fixed level or distances/counters/denial, not both"),
        ({"input": "joy", "distances": {"distance_m": -2}},
         "distances.distance_m: Input should be greater than or equal to 0"),
    ],
)
def test_bad_velocity_input_params_name_the_goal(goal: dict[str, Any], message: str) -> None:
    with pytest.raises(DeploymentError, match=re.escape(message)):
        parse_deployment(_deployment({}, goal), "bad.yaml")
