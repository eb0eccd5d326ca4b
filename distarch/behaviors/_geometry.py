"""Small planar geometry shared by the behaviors: bearings, laser corridors, object memory.

Pure arithmetic on the readings of :mod:`distarch.devices`; no simulator, no numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from ..devices import Blob, Blobs, LaserScan, Odometry, wrap_angle

__all__ = [
    "End",
    "ObjectMemory",
    "Point",
    "ScanMemory",
    "bearing_to",
    "clamp",
    "corridor_free",
    "find_blob",
    "obstacle_ends",
    "scan_points",
    "to_odometry",
    "way_clear",
    "way_round",
]


@dataclass(frozen=True)
class Point:
    """A point in the odometry frame, m."""

    x: float
    y: float


def clamp(value: float, limit: float) -> float:
    """``value`` clipped to ``[-limit, limit]``."""
    return max(-limit, min(limit, value))


def bearing_to(pose: Odometry, x: float, y: float) -> tuple[float, float]:
    """``(distance, bearing)`` from ``pose`` to ``(x, y)``; the bearing is relative to the
    robot's heading, in (-pi, pi]."""
    dx, dy = x - pose.x, y - pose.y
    return math.hypot(dx, dy), wrap_angle(math.atan2(dy, dx) - pose.yaw)


def scan_points(scan: LaserScan, within: float = math.inf) -> list[tuple[float, float]]:
    """The scan's returns closer than ``within`` as points in the robot's frame
    (x ahead, y left). Rays with no return (``range_max``) are left out."""
    out: list[tuple[float, float]] = []
    for i, r in enumerate(scan.ranges):
        if r >= scan.range_max or r >= within:
            continue
        a = scan.angle(i)
        out.append((r * math.cos(a), r * math.sin(a)))
    return out


def corridor_free(
    points: Sequence[tuple[float, float]], direction: float, half_width: float
) -> float:
    """How far (m) a disc of radius ``half_width`` at the robot's centre can travel
    along ``direction`` (rad, relative to the heading) before it touches one of
    ``points`` (robot frame). ``inf`` when nothing is in the way.

    A point behind the disc's centre (``along <= 0``) never blocks: moving along
    ``direction`` only takes the disc away from it, even when the point lies
    inside the disc already (a robot within its margin of a wall may still drive
    away from the wall; otherwise every direction would look blocked and the robot
    would turn in place for ever)."""
    c, s = math.cos(direction), math.sin(direction)
    r2 = half_width * half_width
    free = math.inf
    for px, py in points:
        along = px * c + py * s
        if along <= 0.0:
            continue
        lat = py * c - px * s
        if abs(lat) >= half_width:
            continue
        d = max(0.0, along - math.sqrt(r2 - lat * lat))
        if d < free:
            free = d
    return free


def way_clear(scan: LaserScan, direction: float, length: float, half: float) -> bool:
    """Whether the laser sees a corridor ``2 * half`` m wide free for ``length`` m
    toward ``direction`` (rad, robot frame)."""
    points = scan_points(scan, within=length + half + 0.01)
    return corridor_free(points, direction, half) >= length


def to_odometry(pose: Odometry, x: float, y: float) -> tuple[float, float]:
    """A point of the robot's frame (x ahead, y left) in the odometry frame."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    return pose.x + c * x - s * y, pose.y + s * x + c * y


class End(NamedTuple):
    """One end of the obstacle across the way (:func:`obstacle_ends`), robot frame."""

    x: float
    y: float
    cost: float
    """Tangent Bug's heuristic length of the way round this end (m)."""
    seen: bool
    """Whether the obstacle was seen to end there, something further behind it (False:
    it runs on out of the field of view or the laser's range, and the point is only
    where the laser stops seeing it)."""


def obstacle_ends(
    scan: LaserScan,
    dist: float,
    bearing: float,
    clearance: float,
    *,
    jump: float = 0.6,
    unseen: float = 3.0,
) -> dict[int, End]:
    """Where the obstacle across the way to a target ends, on each side (Tangent Bug).

    The target is ``dist`` m away at ``bearing`` rad (robot frame). From the ray
    nearest the bearing, the scan is walked to each side (+1: to the left, -1: to the
    right) along the obstacle (neighbouring returns less than ``jump`` m apart) to the
    last return on it; the *end* is that return pushed ``clearance`` m further to that
    side, square to its ray. Returns ``{side: End}`` in the robot's frame, ``cost =
    |robot end| + |end target|`` (the heuristic distance of Tangent Bug), ``unseen`` m
    more for an obstacle that runs out of the field of view or the laser's range
    (``seen`` False); empty when the target is out of the field of view or its ray
    meets nothing before it.
    """
    n = len(scan.ranges)
    lo, inc = scan.angle_min, scan.angle_increment
    if n == 0 or not lo <= bearing <= scan.angle(n - 1):
        return {}
    i0 = min(n - 1, max(0, round((bearing - lo) / inc)))
    if scan.ranges[i0] >= min(dist, scan.range_max):
        return {}
    tx, ty = dist * math.cos(bearing), dist * math.sin(bearing)
    out: dict[int, End] = {}
    for side in (1, -1):
        i = i0
        seen = False
        while 0 <= i + side < n:
            r0, r1 = scan.ranges[i], scan.ranges[i + side]
            if r1 >= scan.range_max or r1 - r0 > jump:
                # Free space or something further behind it: the obstacle ends here,
                # unless it only faded out of the laser's range.
                seen = r0 < scan.range_max - jump
                break
            i += side
        a, r = scan.angle(i), scan.ranges[i]
        ex = r * math.cos(a) - side * clearance * math.sin(a)
        ey = r * math.sin(a) + side * clearance * math.cos(a)
        cost = math.hypot(ex, ey) + math.hypot(tx - ex, ty - ey) + (0.0 if seen else unseen)
        out[side] = End(ex, ey, cost, seen)
    return out


def way_round(ends: Mapping[int, End]) -> int:
    """The side to go round the obstacle by (+1 left, -1 right; ``ends`` not empty).

    An end seen beats one that is not: an obstacle that runs on out of the field of
    view (along the arena's wall, say) has no end to head for there, and heading for
    the edge of the view turns the robot away from its target and back again. Between
    two ends alike, the cheaper way (ties: the left)."""
    left, right = ends[1], ends[-1]
    if left.seen != right.seen:
        return 1 if left.seen else -1
    return 1 if left.cost <= right.cost else -1


def find_blob(
    blobs: Blobs,
    *,
    object_id: str | None = None,
    colors: Sequence[str] = (),
    max_range: float = math.inf,
) -> Blob | None:
    """The nearest blob that matches ``object_id`` (if given) and one of ``colors`` (if
    given) within ``max_range``, or ``None``."""
    for b in blobs.blobs:  # nearest first
        if object_id is not None and b.object_id != object_id:
            continue
        if colors and b.color not in colors:
            continue
        if b.range <= max_range:
            return b
    return None


class ObjectMemory:
    """Where an object was last seen, in the odometry frame.

    The camera does not always see what a behavior works on (it may pan away, the
    object may leave the field of view); remembering the object's position in the
    odometry frame lets the behavior still compute its range and bearing by dead
    reckoning.
    """

    def __init__(self) -> None:
        self.position: Point | None = None
        self.seen_at: float | None = None

    def clear(self) -> None:
        """Forget the object."""
        self.position = None
        self.seen_at = None

    def update(self, pose: Odometry, blob: Blob | None, t: float) -> None:
        """Remember ``blob`` seen from ``pose`` at time ``t`` (no-op for ``None``)."""
        if blob is None:
            return
        a = pose.yaw + blob.bearing
        self.position = Point(pose.x + blob.range * math.cos(a), pose.y + blob.range * math.sin(a))
        self.seen_at = t

    def relative(self, pose: Odometry) -> tuple[float, float] | None:
        """``(distance, bearing)`` of the remembered object from ``pose``, or ``None``."""
        if self.position is None:
            return None
        return bearing_to(pose, self.position.x, self.position.y)


class ScanMemory:
    """The laser returns of the last few seconds near the robot, in the odometry frame.

    A 180-degree laser does not see beside and behind the robot, and a robot turning
    in front of a wall's end soon has the end out of view: a corridor toward the
    edge of the field of view looks free when it is not. Remembering the returns of
    the last ``keep_s`` seconds within ``radius`` m (one per ``cell`` m square, the
    newest) lets a behavior check its way against what it saw a moment ago too.
    """

    def __init__(self, radius: float = 2.0, keep_s: float = 6.0, cell: float = 0.05) -> None:
        self.radius = float(radius)
        self.keep_s = float(keep_s)
        self.cell = float(cell)
        self._points: dict[tuple[int, int], tuple[float, float, float]] = {}
        self._at: float | None = None

    def clear(self) -> None:
        """Forget everything."""
        self._points.clear()
        self._at = None

    def update(self, pose: Odometry, scan: LaserScan, t: float) -> None:
        """Add ``scan`` taken from ``pose`` at time ``t`` (once per ``t``), and drop
        returns that are too old or too far."""
        if self._at == t:
            return
        self._at = t
        for px, py in scan_points(scan, within=self.radius):
            wx, wy = to_odometry(pose, px, py)
            self._points[(math.floor(wx / self.cell), math.floor(wy / self.cell))] = (wx, wy, t)
        r2 = self.radius * self.radius
        old = t - self.keep_s
        for k, (wx, wy, seen) in list(self._points.items()):
            if seen < old or (wx - pose.x) ** 2 + (wy - pose.y) ** 2 > r2:
                del self._points[k]

    def points(self, pose: Odometry, within: float = math.inf) -> list[tuple[float, float]]:
        """The remembered returns closer than ``within`` as points in the robot's frame
        (x ahead, y left), as :func:`scan_points` gives them."""
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        w2 = within * within
        out: list[tuple[float, float]] = []
        for wx, wy, _ in self._points.values():
            dx, dy = wx - pose.x, wy - pose.y
            if dx * dx + dy * dy >= w2:
                continue
            out.append((c * dx + s * dy, -s * dx + c * dy))
        return out
