"""What a world's geometry alone says a run should do: shortest ways, orders, bounds.

The oracle of :mod:`sim.evaluate`. It knows the world file (walls, boxes, solid
objects, the arena, the targets, the start) and nothing of the controller: no
activation level, no behavior, no run. Its answers:

* :meth:`Oracle.path`: the shortest collision-free way for the robot's centre between
  two points (a visibility graph over the obstacles grown by the robot's radius and
  a clearance), its length and its corners;
* :meth:`Oracle.closer`: of two targets, the one whose shortest way from a point is
  shorter. Visiting it first is also the shorter tour: start -> A -> B and
  start -> B -> A share the leg A-B, so the tours differ by exactly the difference
  of the first legs;
* :meth:`Oracle.tour`: the length of a tour that drives at each target in turn,
  along straight lines (as if there were no walls: the straight-line tour) or along
  the shortest ways; :meth:`Oracle.tour_bound`: the strict straight-line lower bound
  (no robot can visit the targets on a shorter path, even one that only clips each
  visit circle);
* :meth:`Oracle.sees`: whether a point sees another (no wall or box between them).

Pure Python geometry on :mod:`sim.geometry`; no pymunk, no numpy.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

from sim.config import WorldConfig
from sim.geometry import Point, Polygon, box_polygon, point_in_convex

__all__ = ["Oracle", "Path", "segment_hits_convex", "segments_cross"]

_EPS = 1e-9


@dataclass(frozen=True)
class Path:
    """A shortest way: its length (m) and its points, ends included."""

    length: float
    points: tuple[Point, ...]

    def sample(self, spacing: float) -> list[tuple[float, Point]]:
        """Points every ``spacing`` m along the way, with the distance travelled to each."""
        out: list[tuple[float, Point]] = [(0.0, self.points[0])]
        done = 0.0
        for a, b in zip(self.points, self.points[1:], strict=False):
            seg = math.dist(a, b)
            n = max(1, math.ceil(seg / spacing))
            for k in range(1, n + 1):
                f = k / n
                out.append((done + f * seg, (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))))
            done += seg
        return out


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether the segments a-b and c-d intersect (touching counts)."""
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    if ((d1 > _EPS and d2 < -_EPS) or (d1 < -_EPS and d2 > _EPS)) and \
            ((d3 > _EPS and d4 < -_EPS) or (d3 < -_EPS and d4 > _EPS)):
        return True

    def on(p: Point, q: Point, r: Point) -> bool:
        return min(p[0], q[0]) - _EPS <= r[0] <= max(p[0], q[0]) + _EPS and \
            min(p[1], q[1]) - _EPS <= r[1] <= max(p[1], q[1]) + _EPS

    return (abs(d1) <= _EPS and on(c, d, a)) or (abs(d2) <= _EPS and on(c, d, b)) or \
        (abs(d3) <= _EPS and on(a, b, c)) or (abs(d4) <= _EPS and on(a, b, d))


def segment_hits_convex(a: Point, b: Point, poly: Sequence[Point]) -> bool:
    """Whether the segment a-b passes through the *interior* of the convex
    counter-clockwise polygon ``poly`` (running along its edge or touching a corner
    does not count). Liang-Barsky clipping against the edges' half planes."""
    t0, t1 = 0.0, 1.0
    dx, dy = b[0] - a[0], b[1] - a[1]
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        ex, ey = q[0] - p[0], q[1] - p[1]
        # inside: cross(e, x - p) > 0
        num = ex * (a[1] - p[1]) - ey * (a[0] - p[0])
        den = ex * dy - ey * dx
        if abs(den) < 1e-15:
            if num <= 1e-9:
                return False  # parallel and outside (or on) this edge
            continue
        t = -num / den
        if den > 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 >= t1 - 1e-9:
            return False
    # Inside for t in (t0, t1); require a real stretch strictly inside.
    mid = ((t0 + t1) / 2)
    m = (a[0] + mid * dx, a[1] + mid * dy)
    return point_in_grown(m, poly, -1e-7)


def point_in_grown(p: Point, poly: Sequence[Point], grow: float) -> bool:
    """Whether ``p`` is inside ``poly`` grown by ``grow`` m along every edge normal
    (``grow < 0`` shrinks it)."""
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        ex, ey = b[0] - a[0], b[1] - a[1]
        length = math.hypot(ex, ey)
        if (ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / length <= -grow:
            return False
    return True


def _grown_rectangle(poly: Polygon, grow: float) -> Polygon:
    """A rectangle (4 corners, counter-clockwise) grown by ``grow`` on every side."""
    cx = sum(p[0] for p in poly) / 4
    cy = sum(p[1] for p in poly) / 4
    ux, uy = poly[1][0] - poly[0][0], poly[1][1] - poly[0][1]
    w = math.hypot(ux, uy)
    vx, vy = poly[3][0] - poly[0][0], poly[3][1] - poly[0][1]
    h = math.hypot(vx, vy)
    return box_polygon((cx, cy), (w + 2 * grow, h + 2 * grow), math.atan2(uy, ux))


def _grown_disc(c: Point, radius: float, sides: int = 8) -> Polygon:
    """A regular polygon around the disc of ``radius`` (its edges touch the disc)."""
    r = radius / math.cos(math.pi / sides)
    return tuple((c[0] + r * math.cos(math.tau * (k + 0.5) / sides),
                  c[1] + r * math.sin(math.tau * (k + 0.5) / sides)) for k in range(sides))


class Oracle:
    """The geometry of one world, for the robot's centre.

    ``clearance`` (m) is added to the robot's radius when obstacles are grown: the
    shortest ways keep that far from walls, as a robot that must not scrape them does.
    """

    def __init__(self, cfg: WorldConfig, clearance: float = 0.05) -> None:
        self.cfg = cfg
        self.grow = cfg.robot.radius + clearance
        polys = [poly for label, poly in cfg.obstacle_polygons() if label != "arena wall"]
        self.solid: tuple[Polygon, ...] = tuple(polys) + tuple(
            _grown_disc((o.x, o.y), o.radius) for o in cfg.objects)
        """The obstacles themselves (walls, boxes, solid objects), for line of sight."""
        self.grown: tuple[Polygon, ...] = tuple(_grown_rectangle(p, self.grow) for p in polys) \
            + tuple(_grown_disc((o.x, o.y), o.radius + self.grow) for o in cfg.objects)
        """The obstacles grown by the robot's radius and the clearance."""
        lo, hx, hy = self.grow, cfg.arena.width - self.grow, cfg.arena.height - self.grow
        self._box = (lo, lo, hx, hy)
        self._nodes: list[Point] = [
            v for poly in self.grown for v in _pushed_out(poly)
            if lo <= v[0] <= hx and lo <= v[1] <= hy and self.free(v)
        ]
        n = len(self._nodes)
        self._edges: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        for i in range(n):
            for j in range(i + 1, n):
                if self.visible(self._nodes[i], self._nodes[j]):
                    d = math.dist(self._nodes[i], self._nodes[j])
                    self._edges[i].append((j, d))
                    self._edges[j].append((i, d))

    # ------------------------------------------------------------------ queries

    def free(self, p: Point) -> bool:
        """Whether the robot's centre may stand at ``p`` (inside the arena, out of every
        grown obstacle)."""
        lo, ly, hx, hy = self._box
        if not (lo - _EPS <= p[0] <= hx + _EPS and ly - _EPS <= p[1] <= hy + _EPS):
            return False
        return not any(point_in_grown(p, poly, -1e-7) for poly in self.grown)

    def visible(self, a: Point, b: Point) -> bool:
        """Whether the robot's centre can go straight from ``a`` to ``b``."""
        return not any(segment_hits_convex(a, b, poly) for poly in self.grown)

    def sees(self, a: Point, b: Point) -> bool:
        """Whether nothing solid (wall, box, object) stands between ``a`` and ``b``;
        an object at ``b`` itself does not hide ``b``."""
        for poly in self.solid:
            if point_in_convex(b, poly):
                continue
            if segment_hits_convex(a, b, poly):
                return False
        return True

    def path(self, a: Point, b: Point) -> Path | None:
        """The shortest way for the robot's centre from ``a`` to ``b``, or ``None``
        when there is none."""
        if self.visible(a, b):
            return Path(math.dist(a, b), (a, b))
        n = len(self._nodes)
        start, goal = n, n + 1
        pts = [*self._nodes, a, b]
        extra: dict[int, list[tuple[int, float]]] = {start: [], goal: []}
        for end, p in ((start, a), (goal, b)):
            for i, v in enumerate(self._nodes):
                if self.visible(p, v):
                    extra[end].append((i, math.dist(p, v)))
        to_goal = {i: d for i, d in extra[goal]}
        dist = {start: 0.0}
        prev: dict[int, int] = {}
        heap = [(0.0, start)]
        while heap:
            d, u = heapq.heappop(heap)
            if u == goal:
                break
            if d > dist.get(u, math.inf):
                continue
            nbrs = extra[start] if u == start else self._edges[u]
            steps = list(nbrs)
            if u in to_goal:
                steps.append((goal, to_goal[u]))
            for v, w in steps:
                nd = d + w
                if nd < dist.get(v, math.inf) - 1e-12:
                    dist[v] = nd
                    prev[v] = u
                    heapq.heappush(heap, (nd, v))
        if goal not in dist:
            return None
        way = [goal]
        while way[-1] != start:
            way.append(prev[way[-1]])
        return Path(dist[goal], tuple(pts[i] for i in reversed(way)))

    def ways(self, a: Point, b: Point, slack: float = 1.15) -> list[Path]:
        """The shortest way from ``a`` to ``b`` and the ways through one corner of a
        grown obstacle that are at most ``slack`` times as long: the ways a robot
        that does not know the map may reasonably take (round one end of a wall or
        the other). Empty when there is no way."""
        best = self.path(a, b)
        if best is None:
            return []
        out = [best]
        seen = {best.points}
        for v in self._nodes:
            first, second = self.path(a, v), self.path(v, b)
            if first is None or second is None:
                continue
            length = first.length + second.length
            if length > slack * best.length:
                continue
            pts = first.points + second.points[1:]
            if pts not in seen:
                seen.add(pts)
                out.append(Path(length, pts))
        return out

    def distance(self, a: Point, b: Point) -> float:
        """The length of :meth:`path` (``inf`` when there is none)."""
        p = self.path(a, b)
        return math.inf if p is None else p.length

    def closer(self, frm: Point, targets: dict[str, Point]) -> list[str]:
        """The targets' names, by the length of their shortest way from ``frm``."""
        return sorted(targets, key=lambda n: (self.distance(frm, targets[n]), n))

    def tour(self, start: Point, targets: Sequence[Point], radius: float,
             geodesic: bool = True) -> float:
        """The length of the tour that visits ``targets`` in the order given, driving
        at each target's centre in turn until within ``radius`` of it, then on from
        that point: along the shortest collision-free ways (``geodesic``) or in
        straight lines (as if there were no walls). ``inf`` when a target is out of
        reach."""
        here, total = start, 0.0
        for t in targets:
            if geodesic:
                way = self.path(here, t)
                if way is None:
                    return math.inf
                length, last = way.length, way.points[-2]
            else:
                length, last = math.dist(here, t), here
            total += max(0.0, length - radius)
            d = math.dist(last, t)
            here = t if d <= radius or d == 0.0 else \
                (t[0] + radius * (last[0] - t[0]) / d, t[1] + radius * (last[1] - t[1]) / d)
        return total

    @staticmethod
    def tour_bound(start: Point, targets: Sequence[Point], radius: float,
                   in_order: bool = False) -> float:
        """The straight-line lower bound of a tour from ``start`` that visits every one
        of ``targets`` (centre within ``radius``), in the best order (or in the order
        given, with ``in_order``): each leg is at least the straight distance between
        the centres less the radii it may cut."""
        best = math.inf
        pts = list(targets)
        orders = [tuple(range(len(pts)))] if in_order else _permutations(len(pts))
        for order in orders:
            here, total, cut = start, 0.0, radius
            for i in order:
                total += max(0.0, math.dist(here, pts[i]) - cut)
                here, cut = pts[i], 2 * radius
            best = min(best, total)
        return best


def _pushed_out(poly: Polygon) -> list[Point]:
    """The corners of a grown obstacle, pushed a hair outward so that ways through
    them are not taken as cutting the obstacle."""
    cx = sum(p[0] for p in poly) / len(poly)
    cy = sum(p[1] for p in poly) / len(poly)
    out = []
    for x, y in poly:
        dx, dy = x - cx, y - cy
        d = math.hypot(dx, dy)
        out.append((x + 1e-6 * dx / d, y + 1e-6 * dy / d))
    return out


def _permutations(n: int) -> list[tuple[int, ...]]:
    if n <= 1:
        return [tuple(range(n))]
    out = []
    for p in _permutations(n - 1):
        for k in range(n):
            out.append((*p[:k], n - 1, *p[k:]))
    return out
