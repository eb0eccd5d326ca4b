"""The layers hold: the runtime, the codec and the deployment loader import no robot.

A robot is a plugin (a device set found through :mod:`distarch.plugins`); nothing of the
runtime may import one by name. Checked in a fresh interpreter, since this test run has
imported every robot long ago.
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
ROBOTS = ("sim", "distarch.examples", "distarch.ros2", "rclpy", "rosidl_runtime_py")


def _imported_after(code: str) -> list[str]:
    script = (
        "import json, sys\n"
        f"{code}\n"
        f"robots = {ROBOTS!r}\n"
        "print(json.dumps(sorted(m for m in sys.modules"
        " if any(m == r or m.startswith(r + '.') for r in robots))))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=60, check=True,
        cwd=REPO
    )
    found: list[str] = json.loads(out.stdout.strip().splitlines()[-1])
    return found


def test_runtime_codec_and_loader_import_no_robot() -> None:
    imports = "\n".join(f"import {m}" for m in RUNTIME)
    assert _imported_after(imports) == []


def test_loading_a_file_imports_only_the_robot_it_names() -> None:
    # The corridor's deployment names the corridor's device set: its module is loaded
    # (its wire types registered), and no other robot is.
    code = (
        "from distarch.runtime.deployment import load_deployment\n"
        "load_deployment('deploy/corridor.yaml')\n"
    )
    found = _imported_after(code)
    assert "distarch.examples.corridor" in found
    assert not [m for m in found if m.startswith(("sim", "distarch.ros2", "rclpy"))]


def test_the_ros2_device_set_imports_no_ros_until_built() -> None:
    # distarch[ros2]'s modules are loaded by a file that names them (to check its
    # params, for one); rclpy is imported only when the device set is built.
    code = "import distarch.ros2, distarch.ros2.devices, distarch.ros2.behaviors"
    found = _imported_after(code)
    assert not [m for m in found if m.startswith(("rclpy", "rosidl", "sim"))]
