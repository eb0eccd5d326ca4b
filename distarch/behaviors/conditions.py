"""Goal conditions: small callables ``condition(snap) -> bool`` over one cycle's snapshot.

Each is a class whose keyword arguments a deployment file can give
(``condition: {type: target_visited, x: 5, y: 6, radius: 0.5}``). A condition is
evaluated once per cycle, in the goals phase, while its goal is relevant; a few keep
a little memory across cycles (documented on the class), never globals.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..behavior import Snapshot
from ..devices import (
    BLOBFINDER,
    GRIPPER,
    LASER,
    POSITION2D,
    Blobs,
    GripperState,
    LaserScan,
    Odometry,
)
from ._geometry import bearing_to, find_blob, scan_points, way_clear

__all__ = [
    "DEFAULT_MARGIN",
    "ROBOT_RADIUS",
    "BlobInView",
    "ClearOfObstacles",
    "FacingColor",
    "Holding",
    "TargetVisited",
]

#: The Pioneer-like robot's radius, m (``sim``'s default robot).
ROBOT_RADIUS = 0.225
#: Clearance kept between the robot's edge and an obstacle, m.
DEFAULT_MARGIN = 0.2


class TargetVisited:
    """Met when the robot's centre (odometry) is within ``radius`` m of ``(x, y)``.

    Use it in a goal with ``latch=True``: a target once visited stays visited.
    """

    def __init__(self, x: float, y: float, radius: float = 0.5) -> None:
        self.x = float(x)
        self.y = float(y)
        self.radius = float(radius)

    def __call__(self, snap: Snapshot) -> bool:
        pose = snap.reading(POSITION2D, Odometry)
        return math.hypot(pose.x - self.x, pose.y - self.y) <= self.radius

    def __repr__(self) -> str:
        return f"TargetVisited(x={self.x}, y={self.y}, radius={self.radius})"


class ClearOfObstacles:
    """Met when the robot is clear of obstacles: nothing on the laser within ``min_range``
    m of the way ahead.

    "The way ahead" is a corridor as wide as the robot plus ``margin`` on each side,
    ``min_range`` long (or up to the target if that is nearer):

    * with a target ``(x, y)`` (the parent go-to's), the corridor runs straight toward
      the target: the goal is met when the robot can drive straight at it. While the
      target is outside the laser's field of view (behind the robot) the condition
      cannot see the way and keeps its last value (at first: met unless something is
      within ``margin`` of the robot), so a robot turning in place toward its target
      does not flicker in and out of "clear";
    * without a target, the corridor runs straight ahead.

    Hysteresis: once met, it stays met until the corridor, with half the margin and
    ``shrink`` of the length, is blocked; this keeps a go-to that just left a wall
    from handing the motor back at once.
    """

    def __init__(
        self,
        min_range: float = 1.0,
        x: float | None = None,
        y: float | None = None,
        *,
        robot_radius: float = ROBOT_RADIUS,
        margin: float = DEFAULT_MARGIN,
        shrink: float = 0.8,
    ) -> None:
        if (x is None) != (y is None):
            raise ValueError("ClearOfObstacles: give both x and y of the target, or neither")
        self.min_range = float(min_range)
        self.x = None if x is None else float(x)
        self.y = None if y is None else float(y)
        self.robot_radius = float(robot_radius)
        self.margin = float(margin)
        self.shrink = float(shrink)
        self._clear: bool | None = None

    def __call__(self, snap: Snapshot) -> bool:
        scan = snap.reading(LASER, LaserScan)
        was = self._clear
        half = self.robot_radius + (self.margin / 2 if was else self.margin)
        length = self.min_range * (self.shrink if was else 1.0)
        direction = 0.0
        if self.x is not None and self.y is not None:
            pose = snap.reading(POSITION2D, Odometry)
            dist, direction = bearing_to(pose, self.x, self.y)
            length = min(length, dist)
            fov_lo = scan.angle_min
            fov_hi = scan.angle(len(scan.ranges) - 1)
            if not fov_lo <= direction <= fov_hi:
                if was is None:
                    near = scan_points(scan, within=self.robot_radius + self.margin)
                    was = not near
                self._clear = was
                return was
        clear = way_clear(scan, direction, length, half)
        self._clear = clear
        return clear

    def __repr__(self) -> str:
        return f"ClearOfObstacles(min_range={self.min_range}, x={self.x}, y={self.y})"


class FacingColor:
    """Met when the blobfinder sees the object (``object_id``, or any blob of ``color``)
    within ``tolerance`` rad of straight ahead of the robot.

    The blob's bearing is relative to the robot's heading, so this holds whatever the
    camera's pan, as long as the camera sees the object.
    """

    def __init__(
        self,
        color: str | None = None,
        object_id: str | None = None,
        tolerance: float = math.radians(8.0),
    ) -> None:
        if color is None and object_id is None:
            raise ValueError("FacingColor needs a color or an object_id")
        self.color = color
        self.object_id = object_id
        self.tolerance = float(tolerance)

    def __call__(self, snap: Snapshot) -> bool:
        blobs = snap.reading(BLOBFINDER, Blobs)
        colors = () if self.color is None else (self.color,)
        blob = find_blob(blobs, object_id=self.object_id, colors=colors)
        return blob is not None and abs(blob.bearing) <= self.tolerance

    def __repr__(self) -> str:
        return f"FacingColor(color={self.color!r}, object_id={self.object_id!r})"


class BlobInView:
    """Met while the blobfinder sees a blob of one of ``colors`` within ``max_range`` m.

    The goal of :class:`~distarch.behaviors.SwivelCamera`: sweeping the camera is
    how it brings such a blob into view.
    """

    def __init__(self, colors: Sequence[str] | str, max_range: float = math.inf) -> None:
        self.colors = (colors,) if isinstance(colors, str) else tuple(colors)
        self.max_range = float(max_range)

    def __call__(self, snap: Snapshot) -> bool:
        blobs = snap.reading(BLOBFINDER, Blobs)
        return find_blob(blobs, colors=self.colors, max_range=self.max_range) is not None

    def __repr__(self) -> str:
        return f"BlobInView(colors={list(self.colors)})"


class Holding:
    """Met while the gripper holds ``puck`` (any puck when ``puck`` is ``None``)."""

    def __init__(self, puck: str | None = None) -> None:
        self.puck = puck

    def __call__(self, snap: Snapshot) -> bool:
        state = snap.reading(GRIPPER, GripperState)
        if self.puck is None:
            return state.holding is not None
        return state.holding == self.puck

    def __repr__(self) -> str:
        return f"Holding(puck={self.puck!r})"
