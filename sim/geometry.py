"""Small pure-Python plane geometry used by the world checks and the simulator.

Points are ``(x, y)`` tuples of floats; polygons are tuples of points in
counter-clockwise order. Nothing here knows about pymunk or numpy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Point = tuple[float, float]
Polygon = tuple[Point, ...]


def wall_polygon(a: Point, b: Point, thickness: float) -> Polygon:
    """The rectangle of a straight wall from ``a`` to ``b``, ``thickness`` wide.

    The rectangle spans exactly from ``a`` to ``b`` along the wall (no end caps), and
    ``thickness / 2`` to each side, so two walls that share an end point meet without
    a gap on their inner corner. Counter-clockwise.

    Raises:
        ValueError: ``a == b`` (a wall of zero length has no direction).
    """
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = math.hypot(dx, dy)
    if length == 0.0:
        raise ValueError("wall of zero length")
    # Unit normal to the left of a->b, scaled to half the thickness.
    nx, ny = -dy / length * thickness / 2, dx / length * thickness / 2
    return (
        (a[0] - nx, a[1] - ny),
        (b[0] - nx, b[1] - ny),
        (b[0] + nx, b[1] + ny),
        (a[0] + nx, a[1] + ny),
    )


def box_polygon(center: Point, size: Point, angle: float = 0.0) -> Polygon:
    """The rectangle of a box: ``size = (width, height)`` around ``center``, turned by
    ``angle`` rad.

    Counter-clockwise.
    """
    c, s = math.cos(angle), math.sin(angle)
    hw, hh = size[0] / 2, size[1] / 2
    out = []
    for lx, ly in ((-hw, -hh), (hw, -hh), (hw, hh), (-hw, hh)):
        out.append((center[0] + c * lx - s * ly, center[1] + s * lx + c * ly))
    return tuple(out)


def point_in_convex(p: Point, poly: Sequence[Point]) -> bool:
    """Whether ``p`` lies strictly inside the convex counter-clockwise polygon ``poly``."""
    n = len(poly)
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        if (bx - ax) * (p[1] - ay) - (by - ay) * (p[0] - ax) <= 0.0:
            return False
    return True


def dist_point_segment(p: Point, a: Point, b: Point) -> float:
    """Euclidean distance from ``p`` to the segment ``a``-``b``."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    l2 = dx * dx + dy * dy
    t = 0.0 if l2 == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2))
    return math.hypot(p[0] - (a[0] + t * dx), p[1] - (a[1] + t * dy))


def dist_point_polygon(p: Point, poly: Sequence[Point]) -> float:
    """Distance from ``p`` to the convex polygon ``poly`` (0 when ``p`` is inside)."""
    if point_in_convex(p, poly):
        return 0.0
    n = len(poly)
    return min(dist_point_segment(p, poly[i], poly[(i + 1) % n]) for i in range(n))


def wrap_angle(a: float) -> float:
    """``a`` (rad) wrapped into (-pi, pi]."""
    w = math.remainder(a, math.tau)
    return math.pi if w == -math.pi else w
