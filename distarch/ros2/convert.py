"""ROS 2 messages to distarch's values and back: pure functions, no ROS imported.

They take message objects by their fields (duck-typed), so the tests drive them with
messages that real rclpy made (``tests/ros2/test_ros2_golden.py``) and the device set
uses them on the event loop's thread.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

from distarch.devices import LaserScan, Odometry, wrap_angle

__all__ = [
    "clip",
    "fill_positions",
    "fill_twist",
    "laser_from_msg",
    "odometry_from_msg",
    "twist_of",
    "yaw_of",
]


def yaw_of(q: Any) -> float:
    """The heading (rad, about z) of quaternion ``q`` (``x, y, z, w``), in (-pi, pi]."""
    siny = 2.0 * (q.w * q.z + q.x * q.y)
    cosy = 1.0 - 2.0 * (q.y * q.y + q.z * q.z)
    return wrap_angle(math.atan2(siny, cosy))


def _finite(x: float, what: str) -> float:
    if not math.isfinite(x):
        raise ValueError(f"{what} is not a finite number: {x!r}")
    return float(x)


def odometry_from_msg(msg: Any) -> Odometry:
    """``nav_msgs/msg/Odometry`` -> :class:`~distarch.devices.Odometry` (planar).

    Raises:
        ValueError: a non-finite number (the codec would refuse it anyway).
    """
    p = msg.pose.pose.position
    tw = msg.twist.twist
    return Odometry(
        x=_finite(p.x, "pose.position.x"),
        y=_finite(p.y, "pose.position.y"),
        yaw=_finite(yaw_of(msg.pose.pose.orientation), "pose.orientation"),
        v=_finite(tw.linear.x, "twist.linear.x"),
        w=_finite(tw.angular.z, "twist.angular.z"),
    )


def laser_from_msg(msg: Any, fov: float = math.pi) -> LaserScan:
    """``sensor_msgs/msg/LaserScan`` -> :class:`~distarch.devices.LaserScan`.

    The rays whose bearing (wrapped into (-pi, pi]) lies within ``fov`` (rad) centred
    straight ahead, in increasing bearing, so a 360 deg scan that starts at 0 becomes
    the paper's 180 deg scan from -pi/2. Ranges follow REP 117 and distarch's
    convention (every range in ``[0, range_max]``, ``range_max`` = no return): ``+inf``,
    NaN, a range beyond ``range_max`` and a range below ``range_min`` (many lidars
    report 0 for no return) read ``range_max``; ``-inf`` (too close to measure) reads
    ``range_min``.

    Raises:
        ValueError: a scan with no ray in the field of view, or non-finite limits.
    """
    rmax = _finite(msg.range_max, "range_max")
    rmin = _finite(msg.range_min, "range_min")
    a0 = _finite(msg.angle_min, "angle_min")
    inc = _finite(msg.angle_increment, "angle_increment")
    ranges: Sequence[float] = msg.ranges
    if rmax <= 0.0 or inc == 0.0:
        raise ValueError(f"a scan needs range_max > 0 and angle_increment != 0 (got {rmax}, {inc})")
    # A ray at the edge of the field of view is in it: the angles are float32 on the
    # wire, so the edge is allowed a hundredth of an increment.
    half = fov / 2.0 + abs(inc) * 0.01
    rays: list[tuple[float, float]] = []
    for i, r in enumerate(ranges):
        a = wrap_angle(a0 + i * inc)
        if abs(a) > half:
            continue
        if r == -math.inf:
            r = rmin
        elif not math.isfinite(r) or r > rmax or r < rmin:
            r = rmax
        rays.append((a, max(0.0, float(r))))
    if not rays:
        raise ValueError(f"no ray of the scan within {math.degrees(fov):.0f} deg ahead")
    rays.sort()
    rays = _one_piece(rays, abs(inc))
    return LaserScan(
        angle_min=rays[0][0],
        angle_increment=abs(inc),
        range_max=rmax,
        ranges=tuple(r for _, r in rays),
    )


def _one_piece(rays: list[tuple[float, float]], inc: float) -> list[tuple[float, float]]:
    """The rays of one unbroken stretch of bearings: a scan that leaves part of the
    field of view out (a 300 deg lidar whose gap lies ahead, or its ``angle_min`` put
    the wrap there) would otherwise be read as evenly spaced from its first ray, every
    obstacle on one side of the gap turned by the gap's width. The stretch that holds
    straight ahead is kept (else the widest); the behaviors then see a narrower view,
    as the lidar does."""
    pieces: list[list[tuple[float, float]]] = [[rays[0]]]
    for prev, ray in itertools.pairwise(rays):
        if ray[0] - prev[0] > 1.5 * inc:
            pieces.append([])
        pieces[-1].append(ray)
    if len(pieces) == 1:
        return rays
    ahead = [p for p in pieces if p[0][0] <= inc / 2 and p[-1][0] >= -inc / 2]
    return ahead[0] if ahead else max(pieces, key=len)


def twist_of(msg: Any, stamped: bool) -> tuple[float, float]:
    """``(linear.x, angular.z)`` of a ``Twist`` (or, ``stamped``, a ``TwistStamped``)."""
    tw = msg.twist if stamped else msg
    return _finite(tw.linear.x, "linear.x"), _finite(tw.angular.z, "angular.z")


def clip(x: float, limit: float) -> float:
    """``x`` within ``[-limit, limit]`` (NaN reads 0: never a command to run away with)."""
    if not math.isfinite(x):
        return 0.0 if math.isnan(x) else math.copysign(limit, x)
    return max(-limit, min(limit, x))


def fill_twist(
    msg: Any,
    v: float,
    w: float,
    *,
    limits: tuple[float, float],
    frame_id: str | None = None,
    stamp: Any = None,
) -> Any:
    """Set a new ``Twist`` (or, with ``frame_id``, ``TwistStamped``) message to drive at
    ``v`` (m/s), turning at ``w`` (rad/s), each clipped to ``limits`` (m/s, rad/s)."""
    tw = msg
    if frame_id is not None:
        msg.header.frame_id = frame_id
        if stamp is not None:
            msg.header.stamp = stamp
        tw = msg.twist
    tw.linear.x = clip(float(v), limits[0])
    tw.angular.z = clip(float(w), limits[1])
    return msg


def fill_positions(msg: Any, values: Sequence[float]) -> Any:
    """Set a new ``Float64MultiArray`` to the joint positions ``values`` (a forward
    command controller's one value per joint, no layout)."""
    msg.data = [float(x) for x in values]
    return msg
