"""The device set ``ros2`` against a real rclpy peer node, in one event loop."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

pytest.importorskip("rclpy", reason="distarch[ros2] is not installed")

from distarch.devices import GripperCommand, Odometry, PanTiltCommand, VelocityCommand
from distarch.errors import DistarchError
from distarch.ros2.devices import ROS2, Ros2Devices
from distarch.ros2.values import VelocityInput


class Peer:
    """The robot's side: publishes odometry and a joystick, hears everything else."""

    def __init__(self, domain: int) -> None:
        import rclpy
        from geometry_msgs.msg import Twist, TwistStamped
        from nav_msgs.msg import Odometry as OdometryMsg
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Float64MultiArray

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("peer", namespace="/tb3", context=self.context,
                                      enable_rosout=False, start_parameter_services=False)
        self.heard: dict[str, list[Any]] = {"cmd_vel": [], "pan": [], "grip": []}
        for topic, cls in (("cmd_vel", TwistStamped), ("pan", Float64MultiArray),
                           ("grip", Float64MultiArray)):
            self.node.create_subscription(cls, topic, self.heard[topic].append, 10)
        self.odom = self.node.create_publisher(OdometryMsg, "odom", 10)
        self.joy = self.node.create_publisher(Twist, "joy_vel", 10)
        self.OdometryMsg, self.Twist = OdometryMsg, Twist
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def publish_odom(self, x: float, frame: str = "odom") -> None:
        msg = self.OdometryMsg()
        msg.header.frame_id = frame
        msg.child_frame_id = "base_footprint"
        msg.pose.pose.position.x = x
        msg.pose.pose.orientation.w = 1.0
        self.odom.publish(msg)

    def close(self) -> None:
        import rclpy

        self.executor.shutdown(timeout_sec=2.0)
        self.thread.join(3.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def peer(ros_env: dict[str, str]) -> Iterator[Peer]:
    p = Peer(int(ros_env["ROS_DOMAIN_ID"]))
    yield p
    p.close()


async def _until(what: str, cond: Callable[[], bool], action: Callable[[], object] = lambda: None,
                 timeout: float = 20.0) -> None:
    """Poll ``cond`` (messages from another node's thread), doing ``action`` each time
    (publishing again: DDS discovery takes a moment, a first message may be lost)."""
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"{what}: not within {timeout} s")
        action()
        await asyncio.sleep(0.05)


PARAMS: dict[str, Any] = {
    "namespace": "/tb3",
    "scan": None,
    "stamped": True,
    "base_frame": "base_footprint",
    "camera": {"topic": "pan"},
    "gripper": {"topic": "grip", "open": 0.02, "closed": -0.01},
    "inputs": {"joy": {"topic": "joy_vel"}},
    "reading_max_age": 0.3,
    "max_speed": 0.5,
}


@pytest.mark.asyncio
async def test_ros2_devices_read_command_and_stop_at_close(
    peer: Peer, ros_env: dict[str, str]
) -> None:
    devices = ROS2(domain_id=int(ros_env["ROS_DOMAIN_ID"]), **PARAMS)
    assert isinstance(devices, Ros2Devices)
    try:
        assert devices.mutexes == ("motor", "camera", "gripper")
        # Odometry in another frame is refused (the numbers would be wrong), and start-up
        # waits for odometry in the right one.
        await _until("a refused message", lambda: devices.refused.get("odom", 0) > 0,
                     lambda: peer.publish_odom(9.0, frame="map"))
        assert "position2d" not in devices.readings()
        await _until("odometry", lambda: "position2d" in devices.readings(),
                     lambda: peer.publish_odom(1.25))
        await devices.wait_ready()
        odom = devices.readings()["position2d"]
        assert isinstance(odom, Odometry) and odom.x == 1.25
        # A silent odometry topic: its reading is left out once older than the max age.
        await _until("a stale reading dropped", lambda: "position2d" not in devices.readings())
        # A joystick's velocity is a reading of its own, with its age.
        joy = peer.Twist()
        joy.angular.z = 0.4
        await _until("the joystick", lambda: "joy" in devices.readings(),
                     lambda: peer.joy.publish(joy))
        reading = devices.readings()["joy"]
        assert isinstance(reading, VelocityInput) and reading.w == 0.4 and reading.age >= 0.0
        # Commands: a TwistStamped in the base frame, clipped; the pan and the gripper.
        await _until("a twist", lambda: bool(peer.heard["cmd_vel"]),
                     lambda: devices.apply("motor", VelocityCommand(2.0, 0.1)))
        first = peer.heard["cmd_vel"][-1]
        assert first.header.frame_id == "base_footprint"
        assert (first.twist.linear.x, first.twist.angular.z) == (0.5, 0.1)
        await _until("the pan", lambda: bool(peer.heard["pan"]),
                     lambda: devices.apply("camera", PanTiltCommand(0.3, 0.0)))
        await _until("the gripper", lambda: bool(peer.heard["grip"]),
                     lambda: devices.apply("gripper", GripperCommand(close=True)))
        assert list(peer.heard["pan"][-1].data) == [0.3]
        assert list(peer.heard["grip"][-1].data) == [-0.01]
        with pytest.raises(TypeError):
            devices.apply("motor", PanTiltCommand(0.0, 0.0))
        # No owner (or the watchdog): idle publishes the zero Twist, the camera holds.
        n, pans = len(peer.heard["cmd_vel"]), len(peer.heard["pan"])
        devices.idle("motor")
        devices.idle("camera")
        await _until("the idle twist", lambda: len(peer.heard["cmd_vel"]) > n)
        idle = peer.heard["cmd_vel"][-1]
        assert (idle.twist.linear.x, idle.twist.angular.z) == (0.0, 0.0)
        assert len(peer.heard["pan"]) == pans
        n = len(peer.heard["cmd_vel"])
    finally:
        devices.close()
    # close() published a zero Twist and waited for it to be acknowledged.
    await _until("the zero twist", lambda: len(peer.heard["cmd_vel"]) > n)
    last = peer.heard["cmd_vel"][-1]
    assert (last.twist.linear.x, last.twist.angular.z) == (0.0, 0.0)
    devices.close()  # idempotent
    devices.idle("motor")  # closed: publishes nothing, raises nothing
    assert len(peer.heard["cmd_vel"]) == n + 1


@pytest.mark.asyncio
async def test_no_odometry_is_a_clear_error_naming_the_topic(ros_env: dict[str, str]) -> None:
    devices = ROS2(domain_id=int(ros_env["ROS_DOMAIN_ID"]), namespace="/tb3",
                   odom={"topic": "nobody_odom"}, scan=None, ready_timeout=0.5)
    try:
        with pytest.raises(DistarchError, match=r"no message on /tb3/nobody_odom within 0.5 s"):
            await devices.wait_ready()
    finally:
        devices.close()


@pytest.mark.asyncio
async def test_odometry_that_comes_but_is_refused_is_said_so_at_start_up(
    peer: Peer, ros_env: dict[str, str]
) -> None:
    # Messages arrive, in another frame: the start-up error said "no message on ...".
    devices = ROS2(domain_id=int(ros_env["ROS_DOMAIN_ID"]), namespace="/tb3", scan=None,
                   base_frame="base_footprint", ready_timeout=2.0)  # fmt: skip
    try:
        waiting = asyncio.ensure_future(devices.wait_ready())
        await _until("a refused odometry", lambda: "odom" in devices.refused,
                     lambda: peer.publish_odom(1.0, frame="rover1/odom"))  # fmt: skip
        with pytest.raises(DistarchError) as e:
            await waiting
        assert "every message on /tb3/odom" in str(e.value)
        assert "odometry in frame 'rover1/odom', expected odom_frame 'odom'" in str(e.value)
        assert "no message on" not in str(e.value)
    finally:
        devices.close()


@pytest.mark.asyncio
async def test_a_silent_topic_and_a_command_nobody_hears_are_said_once(
    peer: Peer,
    ros_env: dict[str, str],
    caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    import distarch.ros2.devices as rd

    monkeypatch.setattr(rd, "UNHEARD_AFTER", 0.0)
    devices = ROS2(domain_id=int(ros_env["ROS_DOMAIN_ID"]), namespace="/tb3", scan=None,
                   base_frame="base_footprint", reading_max_age=0.2,
                   cmd_vel={"topic": "nobody_listens"})  # fmt: skip
    try:
        await _until("odometry", lambda: "position2d" in devices.readings(),
                     lambda: peer.publish_odom(1.0))  # fmt: skip
        with caplog.at_level("WARNING", logger="distarch.ros2"):
            devices.apply("motor", VelocityCommand(0.1, 0.0))
            devices.apply("motor", VelocityCommand(0.1, 0.0))
            # The robot goes silent: past reading_max_age, the reading is left out.
            await _until("a stale odometry", lambda: "position2d" not in devices.readings())
            devices.readings()
        unheard = [r for r in caplog.messages if "nobody subscribes to /tb3/nobody_listens" in r]
        silent = [r for r in caplog.messages if "no message on /tb3/odom for" in r]
        assert len(unheard) == 1 and "TwistStamped" not in unheard[0], caplog.messages
        assert len(silent) == 1 and "the motor stops" in silent[0], caplog.messages
    finally:
        devices.close()
