"""Foxglove's well-known schemas, the parts distarch fills, as pydantic models.

With ``message_encoding: json`` and a ``jsonschema`` schema named as Foxglove names it
(``foxglove.SceneUpdate``, ``foxglove.LaserScan``, ...), Foxglove and Lichtblick draw a
channel in their 3D panel; the messages are JSON in the schemas' field names (times
as ``{sec, nsec}``, enums as integers; https://docs.foxglove.dev/docs/sdk/schemas). The
JSON Schemas of the scene's channels (:data:`SCENE_TOPICS`) are generated from these
models; :mod:`distarch.record.scene` builds the messages.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict

__all__ = [
    "CAMERA_FRAME",
    "FRAME",
    "ROBOT_FRAME",
    "SCENE_TOPICS",
    "Color",
    "FrameTransforms",
    "LaserScan",
    "PoseInFrame",
    "SceneUpdate",
    "schema_name",
]

FRAME = "world"
"""The fixed frame: the world's (odometry) coordinates, z up."""
ROBOT_FRAME = "base_link"
"""The robot's frame (``/tf`` places it in ``world`` each cycle)."""
CAMERA_FRAME = "camera"
"""The camera's frame: ``base_link`` turned by the pan."""


class _F(BaseModel):
    """A part of a Foxglove schema (JSON form)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


def _named(title: str) -> ConfigDict:
    return ConfigDict(extra="forbid", frozen=True, title=title)


class Time(_F):
    """``time`` / ``duration``: seconds and nanoseconds."""

    sec: int = 0
    nsec: int = 0


class Vector3(_F):
    model_config = _named("foxglove.Vector3")
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


class Point3(_F):
    model_config = _named("foxglove.Point3")
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


class Quaternion(_F):
    model_config = _named("foxglove.Quaternion")
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    w: float = 1.0


class Pose(_F):
    model_config = _named("foxglove.Pose")
    position: Vector3 = Vector3()
    orientation: Quaternion = Quaternion()


class Color(_F):
    model_config = _named("foxglove.Color")
    r: float
    g: float
    b: float
    a: float = 1.0


class CubePrimitive(_F):
    model_config = _named("foxglove.CubePrimitive")
    pose: Pose
    size: Vector3
    color: Color


class CylinderPrimitive(_F):
    model_config = _named("foxglove.CylinderPrimitive")
    pose: Pose
    size: Vector3
    bottom_scale: float = 1.0
    top_scale: float = 1.0
    color: Color


class ArrowPrimitive(_F):
    model_config = _named("foxglove.ArrowPrimitive")
    pose: Pose
    shaft_length: float
    shaft_diameter: float
    head_length: float
    head_diameter: float
    color: Color


class LinePrimitive(_F):
    model_config = _named("foxglove.LinePrimitive")
    type: int = 0
    """0 line strip, 1 line loop, 2 line list."""
    pose: Pose = Pose()
    thickness: float
    scale_invariant: bool = False
    points: list[Point3]
    color: Color
    colors: list[Color] = []
    indices: list[int] = []


class TextPrimitive(_F):
    model_config = _named("foxglove.TextPrimitive")
    pose: Pose
    billboard: bool = True
    font_size: float
    scale_invariant: bool = True
    color: Color
    text: str


class KeyValuePair(_F):
    model_config = _named("foxglove.KeyValuePair")
    key: str
    value: str


class SceneEntity(_F):
    model_config = _named("foxglove.SceneEntity")
    timestamp: Time
    frame_id: str = FRAME
    id: str
    lifetime: Time = Time()
    """Zero: the entity stays until replaced (same id) or deleted."""
    frame_locked: bool = False
    metadata: list[KeyValuePair] = []
    arrows: list[ArrowPrimitive] = []
    cubes: list[CubePrimitive] = []
    spheres: list[Any] = []
    cylinders: list[CylinderPrimitive] = []
    lines: list[LinePrimitive] = []
    triangles: list[Any] = []
    texts: list[TextPrimitive] = []
    models: list[Any] = []


class SceneEntityDeletion(_F):
    model_config = _named("foxglove.SceneEntityDeletion")
    timestamp: Time
    type: int = 0
    """0: the entity ``id``; 1: every entity of the channel."""
    id: str = ""


class SceneUpdate(_F):
    """``foxglove.SceneUpdate``: entities to add or replace, and deletions."""

    model_config = _named("foxglove.SceneUpdate")
    deletions: list[SceneEntityDeletion] = []
    entities: list[SceneEntity] = []


class LaserScan(_F):
    """``foxglove.LaserScan``: a planar scan from ``pose`` in ``frame_id``."""

    model_config = _named("foxglove.LaserScan")
    timestamp: Time
    frame_id: str = FRAME
    pose: Pose
    start_angle: float
    end_angle: float
    ranges: list[float]
    intensities: list[float] = []


class PoseInFrame(_F):
    """``foxglove.PoseInFrame``: the robot's pose."""

    model_config = _named("foxglove.PoseInFrame")
    timestamp: Time
    frame_id: str = FRAME
    pose: Pose


class FrameTransform(_F):
    """``foxglove.FrameTransform``: where ``child_frame_id`` is in ``parent_frame_id``."""

    model_config = _named("foxglove.FrameTransform")
    timestamp: Time
    parent_frame_id: str
    child_frame_id: str
    translation: Vector3
    rotation: Quaternion


class FrameTransforms(_F):
    """``foxglove.FrameTransforms``: the cycle's frames (robot, camera)."""

    model_config = _named("foxglove.FrameTransforms")
    transforms: list[FrameTransform]


#: Topic -> the model of its messages (the record's scene channels).
SCENE_TOPICS: dict[str, type[BaseModel]] = {
    "/tf": FrameTransforms,
    "/scene/world": SceneUpdate,
    "/scene/robot": SceneUpdate,
    "/scene/path": SceneUpdate,
    "/scene/laser": LaserScan,
    "/scene/pose": PoseInFrame,
}


def schema_name(model: type[BaseModel]) -> str:
    """A channel's schema name: the Foxglove name for the scene's models, else the
    model's class name (the record's own channels)."""
    title = model.model_config.get("title")
    return title if isinstance(title, str) else model.__name__
