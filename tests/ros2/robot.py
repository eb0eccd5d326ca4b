"""A test robot that is a real ROS 2 node: a unicycle in a walled world.

It integrates ``cmd_vel`` (``geometry_msgs/msg/Twist``) in wall-clock time, publishes
``odom`` (``nav_msgs/msg/Odometry``) and a ``scan`` (``sensor_msgs/msg/LaserScan``,
360 rays from 0 rad, as a TurtleBot's lidar) ray-cast against the world's walls, and
keeps every command it receives with its own receive stamp (``time.monotonic()``, the
clock the tests compare with). It runs in the test's process, on its own rclpy
context and executor thread.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import LaserScan

Segment = tuple[tuple[float, float], tuple[float, float]]

# The simulator's two-targets world (deploy/worlds/two-targets.yaml) as segments: the
# arena 10 x 8 m, W1, W2 and the box.
TWO_TARGETS: tuple[Segment, ...] = (
    ((0.0, 0.0), (10.0, 0.0)),
    ((10.0, 0.0), (10.0, 8.0)),
    ((10.0, 8.0), (0.0, 8.0)),
    ((0.0, 8.0), (0.0, 0.0)),
    ((3.0, 2.5), (3.0, 5.8)),
    ((6.0, 4.2), (8.5, 4.2)),
    ((7.8, 6.2), (8.6, 6.2)),
    ((8.6, 6.2), (8.6, 7.0)),
    ((8.6, 7.0), (7.8, 7.0)),
    ((7.8, 7.0), (7.8, 6.2)),
)


@dataclass(frozen=True)
class Received:
    """One ``cmd_vel`` message as the robot got it."""

    t: float  # time.monotonic() at receipt
    v: float
    w: float


@dataclass
class Pose:
    x: float
    y: float
    yaw: float
    v: float = 0.0
    w: float = 0.0
    trail: list[tuple[float, float, float]] = field(default_factory=list)  # (t, x, y)


class UnicycleRobot:
    """The node; :meth:`start` it, :meth:`close` it (or use it as a context manager)."""

    RADIUS = 0.22
    MAX_V = 0.5
    MAX_W = math.radians(100.0)

    def __init__(
        self,
        domain_id: int,
        walls: Sequence[Segment] = TWO_TARGETS,
        start: tuple[float, float, float] = (1.0, 4.0, 0.0),
        *,
        range_max: float = 8.0,
        rays: int = 360,
    ) -> None:
        self.walls = np.array([[a[0], a[1], b[0], b[1]] for a, b in walls], dtype=float)
        self.pose = Pose(*start)
        self.range_max = range_max
        self.angles = np.arange(rays) * (2 * math.pi / rays)
        self.received: list[Received] = []
        self.bumps = 0
        self._lock = threading.Lock()
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("test_robot", context=self.context,
                                      enable_rosout=False, start_parameter_services=False)
        reliable = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Twist, "cmd_vel", self._on_cmd, reliable)
        self.odom_pub = self.node.create_publisher(Odometry, "odom", 10)
        self.scan_pub = self.node.create_publisher(LaserScan, "scan", 10)
        self._last = time.monotonic()
        self._cmd = (0.0, 0.0)
        self.node.create_timer(0.02, self._integrate)
        self.node.create_timer(0.05, self._publish_odom)
        self.node.create_timer(0.1, self._publish_scan)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True, name="test-robot")

    def __enter__(self) -> UnicycleRobot:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _spin(self) -> None:
        with contextlib.suppress(ExternalShutdownException, ShutdownException):
            self.executor.spin()

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)
        self._thread.join(timeout=3.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    # -- what the tests read -----------------------------------------------------------
    def commands(self) -> list[Received]:
        with self._lock:
            return list(self.received)

    def trail(self) -> list[tuple[float, float, float]]:
        with self._lock:
            return list(self.pose.trail)

    # -- the node ----------------------------------------------------------------------
    def _on_cmd(self, msg: Twist) -> None:
        r = Received(time.monotonic(), msg.linear.x, msg.angular.z)
        with self._lock:
            self.received.append(r)
            self._cmd = (max(-self.MAX_V, min(self.MAX_V, r.v)),
                         max(-self.MAX_W, min(self.MAX_W, r.w)))

    def _integrate(self) -> None:
        now = time.monotonic()
        dt, self._last = min(now - self._last, 0.2), now
        with self._lock:
            v, w = self._cmd
            p = self.pose
            yaw = p.yaw + w * dt
            x = p.x + v * math.cos(yaw) * dt
            y = p.y + v * math.sin(yaw) * dt
            if self._clear(x, y):
                p.x, p.y, p.v = x, y, v
            else:
                p.v = 0.0  # against a wall: it turns but does not move
                self.bumps += 1
            p.yaw, p.w = math.remainder(yaw, math.tau), w
            p.trail.append((now, p.x, p.y))

    def _clear(self, x: float, y: float) -> bool:
        a, b = self.walls[:, :2], self.walls[:, 2:]
        ab = b - a
        t = np.clip(((np.array([x, y]) - a) * ab).sum(1) / (ab * ab).sum(1), 0.0, 1.0)
        nearest = a + ab * t[:, None]
        return bool(np.min(np.hypot(nearest[:, 0] - x, nearest[:, 1] - y)) > self.RADIUS)

    def _publish_odom(self) -> None:
        with self._lock:
            p = self.pose
            x, y, yaw, v, w = p.x, p.y, p.yaw, p.v, p.w
        msg = Odometry()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = "odom"
        msg.child_frame_id = "base_link"
        msg.pose.pose.position.x = x
        msg.pose.pose.position.y = y
        msg.pose.pose.orientation.z = math.sin(yaw / 2)
        msg.pose.pose.orientation.w = math.cos(yaw / 2)
        msg.twist.twist.linear.x = v
        msg.twist.twist.angular.z = w
        self.odom_pub.publish(msg)

    def _publish_scan(self) -> None:
        with self._lock:
            x, y, yaw = self.pose.x, self.pose.y, self.pose.yaw
        msg = LaserScan()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = "base_scan"
        msg.angle_min = 0.0
        msg.angle_increment = float(self.angles[1] - self.angles[0])
        msg.angle_max = float(self.angles[-1])
        msg.range_min = 0.05
        msg.range_max = self.range_max
        msg.ranges = self.ray_cast(x, y, yaw).astype(np.float32).tolist()
        self.scan_pub.publish(msg)

    def ray_cast(self, x: float, y: float, yaw: float) -> np.ndarray:
        """Ranges along every ray (``inf``: nothing within range_max, as REP 117 says)."""
        d = np.stack([np.cos(self.angles + yaw), np.sin(self.angles + yaw)], 1)  # rays
        a, b = self.walls[:, :2], self.walls[:, 2:]
        e = b - a
        q = a - np.array([x, y])
        # Solve origin + s*d = a + u*e for every ray and wall: s along the ray, u along it.
        den = d[:, 0:1] * e[None, :, 1] - d[:, 1:2] * e[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (q[None, :, 0] * e[None, :, 1] - q[None, :, 1] * e[None, :, 0]) / den
            u = (q[None, :, 0] * d[:, 1:2] - q[None, :, 1] * d[:, 0:1]) / den
        hit = (np.abs(den) > 1e-12) & (s > 0) & (u >= 0) & (u <= 1)
        s = np.where(hit, s, np.inf).min(1)
        return np.where(s <= self.range_max, s, np.inf)
