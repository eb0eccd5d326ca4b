"""The layers hold: the runtime, the codec and the deployment loader import no robot.

A robot is a plugin (a device set found through :mod:`distarch.plugins`); nothing of the
runtime may import one by name. Checked in a fresh interpreter (this test run has
imported every robot long ago), one step after another: what the runtime imports, what
loading a file adds, what distarch[ros2]'s modules add.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

# Every module of the runtime and the commands that run it.
RUNTIME = [
    "distarch",
    "distarch.plugins",
    "distarch.runtime.codec",
    "distarch.runtime.messages",
    "distarch.runtime.deployment",
    "distarch.runtime.host",
    "distarch.runtime.zenoh_transport",
    "distarch.runtime.memory",
    "distarch.hosts.process",
    "distarch.hosts.launcher",
    "distarch.record.writer",
    "distarch.cli",
]

# The robots this repository ships, and ROS.
ROBOTS = ("sim", "distarch.examples", "distarch.ros2", "rclpy", "rosidl_runtime_py",
          "rosidl_generator_py", "geometry_msgs", "nav_msgs", "sensor_msgs", "std_msgs")

SCRIPT = f"""
import json, sys
def robots():
    return sorted(m for m in sys.modules
                  if any(m == r or m.startswith(r + '.') for r in {ROBOTS!r}))
steps = {{}}
{chr(10).join(f"import {m}" for m in RUNTIME)}
steps["runtime"] = robots()
from distarch.runtime.deployment import load_deployment
load_deployment("deploy/corridor.yaml")
steps["corridor file"] = robots()
import distarch.ros2, distarch.ros2.devices, distarch.ros2.behaviors, distarch.ros2.params
load_deployment("deploy/ros2/turtlebot.yaml")
steps["ros2 file"] = robots()
print(json.dumps(steps))
"""


def test_runtime_codec_and_loader_import_no_robot() -> None:
    out = subprocess.run(
        [sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=60,
        check=True, cwd=REPO,
    )
    steps = json.loads(out.stdout.strip().splitlines()[-1])
    assert steps["runtime"] == []
    # A file that names the corridor's device set loads its module (its wire types
    # registered), and no other robot.
    assert steps["corridor file"] == ["distarch.examples", "distarch.examples.corridor"]
    # distarch[ros2]'s modules, and a file naming them, import nothing of ROS: rclpy
    # comes only when the device set is built.
    ours = ("distarch.examples", "distarch.ros2")
    ros = [m for m in steps["ros2 file"] if not m.startswith(ours)]
    assert ros == []
    assert "distarch.ros2._node" not in steps["ros2 file"]


def test_the_simulator_imports_nothing_of_the_runtime() -> None:
    # The in-process runner of a file (distarch.inprocess) sits above both.
    script = (
        "import json, sys\n"
        "import sim, sim.loop, sim.world, sim.deviceset, sim.plugin, sim.config\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('distarch.runtime'))))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60,
        check=True, cwd=REPO,
    )
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []
