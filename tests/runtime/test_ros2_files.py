"""The ROS 2 example deployment checks on any machine (no ROS needed to check it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_the_turtlebot_deployment_checks() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "distarch.cli", "check", "deploy/ros2/turtlebot.yaml"],
        capture_output=True, text=True, timeout=60, cwd=REPO,
    )
    assert out.returncode == 0, out.stderr
    assert "host robot: clock; devices ros2; mutexes motor; drives motor" in out.stdout
    assert "goal teleop -> teleop (FixedLevelVelocity; mutexes motor)" in out.stdout
    assert "goal nav2 -> nav2 (VelocityFromInput; mutexes motor)" in out.stdout
