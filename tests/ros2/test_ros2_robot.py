"""distarch drives a real ROS 2 node: experiment A's goals, the safe state, teleop.

The robot is :class:`tests.ros2.robot.UnicycleRobot`, an rclpy node in this process;
distarch's hosts are processes of their own (``distarch run`` / ``distarch host``)
on loopback with Fast DDS, the device host in realtime mode.
"""

from __future__ import annotations

import math
import os
import re
import signal
import time
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="distarch[ros2] is not installed")

from tests.faults.fault_helpers import figure

from .helpers import (
    MAX_AGE,
    robot_host,
    start,
    stop,
    visit_goals,
    wait_for,
    write_deployment,
)
from .robot import UnicycleRobot


def _visited(trail: list[tuple[float, float, float]], x: float, y: float) -> float | None:
    """When the robot's centre first came within 0.5 m of (x, y) (its own trail)."""
    return next((t for t, px, py in trail if math.hypot(px - x, py - y) < 0.5), None)


@pytest.mark.timeout(170)  # the run's own limit (1000 cycles: 100 s) plus start-up
def test_experiment_a_on_a_ros_robot_visits_blue_then_red(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    # In the simulator (lockstep) the run takes 25 s of simulated time; here it takes
    # about as long in wall-clock time, 4x under its cycle limit.
    dep = write_deployment(
        tmp_path / "a.yaml", "ros2-a",
        [robot_host(), {"name": "nav", "goals": visit_goals()}], max_cycles=1000,
    )
    log = tmp_path / "run.log"
    with UnicycleRobot(int(ros_env["ROS_DOMAIN_ID"])) as robot:
        proc = start(["run", str(dep), "--no-record"], ros_env, log)
        try:
            code = proc.wait(timeout=150)
        finally:
            stop(proc)
        out = log.read_text(errors="replace")
        trail = robot.trail()
        commands = robot.commands()
    assert code == 0, out[-3000:]
    met = re.findall(r"goal (visit_\w+) met at cycle (\d+)", out)
    assert [g for g, _ in met] == ["visit_blue", "visit_red"], out[-3000:]
    # The robot's own trail says the same: blue first, then red.
    t_blue, t_red = _visited(trail, 5.0, 6.0), _visited(trail, 8.5, 2.0)
    assert t_blue is not None and t_red is not None and t_blue < t_red
    assert any(c.v > 0.1 for c in commands)
    # The run ended: the last word the robot heard is a zero Twist.
    assert (commands[-1].v, commands[-1].w) == (0.0, 0.0)


def _host_pair(tmp_path: Path, name: str, nav_goals: list[dict[str, object]],
               **robot_params: object) -> Path:
    """A robot host listening on a free loopback port and a behavior host connecting to
    it: each run by ``distarch host``, so one can be killed and the other go on."""
    from distarch.runtime.ports import free_tcp_port

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    robot = robot_host(**robot_params)
    robot["zenoh"] = {"listen": [endpoint]}
    nav = {"name": "nav", "goals": nav_goals, "zenoh": {"connect": [endpoint]}}
    return write_deployment(tmp_path / f"{name}.yaml", name, [robot, nav], until="never")


def test_a_killed_behavior_host_stops_the_ros_robot_within_the_watchdog_time(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    far = [{"name": "visit_red",
            "factory": {"type": "visit_target", "params": {"target": "red", "x": 8.5, "y": 2.0}}}]
    dep = _host_pair(tmp_path, "ros2-kill", far)
    logs = (tmp_path / "robot.log", tmp_path / "nav.log")
    with UnicycleRobot(int(ros_env["ROS_DOMAIN_ID"])) as robot:
        robot_proc = start(["host", str(dep), "--host", "robot"], ros_env, logs[0])
        nav_proc = start(["host", str(dep), "--host", "nav"], ros_env, logs[1])
        procs = (robot_proc, nav_proc)
        try:
            # The go-to drives: ten moving commands in a row.
            wait_for("the robot driven", lambda: sum(
                1 for c in robot.commands()[-10:] if c.v > 0.05) == 10, 60, procs, logs)
            os.killpg(nav_proc.pid, signal.SIGKILL)
            t_kill = time.monotonic()
            nav_proc.wait(10)
            wait_for("a zero Twist", lambda: any(
                c.t > t_kill and (c.v, c.w) == (0.0, 0.0) for c in robot.commands()),
                10, (robot_proc,), logs)
            zero_at = next(c.t for c in robot.commands()
                           if c.t > t_kill and (c.v, c.w) == (0.0, 0.0))
            # Then it stays stopped: the next ten commands are zero too.
            n = len(robot.commands())
            wait_for("more commands", lambda: len(robot.commands()) >= n + 10, 10,
                     (robot_proc,), logs)
            after = [c for c in robot.commands() if c.t >= zero_at]
            # The robot host ends by SIGTERM: its last word is a zero Twist too.
            n = len(robot.commands())
            assert stop(robot_proc) == 130
            last = robot.commands()[-1]
        finally:
            for p in procs:
                stop(p)
    delay = zero_at - t_kill
    figure("behavior host SIGKILL (ROS 2 robot)", "kill to a zero Twist received", delay, "s",
           "test_ros2_robot::test_a_killed_behavior_host_stops_the_ros_robot")
    # Bound: the watchdog's max age (the last command applied came before the kill),
    # plus one watchdog check (max age / 4), plus 0.5 s for a loaded 2-core machine
    # (cycles and DDS deliveries of 100-300 ms were seen under the other suites' load).
    assert delay < MAX_AGE * 1.25 + 0.5
    assert all((c.v, c.w) == (0.0, 0.0) for c in after)
    assert (last.v, last.w) == (0.0, 0.0)


def test_teleop_and_go_to_compete_for_the_motor_on_the_status_topic(
    ros_env: dict[str, str], tmp_path: Path
) -> None:
    import json

    from geometry_msgs.msg import Twist
    from std_msgs.msg import String

    goals: list[dict[str, object]] = [
        {"name": "visit_red",
         "factory": {"type": "visit_target",
                     "params": {"target": "red", "x": 8.5, "y": 2.0, "with_wander": False}}},
        # The person's joystick: a state distance of 1 m, so it wins over a go-to that
        # is further than 1 m from its target (the shared maxima) while it speaks.
        {"name": "teleop",
         "factory": {"type": "ros2_velocity",
                     "params": {"input": "joy", "timeout": 0.4, "distances": {"distance_m": 1.0}}}},
    ]
    dep = _host_pair(tmp_path, "ros2-teleop", goals,
                     inputs={"joy": {"topic": "cmd_vel_joy"}})
    logs = (tmp_path / "robot.log", tmp_path / "nav.log")
    with UnicycleRobot(int(ros_env["ROS_DOMAIN_ID"])) as robot:
        status: list[dict[str, object]] = []
        pub = robot.node.create_publisher(Twist, "cmd_vel_joy", 10)
        robot.node.create_subscription(
            String, "distarch/status", lambda m: status.append(json.loads(m.data)), 50)
        procs = (start(["host", str(dep), "--host", "robot"], ros_env, logs[0]),
                 start(["host", str(dep), "--host", "nav"], ros_env, logs[1]))

        def owner() -> object:
            return status[-1]["owners"].get("motor") if status else None  # type: ignore[union-attr]

        def joystick() -> None:
            t = Twist()
            t.angular.z = 0.7  # turning on the spot: not what the go-to would command
            pub.publish(t)

        try:
            wait_for("the go-to owning the motor", lambda: owner() == "go_to_red", 60,
                     procs, logs)
            # The person speaks: the joystick wins, and its command is what the robot gets.
            wait_for("the joystick owning the motor", lambda: joystick() or owner() == "teleop",
                     20, procs, logs)
            joy_status = status[-1]
            n = len(robot.commands())
            wait_for("the joystick's commands", lambda: joystick() or any(
                c.w == 0.7 and c.v == 0.0 for c in robot.commands()[n:]), 10, procs, logs)
            # The person lets go: after the timeout the go-to has the motor again.
            wait_for("the go-to back", lambda: owner() == "go_to_red", 10, procs, logs)
        finally:
            for p in procs:
                stop(p)
    motor = joy_status["mutexes"]["motor"]  # type: ignore[index]
    assert motor["winner"] == "teleop" and motor["runner_up"] == "go_to_red"
    assert motor["margin"] > 0 and motor["level"] - motor["margin"] == pytest.approx(
        motor["levels"]["go_to_red"])
    # The switches the inputs asked for, in order: go-to, joystick, go-to (cycles with
    # no owner, a cycle missed under load, left out).
    owners = [o for s in status if (o := s["owners"].get("motor"))]  # type: ignore[union-attr]
    runs = [o for i, o in enumerate(owners) if i == 0 or owners[i - 1] != o]
    assert runs[-3:] == ["go_to_red", "teleop", "go_to_red"]
