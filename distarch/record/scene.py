"""The scene in Foxglove's own schemas: the world, the robot, its laser, its pose.

Foxglove (and Lichtblick) draw messages of their well-known schemas in the 3D panel
when a channel names one (``foxglove.SceneUpdate``, ``foxglove.LaserScan``,
``foxglove.PoseInFrame``); with ``message_encoding: json`` and ``jsonschema``
schemas, the messages are JSON in the schemas' field names (times as
``{sec, nsec}``, enums as integers; https://docs.foxglove.dev/docs/sdk/schemas).
The models (:mod:`distarch.record.scene_schema`) are the parts of those schemas
distarch fills, so that the record (written without the Foxglove SDK) and the live
view (``distarch view``) carry the very same messages. ``tests/view/test_scene.py``
builds each message again with the SDK's own types (``foxglove.messages``), which
checks the field names and types.

Channels (``SCENE_TOPICS``). The fixed frame is ``world`` (the odometry frame, z up);
the robot has its own frame, ``base_link``, and the camera ``camera`` (``base_link``
turned by the pan):

=================  =======================  ==========================================
``/tf``            ``FrameTransforms``      each cycle: ``world`` -> ``base_link`` (the
                                            pose), ``base_link`` -> ``camera`` (a pan
                                            reading)
``/scene/world``   ``SceneUpdate``          once, first: floor, walls and boxes,
                                            targets (flat discs, named), objects
                                            (cylinders); only with a world file
``/scene/robot``   ``SceneUpdate``          the first cycle, and whenever the motor's
                                            owner changes: the robot in its frame (a
                                            cylinder in the owner's colour, its
                                            heading, the owner's name), the camera's
                                            direction
``/scene/path``    ``SceneUpdate``          each cycle: the path's last segment (its
                                            own entity, ``path/<cycle>``) in the
                                            owner's colour, as the report draws it
``/scene/laser``   ``LaserScan``            each cycle with a laser reading, in
                                            ``base_link`` (ranges to the millimetre)
``/scene/pose``    ``PoseInFrame``          each cycle with a pose: the robot's pose
=================  =======================  ==========================================

A robot without a world file (a ROS 2 robot, say) gets what its readings give: the
robot, its path and pose, a laser if it has one; nothing fails for what is missing.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from .scene_schema import (
    CAMERA_FRAME,
    FRAME,
    ROBOT_FRAME,
    SCENE_TOPICS,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    KeyValuePair,
    LinePrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Time,
    Vector3,
    schema_name,
)

__all__ = [
    "CAMERA_FRAME",
    "FRAME",
    "PALETTE",
    "ROBOT_FRAME",
    "SCENE_TOPICS",
    "SceneBuilder",
    "SceneUpdate",
    "load_world",
    "schema_name",
    "world_update",
]

# Behaviors get colours in order of first appearance: matplotlib's tab10, as the report
# and the PNG figures.
PALETTE = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
    "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
)  # fmt: skip

_NAMED = {
    "red": (0.84, 0.15, 0.16),
    "green": (0.17, 0.63, 0.17),
    "blue": (0.12, 0.47, 0.71),
    "yellow": (0.95, 0.8, 0.1),
    "orange": (1.0, 0.5, 0.05),
    "purple": (0.58, 0.4, 0.74),
    "magenta": (0.89, 0.1, 0.76),
    "cyan": (0.09, 0.75, 0.81),
    "black": (0.1, 0.1, 0.1),
    "white": (0.95, 0.95, 0.95),
    "gray": (0.5, 0.5, 0.5),
    "grey": (0.5, 0.5, 0.5),
    "brown": (0.55, 0.34, 0.29),
    "pink": (0.97, 0.6, 0.75),
}


# -- building blocks --------------------------------------------------------------------


def _time(t: float) -> Time:
    if not math.isfinite(t) or t <= 0:
        return Time()
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _yaw(yaw: float) -> Quaternion:
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def _pose(x: float, y: float, z: float = 0.0, yaw: float = 0.0) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_yaw(yaw))


def _hex(colour: str, a: float = 1.0) -> Color:
    h = colour.lstrip("#")
    return Color(r=int(h[0:2], 16) / 255, g=int(h[2:4], 16) / 255, b=int(h[4:6], 16) / 255, a=a)


def _colour(name: str, a: float = 1.0) -> Color:
    """A world file's colour name (or ``#rrggbb``) as a Foxglove colour."""
    if name.startswith("#") and len(name) == 7:
        try:
            return _hex(name, a)
        except ValueError:
            pass
    r, g, b = _NAMED.get(name.lower(), (0.5, 0.5, 0.5))
    return Color(r=r, g=g, b=b, a=a)


_GREY = Color(r=0.6, g=0.6, b=0.6, a=1.0)
_WALL = Color(r=0.27, g=0.27, b=0.27, a=1.0)
_FLOOR = Color(r=0.96, g=0.96, b=0.96, a=1.0)
_WALL_HEIGHT = 0.3


def _polygon(i: int, label: str, poly: Iterable[tuple[float, float]], stamp: Time) -> SceneEntity:
    """An obstacle: a rectangle as a cube (walls and boxes are), else its outline."""
    pts = [(float(x), float(y)) for x, y in poly]
    ident = f"obstacle/{i}"
    if len(pts) == 4:
        (x0, y0), (x1, y1), (x2, y2) = pts[0], pts[1], pts[2]
        a, b = math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x1, y2 - y1)
        yaw = math.atan2(y1 - y0, x1 - x0)
        cx = sum(p[0] for p in pts) / 4
        cy = sum(p[1] for p in pts) / 4
        cube = CubePrimitive(
            pose=_pose(cx, cy, _WALL_HEIGHT / 2, yaw),
            size=Vector3(x=a, y=b, z=_WALL_HEIGHT),
            color=_WALL,
        )
        meta = [KeyValuePair(key="kind", value=label)]
        return SceneEntity(timestamp=stamp, id=ident, cubes=[cube], metadata=meta)
    ring = [Point3(x=x, y=y, z=_WALL_HEIGHT) for x, y in pts]
    line = LinePrimitive(type=1, thickness=0.03, points=ring, color=_WALL)
    meta = [KeyValuePair(key="kind", value=label)]
    return SceneEntity(timestamp=stamp, id=ident, lines=[line], metadata=meta)


def world_update(cfg: Any) -> SceneUpdate:
    """The world of a simulator world file (:class:`sim.config.WorldConfig`) as entities:
    the floor, every wall and box (arena walls included), targets and objects."""
    stamp = Time()
    w, h = float(cfg.arena.width), float(cfg.arena.height)
    floor = CubePrimitive(
        pose=_pose(w / 2, h / 2, -0.005), size=Vector3(x=w, y=h, z=0.01), color=_FLOOR
    )
    entities = [SceneEntity(timestamp=stamp, id="floor", cubes=[floor])]
    for i, (label, poly) in enumerate(cfg.obstacle_polygons()):
        entities.append(_polygon(i, str(label), poly, stamp))
    for tg in cfg.targets:
        r = float(tg.radius)
        disc = CylinderPrimitive(
            pose=_pose(tg.x, tg.y, 0.005),
            size=Vector3(x=2 * r, y=2 * r, z=0.01),
            color=_colour(tg.color, 0.35),
        )
        label = TextPrimitive(
            pose=_pose(tg.x, tg.y, 0.05), font_size=14, color=_colour(tg.color), text=tg.name
        )
        meta = [KeyValuePair(key="color", value=tg.color)]
        entities.append(
            SceneEntity(
                timestamp=stamp,
                id=f"target/{tg.name}",
                cylinders=[disc],
                texts=[label],
                metadata=meta,
            )
        )
    for ob in cfg.objects:
        r = float(ob.radius)
        body = CylinderPrimitive(
            pose=_pose(ob.x, ob.y, _WALL_HEIGHT / 2),
            size=Vector3(x=2 * r, y=2 * r, z=_WALL_HEIGHT),
            color=_colour(ob.color),
        )
        entities.append(SceneEntity(timestamp=stamp, id=f"object/{ob.name}", cylinders=[body]))
    for pk in getattr(cfg, "pucks", ()):
        r = float(pk.radius)
        body = CylinderPrimitive(
            pose=_pose(pk.x, pk.y, 0.02),
            size=Vector3(x=2 * r, y=2 * r, z=0.04),
            color=_colour(pk.color),
        )
        entities.append(SceneEntity(timestamp=stamp, id=f"puck/{pk.name}", cylinders=[body]))
    return SceneUpdate(entities=entities)


def load_world(path: str | Path | None) -> Any:
    """The world file at ``path`` loaded by the simulator, or ``None`` (no file, no
    simulator installed, or a file that no longer loads: the scene has no world)."""
    if not path or not Path(path).is_file():
        return None
    try:
        from sim.config import load_world_config
    except ImportError:  # pragma: no cover - the simulator ships with distarch
        return None
    try:
        return load_world_config(path)
    except Exception:  # a world file changed or broken since: draw no world
        return None


# -- the cycle's messages, as plain data (built every cycle on the clock: no pydantic) --

JSON = dict[str, Any]


def _t(t: float) -> JSON:
    if not math.isfinite(t) or t <= 0:
        return {"sec": 0, "nsec": 0}
    ns = round(t * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _p(x: float, y: float, z: float, yaw: float) -> JSON:
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
    }


def _c(colour: Color) -> JSON:
    return {"r": colour.r, "g": colour.g, "b": colour.b, "a": colour.a}


def _entity(stamp: JSON, ident: str, frame: str, **primitives: list[JSON]) -> JSON:
    out: JSON = {
        "timestamp": stamp,
        "frame_id": frame,
        "id": ident,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame != FRAME,
        "metadata": [],
    }
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts"):
        out[kind] = primitives.get(kind, [])
    out["models"] = []
    return out


def _arrow(pose: JSON, length: float, diameter: float, head: float, colour: Color) -> JSON:
    return {
        "pose": pose,
        "shaft_length": length,
        "shaft_diameter": diameter,
        "head_length": head,
        "head_diameter": diameter * 2.5,
        "color": _c(colour),
    }


def _update(*entities: JSON) -> JSON:
    return {"deletions": [], "entities": list(entities)}


_BLACK = Color(r=0.1, g=0.1, b=0.1)
_CAMERA = Color(r=0.9, g=0.5, b=0.0)
_IDENTITY = _p(0.0, 0.0, 0.0, 0.0)
_LASER_POSE = _p(0.0, 0.0, 0.15, 0.0)


class SceneBuilder:
    """The scene's messages, cycle by cycle.

    The robot is drawn once in its own frame (``base_link``, and ``camera`` turned by
    the pan) and drawn again only when the motor's owner changes (its colour and
    label); each cycle moves the frames (``/tf``), adds the path's segment, the laser
    scan and the pose. The per-cycle messages are plain JSON data in the shape of the
    models above (``tests/view/test_scene.py`` validates them against the models and
    the SDK's types): they are built on the clock host every cycle, where pydantic
    would cost a millisecond.
    """

    def __init__(self, world: Any = None, *, mutex: str | None = None) -> None:
        self.world = world
        self._mutex = mutex
        self._radius = float(world.robot.radius) if world is not None else 0.225
        self._colours: dict[str, Color] = {}
        self._last: tuple[float, float] | None = None
        self._drawn: tuple[str | None, bool] | None = None  # (owner, camera) drawn

    def opening(self) -> list[tuple[str, BaseModel | JSON]]:
        """What the scene shows before the first cycle: the world, if known."""
        return [] if self.world is None else [("/scene/world", world_update(self.world))]

    def colour(self, behavior: str | None) -> Color:
        """The colour of ``behavior`` (tab10, in order of first appearance); grey: none."""
        if behavior is None:
            return _GREY
        c = self._colours.get(behavior)
        if c is None:
            c = self._colours[behavior] = _hex(PALETTE[len(self._colours) % len(PALETTE)])
        return c

    def cycle(
        self,
        t: float,
        n: int,
        pose: tuple[float, float, float] | None,
        readings: Mapping[str, object],
        owners: Mapping[str, str | None],
        bidders: Iterable[str] = (),
    ) -> list[tuple[str, BaseModel | JSON | bytes]]:
        """The scene's messages of cycle ``n`` (bytes: JSON written here already)."""
        for b in bidders:  # colours in order of first bid, as the report gives them
            if b not in self._colours:
                self.colour(b)
        if pose is None:
            return []
        mutex = self._mutex or ("motor" if "motor" in owners else next(iter(owners), None))
        owner = owners.get(mutex) if mutex is not None else None
        stamp = _t(t)
        x, y, yaw = pose
        pan = _pan(readings)
        frames = [_tf(stamp, FRAME, ROBOT_FRAME, x, y, yaw)]
        if pan is not None:
            frames.append(_tf(stamp, ROBOT_FRAME, CAMERA_FRAME, 0.0, 0.0, pan))
        out: list[tuple[str, BaseModel | JSON | bytes]] = [("/tf", {"transforms": frames})]
        colour = self.colour(owner)
        if self._drawn != (owner, pan is not None):
            self._drawn = (owner, pan is not None)
            out.append(("/scene/robot", self._robot(stamp, colour, owner, pan is not None)))
        if self._last is not None:
            seg = {
                "type": 0,
                "pose": _IDENTITY,
                "thickness": 0.04,
                "scale_invariant": False,
                "points": [
                    {"x": self._last[0], "y": self._last[1], "z": 0.01},
                    {"x": x, "y": y, "z": 0.01},
                ],
                "color": _c(colour),
                "colors": [],
                "indices": [],
            }
            out.append(("/scene/path", _update(_entity(stamp, f"path/{n}", FRAME, lines=[seg]))))
        self._last = (x, y)
        scan = _laser(stamp, readings)
        if scan is not None:
            out.append(("/scene/laser", scan))
        out.append(
            ("/scene/pose", {"timestamp": stamp, "frame_id": FRAME, "pose": _p(x, y, 0.0, yaw)})
        )
        return out

    def _robot(self, stamp: JSON, colour: Color, owner: str | None, camera: bool) -> JSON:
        """The robot in its own frames: body, heading, label (and the camera's arrow)."""
        r = self._radius
        body = {
            "pose": _p(0.0, 0.0, 0.1, 0.0),
            "size": {"x": 2 * r, "y": 2 * r, "z": 0.2},
            "bottom_scale": 1.0,
            "top_scale": 1.0,
            "color": _c(colour),
        }
        heading = _arrow(_p(0.0, 0.0, 0.22, 0.0), r * 1.2, 0.04, 0.12, _BLACK)
        text = {
            "pose": _p(0.0, 0.0, 0.45, 0.0),
            "billboard": True,
            "font_size": 12.0,
            "scale_invariant": True,
            "color": _c(_BLACK),
            "text": owner or "-",
        }
        robot = _entity(
            stamp, "robot", ROBOT_FRAME, cylinders=[body], arrows=[heading], texts=[text]
        )
        entities = [robot]
        if camera:
            arrow = _arrow(_p(0.0, 0.0, 0.3, 0.0), r * 2, 0.02, 0.1, _CAMERA)
            entities.append(_entity(stamp, "camera", CAMERA_FRAME, arrows=[arrow]))
        return _update(*entities)


def _tf(stamp: JSON, parent: str, child: str, x: float, y: float, yaw: float) -> JSON:
    return {
        "timestamp": stamp,
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": {"x": x, "y": y, "z": 0.0},
        "rotation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
    }


def _laser(stamp: JSON, readings: Mapping[str, object]) -> bytes | None:
    """A laser reading as the ``/scene/laser`` message (JSON, written here), if there is
    one; a scan with a range that is not finite is left out.

    Ranges to the millimetre, written by one ``%.3f`` format: the view needs no more,
    and printf writes them about three times faster than ``json.dumps`` writes floats
    (this runs on the clock host every cycle)."""
    for value in readings.values():
        ranges = getattr(value, "ranges", None)
        a0 = getattr(value, "angle_min", None)
        inc = getattr(value, "angle_increment", None)
        if ranges is None or a0 is None or inc is None:
            continue
        try:
            rs = ranges if isinstance(ranges, tuple) else tuple(ranges)
            start, step = float(a0), float(inc)
            if not rs or not math.isfinite(math.fsum(rs) + start + step):
                continue
            text = _range_format(len(rs)) % rs
        except (TypeError, ValueError, OverflowError):
            continue
        end = start + step * (len(rs) - 1)
        head = json.dumps(
            {
                "timestamp": stamp,
                "frame_id": ROBOT_FRAME,
                "pose": _LASER_POSE,
                "start_angle": start,
                "end_angle": end,
            },
            separators=(",", ":"),
        )
        return f'{head[:-1]},"ranges":[{text}],"intensities":[]}}'.encode()
    return None


@functools.lru_cache(maxsize=8)
def _range_format(n: int) -> str:
    return ",".join(["%.3f"] * n)


def _pan(readings: Mapping[str, object]) -> float | None:
    """The camera's pan (rad, from the heading), if a pan/tilt reading is there."""
    for value in readings.values():
        pan = getattr(value, "pan", None)
        if pan is not None and hasattr(value, "tilt"):
            try:
                p = float(pan)
            except (TypeError, ValueError):
                continue
            if math.isfinite(p):
                return p
    return None
