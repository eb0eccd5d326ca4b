"""The checks of a world that its types cannot express.

A :class:`~sim.config.WorldConfig` that pydantic accepted may still be no world: a
wall of zero length, a target inside a wall, a robot that starts inside a box, two
objects of one name, a laser scan too costly to run; or a deployment may advance it
by a cycle step that is no whole number of physics steps. :func:`check_world` and
:func:`check_cycle_step` list such problems, each with its key path; the loader of
:mod:`sim.config` adds their lines. Kept apart so that module reads as the file's
schema and its loader; every name here is re-exported there.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import TYPE_CHECKING

from distarch.yamlfile import ConfigIssue
from sim.geometry import Point, dist_point_polygon, point_in_convex

if TYPE_CHECKING:
    from sim.config import WorldConfig

__all__ = [
    "MAX_LASER_TESTS",
    "MAX_STEPS_PER_CYCLE",
    "check_cycle_step",
    "check_world",
    "laser_tests",
]

MAX_LASER_TESTS = 1_000_000
"""Rays x (polygon edges + discs) of one laser scan: the vectorised scan's arrays have
this many elements (8 MB each), whatever the world."""
MAX_STEPS_PER_CYCLE = 100
"""Physics steps a deployment's cycle may take (cycle step / ``physics.dt``)."""


def check_world(cfg: WorldConfig) -> list[ConfigIssue]:
    """The layout problems of ``cfg`` that its types cannot express (empty if none).

    * a wall of zero length;
    * a wall, box, target, object, puck or the robot outside the arena;
    * a target or object whose centre is inside a wall or box;
    * a puck or the robot's start that overlaps a wall, box, object (or, for the robot,
      a puck);
    * two targets, objects or pucks with the same name (names are blob object ids);
    * a laser scan of more than :data:`MAX_LASER_TESTS` ray tests.
    """
    return list(_issues(cfg))


def _issues(cfg: WorldConfig) -> Iterator[ConfigIssue]:
    w, h = cfg.arena.width, cfg.arena.height
    tests = laser_tests(cfg)
    if tests > MAX_LASER_TESTS:
        yield ConfigIssue(
            ("sensors", "laser", "rays"),
            f"{cfg.sensors.laser.rays} rays over this world's {tests // cfg.sensors.laser.rays}"
            f" wall edges and discs make {tests} ray tests per scan, more than"
            f" {MAX_LASER_TESTS}: fewer rays, walls or boxes",
        )

    def inside(p: Point, margin: float = 0.0) -> bool:
        eps = 1e-9  # things exactly on the boundary (a wall along it) are inside
        return margin - eps <= p[0] <= w - margin + eps and margin - eps <= p[1] <= h - margin + eps

    for i, wall in enumerate(cfg.walls):
        if math.dist(wall.start, wall.end) == 0.0:
            yield ConfigIssue(
                ("walls", i), f"wall of zero length (from == to == {list(wall.start)})"
            )
        for key, p in (("from", wall.start), ("to", wall.end)):
            if not inside(p):
                yield ConfigIssue(
                    ("walls", i, key),
                    f"wall end {list(p)} is outside the arena [0, {w:g}] x [0, {h:g}]",
                )
    for i, box in enumerate(cfg.boxes):
        if not all(inside(p) for p in box.polygon()):
            yield ConfigIssue(
                ("boxes", i), f"box is (partly) outside the arena [0, {w:g}] x [0, {h:g}]"
            )

    interior = [(label, poly) for label, poly in cfg.obstacle_polygons() if label != "arena wall"]

    for i, t in enumerate(cfg.targets):
        c = (t.x, t.y)
        if not inside(c):
            yield ConfigIssue(
                ("targets", i), f"target {t.name!r} at {list(c)} is outside the arena"
            )
        for label, poly in interior:
            if point_in_convex(c, poly):
                yield ConfigIssue(("targets", i), f"target {t.name!r} is inside {label}")
        for j, o in enumerate(cfg.objects):
            if math.dist(c, (o.x, o.y)) < o.radius:
                yield ConfigIssue(("targets", i), f"target {t.name!r} is inside objects[{j}]")

    for i, o in enumerate(cfg.objects):
        c = (o.x, o.y)
        if not inside(c, o.radius):
            yield ConfigIssue(("objects", i), f"object {o.name!r} is (partly) outside the arena")
        for label, poly in interior:
            if point_in_convex(c, poly):
                yield ConfigIssue(("objects", i), f"object {o.name!r} is inside {label}")

    for i, pk in enumerate(cfg.pucks):
        c = (pk.x, pk.y)
        if not inside(c, pk.radius):
            yield ConfigIssue(("pucks", i), f"puck {pk.name!r} is (partly) outside the arena")
        for label, poly in interior:
            if dist_point_polygon(c, poly) < pk.radius:
                yield ConfigIssue(("pucks", i), f"puck {pk.name!r} overlaps {label}")
        for j, o in enumerate(cfg.objects):
            if math.dist(c, (o.x, o.y)) < o.radius + pk.radius:
                yield ConfigIssue(("pucks", i), f"puck {pk.name!r} overlaps objects[{j}]")

    r = cfg.robot
    c, rr = (r.x, r.y), r.radius
    if not inside(c, rr):
        yield ConfigIssue(
            ("robot",), f"the robot (radius {rr:g}) starts (partly) outside the arena"
        )
    for label, poly in interior:
        if dist_point_polygon(c, poly) < rr:
            yield ConfigIssue(("robot",), f"the robot (radius {rr:g}) starts inside {label}")
    for j, o in enumerate(cfg.objects):
        if math.dist(c, (o.x, o.y)) < o.radius + rr:
            yield ConfigIssue(("robot",), f"the robot starts inside objects[{j}] ({o.name!r})")
    for j, pk in enumerate(cfg.pucks):
        if math.dist(c, (pk.x, pk.y)) < pk.radius + rr:
            yield ConfigIssue(("robot",), f"the robot starts on top of pucks[{j}] ({pk.name!r})")

    seen: dict[str, str] = {}
    names = [("targets", i, t.name) for i, t in enumerate(cfg.targets)]
    names += [("objects", i, o.name) for i, o in enumerate(cfg.objects)]
    names += [("pucks", i, pk.name) for i, pk in enumerate(cfg.pucks)]
    for section, i, name in names:
        if name in seen:
            yield ConfigIssue(
                (section, i, "name"), f"name {name!r} is already used by {seen[name]}"
            )
        else:
            seen[name] = f"{section}[{i}]"


def laser_tests(cfg: WorldConfig) -> int:
    """Ray tests of one laser scan: rays x (edges of walls, boxes and arena + discs)."""
    edges = 4 * (len(cfg.walls) + len(cfg.boxes) + 4) + len(cfg.objects)
    return cfg.sensors.laser.rays * edges


def check_cycle_step(cfg: WorldConfig, step: float) -> list[ConfigIssue]:
    """Problems of advancing ``cfg`` by ``step`` seconds a cycle (empty if none)."""
    dt = cfg.physics.dt
    n = round(step / dt)
    if n < 1 or abs(n * dt - step) > 1e-9 * max(1.0, step):
        return [
            ConfigIssue(
                ("physics", "dt"),
                f"a cycle advances the world by {step:g} s (the deployment's cycle.step;"
                f" cycle.period in realtime mode), not a whole multiple of the physics"
                f" step {dt:g} s",
            )
        ]
    if n > MAX_STEPS_PER_CYCLE:
        return [
            ConfigIssue(
                ("physics", "dt"),
                f"a cycle advances the world by {step:g} s (cycle.step; cycle.period in"
                f" realtime mode), which is {n} physics steps of {dt:g} s, more than"
                f" {MAX_STEPS_PER_CYCLE}: a larger dt or a shorter cycle",
            )
        ]
    return []
