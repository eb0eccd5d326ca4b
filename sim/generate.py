"""Seeded random worlds and deployments of the paper's three experiment families.

``generate(family, seed, index)`` builds one :class:`Case`: a world (a
:class:`~sim.config.WorldConfig`, the same model a world file is read into) and its
deployment (the user goals, as the goal factories of :data:`distarch.behaviors.GOALS`
and the discovery rules build them), valid by construction. The same
``(family, seed, index)`` always gives the same case, on any machine
(``random.Random`` seeded with a string hashes it with SHA-512).

Families (paper section IV):

* ``A``: two targets, red and blue, a random start and heading, 0-2 straight walls,
  some across the straight way from the start to a target. Three cases in four are
  *clear*: one target's straight-line distance is less than 0.6 of the other's;
* ``B``: as ``A``, the farther target 1.2-2x farther than the other and
  time-critical: its go-to's ``time_to_start`` is 3-8 s (the other's is the default
  60 s);
* ``C``: as ``A`` (clear), plus a solid green cylinder 0.5-1.5 m beside the
  shortest way to the closer target, 30-80 % of the way along it and beyond the
  discovery range from the start (the robot finds it on the way, as the paper's),
  and the discovery rule "green seen within 3 m" that adds the goal of facing it.

Validity rules (:func:`check_case` checks them all; the generator draws again until
they hold):

* everything is inside the arena; walls are 1.5-4 m long and 0.1 m thick;
* every gap is passable: each wall end stands at least ``GAP`` (1.0 m: the robot's
  width 0.45 m plus 0.55 m of margin) from the arena's walls, and walls and the green
  cylinder keep ``GAP`` from each other, so nothing closes a passage and the free
  space is connected;
* nothing inside a wall: the start is at least 0.6 m from every wall and object,
  each target's centre at least 0.8 m, the green cylinder at least 1.0 m from the
  start and the targets;
* every target is reachable: the oracle (:class:`sim.oracle.Oracle`) finds a
  shortest way to it from the start and between the targets;
* family B: the other target's visit circle stays at least 0.5 m off every
  reasonable way to the time-critical one (:meth:`sim.oracle.Oracle.ways`), so that
  the order is the time constraint's choice, not forced by driving over a target.

Run ``python -m sim.generate --family C --seed 1 --index 7 --out DIR`` to write one
case as a world file and a deployment file that ``distarch run`` runs.
"""

from __future__ import annotations

import argparse
import itertools
import math
import random
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sim.config import (
    Arena,
    CameraSettings,
    LaserSettings,
    Physics,
    Robot,
    Sensors,
    SolidObject,
    Target,
    Wall,
    WorldConfig,
    check_world,
)
from sim.geometry import Point, dist_point_segment
from sim.oracle import Oracle, segments_cross

__all__ = [
    "FAMILIES",
    "GAP",
    "Case",
    "GoalSpec",
    "case_goals",
    "check_case",
    "deployment_yaml",
    "generate",
    "main",
    "world_yaml",
]

FAMILIES = ("A", "B", "C")
#: The narrowest passage the generator leaves: the robot's width (0.45 m) + 0.55 m.
GAP = 1.0
#: Targets' visit radius (m), as the deploy/ worlds.
RADIUS = 0.5
#: The discovery rule's range (m), as deploy/goal-discovery.yaml.
DISCOVERY_RANGE = 3.0
#: The default time to start of a go-to (s) (distarch.behaviors.DEFAULT_TIME_TO_START).
DEFAULT_TTS = 60.0
WALL_T = 0.1
START_CLEAR = 0.6
TARGET_CLEAR = 0.8
GREEN_CLEAR = 1.0
GREEN_R = 0.2
#: Family B: the other target's visit circle keeps this far (m) from every reasonable
#: way to the time-critical target (a robot that drives over a target visits it).
EN_ROUTE = 0.5


@dataclass(frozen=True)
class GoalSpec:
    """One user goal of a deployment: a goal factory and its parameters."""

    name: str
    factory: str
    params: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Case:
    """One generated world and its deployment."""

    family: str
    seed: int
    index: int
    world: WorldConfig
    goals: tuple[GoalSpec, ...]
    discovery: tuple[dict[str, Any], ...] = ()
    """Discovery rules as ``{name, type, params}``."""
    critical: str | None = None
    """Family B: the time-critical target's name."""
    time_to_start: float | None = None
    """Family B: its time to start (s)."""
    clear: bool = False
    """Drawn as a clear case (straight-line ratio < 0.6)."""
    blocked: tuple[str, ...] = ()
    """Targets whose straight way from the start a wall stands across."""

    @property
    def name(self) -> str:
        return f"{self.family.lower()}-s{self.seed}-{self.index:04d}"

    @property
    def start(self) -> Point:
        return (self.world.robot.x, self.world.robot.y)

    @property
    def targets(self) -> dict[str, Point]:
        return {t.name: (t.x, t.y) for t in self.world.targets}

    @property
    def green(self) -> Point | None:
        for o in self.world.objects:
            if o.color == "green":
                return (o.x, o.y)
        return None


# --------------------------------------------------------------------------- drawing


def generate(family: str, seed: int, index: int) -> Case:
    """The case ``index`` of ``family`` in the seed set ``seed``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown family {family!r} (families: {', '.join(FAMILIES)})")
    rng = random.Random(f"distarch-worlds:{family}:{seed}:{index}")
    clear = family == "C" or (family == "A" and rng.random() < 0.75)
    for _attempt in range(10_000):
        case = _draw(rng, family, seed, index, clear)
        if case is not None and not check_case(case):
            return case
    raise RuntimeError(f"no valid world for {family} {seed} {index}")  # pragma: no cover


def _draw(rng: random.Random, family: str, seed: int, index: int, clear: bool) -> Case | None:
    w = round(rng.uniform(9.0, 12.0), 2)
    h = round(rng.uniform(7.0, 9.0), 2)
    m = 0.8

    def point(margin: float) -> Point:
        return (round(rng.uniform(margin, w - margin), 3),
                round(rng.uniform(margin, h - margin), 3))

    start = point(m)
    yaw = round(rng.uniform(-180.0, 180.0), 2)
    near, far = point(m), point(m)
    dn, df = math.dist(start, near), math.dist(start, far)
    if dn > df:
        near, far, dn, df = far, near, df, dn
    if dn < 2.0 or math.dist(near, far) < 2.0:
        return None
    ratio = dn / df
    if family == "B" and not 1.2 <= df / dn <= 2.0:
        return None
    if clear and ratio >= 0.6:
        return None
    if family == "A" and not clear and ratio < 0.6:
        return None  # the other quarter: targets at similar distances
    near_name = rng.choice(("red", "blue"))
    far_name = "blue" if near_name == "red" else "red"
    spot = {near_name: near, far_name: far}

    # Walls: some across the straight way to a target, the others anywhere.
    walls: list[tuple[Point, Point]] = []
    n_walls = rng.choices((0, 1, 2), weights=(1, 2, 2))[0]
    for _ in range(n_walls):
        for _try in range(50):
            seg = _wall(rng, w, h, start, near, far)
            if _wall_ok(seg, walls, w, h, start, (near, far)):
                walls.append(seg)
                break

    objects: list[SolidObject] = []
    if family == "C":
        cfg0 = _config(family, seed, index, w, h, start, yaw, spot, walls, [])
        way = Oracle(cfg0).path(start, near)
        if way is None:
            return None
        green = _beside(rng, way.points, way.length)
        if green is None or math.dist(green, start) <= DISCOVERY_RANGE + 0.3:
            return None
        objects.append(SolidObject(name="green", color="green", x=green[0], y=green[1],
                                   radius=GREEN_R))
    cfg = _config(family, seed, index, w, h, start, yaw, spot, walls, objects)
    blocked = tuple(sorted(n for n, p in spot.items()
                           if any(segments_cross(start, p, a, b) for a, b in walls)))
    goals: list[GoalSpec] = []
    tts: float | None = None
    for name in ("blue", "red"):  # the deploy/ files' order
        x, y = spot[name]
        params: dict[str, Any] = {"target": name, "x": x, "y": y}
        if family == "B" and name == far_name:
            tts = round(rng.uniform(3.0, 8.0), 1)
            params["time_to_start"] = tts
        goals.append(GoalSpec(f"visit_{name}", "visit_target", params))
    discovery: tuple[dict[str, Any], ...] = ()
    if family == "C":
        goals.append(GoalSpec("track_green", "camera_tracking", {"colors": "green"}))
        discovery = ({"name": "green_seen", "type": "color_seen",
                      "params": {"color": "green", "max_range": DISCOVERY_RANGE}},)
    else:
        goals.append(GoalSpec("track_targets", "camera_tracking",
                              {"colors": ["blue", "red"], "label": "targets"}))
    return Case(family, seed, index, cfg, tuple(goals), discovery,
                critical=far_name if family == "B" else None, time_to_start=tts,
                clear=clear, blocked=blocked)


def _wall(rng: random.Random, w: float, h: float, start: Point, near: Point,
          far: Point) -> tuple[Point, Point]:
    length = rng.uniform(1.5, 4.0)
    if rng.random() < 0.6:
        # Across the straight way from the start to one of the targets.
        to = near if rng.random() < 0.5 else far
        f = rng.uniform(0.3, 0.7)
        c = (start[0] + f * (to[0] - start[0]), start[1] + f * (to[1] - start[1]))
        way = math.atan2(to[1] - start[1], to[0] - start[0])
        ang = way + math.pi / 2 + rng.uniform(-0.5, 0.5)
        shift = rng.uniform(-0.35, 0.35) * length
        c = (c[0] + shift * math.cos(ang), c[1] + shift * math.sin(ang))
    else:
        c = (rng.uniform(0, w), rng.uniform(0, h))
        ang = rng.uniform(0, math.pi)
    dx, dy = 0.5 * length * math.cos(ang), 0.5 * length * math.sin(ang)
    return ((round(c[0] - dx, 3), round(c[1] - dy, 3)), (round(c[0] + dx, 3), round(c[1] + dy, 3)))


def _seg_dist(a: Point, b: Point, c: Point, d: Point) -> float:
    if segments_cross(a, b, c, d):
        return 0.0
    return min(dist_point_segment(a, c, d), dist_point_segment(b, c, d),
               dist_point_segment(c, a, b), dist_point_segment(d, a, b))


def _wall_ok(seg: tuple[Point, Point], walls: list[tuple[Point, Point]], w: float, h: float,
             start: Point, targets: tuple[Point, ...]) -> bool:
    a, b = seg
    edge = GAP + WALL_T / 2
    for x, y in (a, b):
        if not (edge <= x <= w - edge and edge <= y <= h - edge):
            return False
    if any(_seg_dist(a, b, c, d) < GAP + WALL_T for c, d in walls):
        return False
    if dist_point_segment(start, a, b) < START_CLEAR + WALL_T / 2:
        return False
    return all(dist_point_segment(t, a, b) >= TARGET_CLEAR + WALL_T / 2 for t in targets)


def _beside(rng: random.Random, points: tuple[Point, ...], length: float) -> Point | None:
    """A point 0.5-1.5 m to one side of the way ``points``, 30-80 % along it."""
    at = rng.uniform(0.3, 0.8) * length
    done = 0.0
    for a, b in itertools.pairwise(points):
        seg = math.dist(a, b)
        if done + seg >= at and seg > 0:
            f = (at - done) / seg
            ux, uy = (b[0] - a[0]) / seg, (b[1] - a[1]) / seg
            off = rng.uniform(0.5, 1.5) * rng.choice((-1.0, 1.0))
            p = (a[0] + f * (b[0] - a[0]) - off * uy, a[1] + f * (b[1] - a[1]) + off * ux)
            return (round(p[0], 3), round(p[1], 3))
        done += seg
    return None


def _config(family: str, seed: int, index: int, w: float, h: float, start: Point, yaw: float,
            spot: dict[str, Point], walls: list[tuple[Point, Point]],
            objects: list[SolidObject]) -> WorldConfig:
    return WorldConfig(
        name=f"{family.lower()}-s{seed}-{index:04d}",
        seed=index,
        arena=Arena(width=w, height=h, wall_thickness=0.1),
        walls=tuple(Wall(start=a, end=b, thickness=WALL_T) for a, b in walls),
        targets=tuple(Target(name=n, color=n, x=spot[n][0], y=spot[n][1], radius=RADIUS)
                      for n in ("red", "blue")),
        objects=tuple(objects),
        robot=Robot(x=start[0], y=start[1], yaw_deg=yaw),
        sensors=Sensors(laser=LaserSettings(rays=181, fov_deg=180.0, range_max=8.0),
                        camera=CameraSettings(fov_deg=60.0, blob_range=5.0, pan_limit_deg=90.0,
                                              pan_rate_deg=90.0)),
        physics=Physics(dt=0.05, substeps=5),
    )


# --------------------------------------------------------------------------- checks


def check_case(case: Case) -> list[str]:
    """Every validity rule the case breaks (empty when it is valid)."""
    return list(_problems(case))


def _problems(case: Case) -> Iterator[str]:
    cfg = case.world
    for issue in check_world(cfg):
        yield f"world: {issue.message}"
    w, h = cfg.arena.width, cfg.arena.height
    segs = [(wl.start, wl.end) for wl in cfg.walls]
    edge = GAP + WALL_T / 2
    for i, (a, b) in enumerate(segs):
        if not 1.5 - 1e-6 <= math.dist(a, b) <= 4.0 + 1e-6:
            yield f"walls[{i}]: length {math.dist(a, b):.2f} m outside 1.5-4 m"
        for x, y in (a, b):
            if not (edge - 1e-6 <= x <= w - edge + 1e-6 and edge - 1e-6 <= y <= h - edge + 1e-6):
                yield f"walls[{i}]: end ({x}, {y}) leaves less than {GAP} m to the arena wall"
        for j in range(i):
            if _seg_dist(a, b, *segs[j]) < GAP + WALL_T - 1e-6:
                yield f"walls[{i}] and walls[{j}]: gap under {GAP} m"
    start = case.start
    for i, (a, b) in enumerate(segs):
        if dist_point_segment(start, a, b) < START_CLEAR + WALL_T / 2 - 1e-6:
            yield f"walls[{i}]: too close to the start"
        for name, p in case.targets.items():
            if dist_point_segment(p, a, b) < TARGET_CLEAR + WALL_T / 2 - 1e-6:
                yield f"walls[{i}]: too close to target {name}"
    for o in cfg.objects:
        c = (o.x, o.y)
        if math.dist(c, start) < GREEN_CLEAR:
            yield f"object {o.name}: too close to the start"
        for name, p in case.targets.items():
            if math.dist(c, p) < GREEN_CLEAR:
                yield f"object {o.name}: too close to target {name}"
        for i, (a, b) in enumerate(segs):
            if dist_point_segment(c, a, b) < GAP + o.radius + WALL_T / 2 - 1e-6:
                yield f"object {o.name}: gap under {GAP} m to walls[{i}]"
        if min(o.x, o.y, w - o.x, h - o.y) < GAP + o.radius - 1e-6:
            yield f"object {o.name}: gap under {GAP} m to the arena wall"
    oracle = Oracle(cfg)
    if not oracle.free(start):
        yield "the start is not free"
    pts = case.targets
    for name, p in pts.items():
        if not oracle.free(p):
            yield f"target {name}: its centre is not free"
        elif oracle.path(start, p) is None:
            yield f"target {name}: unreachable from the start"
    names = sorted(pts)
    if len(names) == 2 and oracle.path(pts[names[0]], pts[names[1]]) is None:
        yield "the targets are not reachable from each other"
    if case.family == "B":
        if case.critical is None or case.time_to_start is None:
            yield "family B without a time-critical target"
        else:
            other = next(n for n in pts if n != case.critical)
            q = math.dist(start, pts[case.critical]) / math.dist(start, pts[other])
            if not 1.2 - 1e-9 <= q <= 2.0 + 1e-9:
                yield f"family B: the critical target is {q:.2f}x farther, not 1.2-2x"
        if case.critical is not None:
            crit = pts[case.critical]
            other = next(p for n, p in pts.items() if n != case.critical)
            for way in oracle.ways(start, crit):
                if min(math.dist(q, other) for _, q in way.sample(0.05)) < RADIUS + EN_ROUTE:
                    yield "family B: the other target lies on a way to the time-critical one"
                    break
    if case.family == "C":
        if case.green is None:
            yield "family C without a green object"
        elif math.dist(case.green, start) <= DISCOVERY_RANGE:
            yield "family C: green is within the discovery range at the start"


# --------------------------------------------------------------------------- goals, files


def case_goals(case: Case, visit: dict[str, Any] | None = None,
               center: dict[str, Any] | None = None) -> tuple[list[Any], list[Any]]:
    """The case's goal trees and discovery rules, built by the registries exactly as a
    deployment file's ``factory:`` and ``discovery:`` entries build them.

    ``visit`` adds parameters to every ``visit_target`` factory (e.g. ``{"yaw":
    "bearing"}``), ``center`` to the behavior a ``color_seen`` rule builds: variants of
    the behaviors for comparisons (``python -m sim.evaluate --visit ... --center ...``).
    """
    from distarch.behaviors import DISCOVERY, GOALS

    goals = [GOALS[g.factory](name=g.name, **{**g.params, **(visit or {})})
             if g.factory == "visit_target" else GOALS[g.factory](name=g.name, **g.params)
             for g in case.goals]
    rules = []
    for r in case.discovery:
        params = dict(r["params"])
        if center:
            params["behavior"] = {**params.get("behavior", {}), **center}
        rules.append(DISCOVERY[r["type"]](name=r["name"], **params))
    return goals, rules


def world_yaml(case: Case) -> str:
    """The case's world as a world file."""
    data = case.world.model_dump(mode="json", by_alias=True, exclude_defaults=False)
    head = (f"# Generated by sim.generate: family {case.family}, seed set {case.seed}, "
            f"index {case.index}.\n")
    return head + yaml.safe_dump(data, sort_keys=False)


def deployment_yaml(case: Case, world_file: str) -> str:
    """The case's deployment file (hosts sim, nav, vision as deploy/'s), its world at
    ``world_file`` (relative to the deployment file)."""
    nav = [{"name": g.name, "factory": {"type": g.factory, "params": g.params}}
           for g in case.goals if g.factory == "visit_target"]
    vision: dict[str, Any] = {
        "name": "vision",
        "goals": [{"name": g.name, "factory": {"type": g.factory, "params": g.params}}
                  for g in case.goals if g.factory != "visit_target"],
    }
    if case.discovery:
        vision["discovery"] = [dict(r) for r in case.discovery]
    data = {
        "name": case.name,
        "world": world_file,
        "cycle": {"mode": "lockstep", "step": 0.1, "max_cycles": 1800, "until": "goals_met"},
        "hosts": [
            {"name": "sim", "simulator": True, "mutexes": ["motor", "camera", "gripper"]},
            {"name": "nav", "goals": nav},
            vision,
        ],
    }
    head = (f"# Generated by sim.generate: family {case.family}, seed set {case.seed}, "
            f"index {case.index}.\n")
    return head + yaml.safe_dump(data, sort_keys=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.generate", description=__doc__.split("\n")[0])
    ap.add_argument("--family", choices=FAMILIES, required=True)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--index", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True, help="directory to write the files to")
    args = ap.parse_args(argv)
    case = generate(args.family, args.seed, args.index)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{case.name}-world.yaml").write_text(world_yaml(case), encoding="utf-8")
    dep = args.out / f"{case.name}.yaml"
    dep.write_text(deployment_yaml(case, f"{case.name}-world.yaml"), encoding="utf-8")
    print(dep)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
