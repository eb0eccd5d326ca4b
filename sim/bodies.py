"""The world's bodies in pymunk: walls and solid objects, the robot and its drive, pucks.

A :class:`~sim.world.World` is built from its config by these functions, in this
order (pymunk's results depend on the order bodies are added, and a world must be
the same to the bit from run to run): the static walls, boxes and solid objects,
then the robot, then the pucks. The collision categories say who touches whom: the
laser and the camera's line of sight see walls and solid objects only
(:data:`SIGHT_FILTER`), the robot and a puck it holds do not collide. Kept apart from
``world.py``, which holds what the world does (commands, steps, readings).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymunk

from sim.config import Puck, Robot, WorldConfig

__all__ = [
    "CAT_OBJECT",
    "CAT_PUCK",
    "CAT_ROBOT",
    "CAT_WALL",
    "ROBOT_GROUP",
    "SIGHT_FILTER",
    "PuckBody",
    "add_obstacles",
    "add_puck",
    "add_robot",
    "hold",
    "release",
]

# Collision categories. Laser and line of sight see walls and solid objects only.
CAT_WALL = 0b0001
CAT_OBJECT = 0b0010
CAT_ROBOT = 0b0100
CAT_PUCK = 0b1000
ROBOT_GROUP = 1  # the robot and a held puck do not collide with each other
SIGHT_FILTER = pymunk.ShapeFilter(mask=CAT_WALL | CAT_OBJECT)
_GRAVITY = 9.81  # only to scale the floor friction of pucks


@dataclass
class PuckBody:
    name: str
    color: str
    radius: float
    body: pymunk.Body
    shape: pymunk.Circle
    floor: tuple[pymunk.PivotJoint, pymunk.GearJoint]
    floor_force: tuple[float, float]


def add_obstacles(
    space: pymunk.Space, config: WorldConfig
) -> tuple[
    list[list[tuple[float, float]]], dict[str, pymunk.Circle], list[tuple[float, float, float]]
]:
    """The static walls, boxes and solid objects of ``config``, added to ``space``: the
    walls' polygons (as pymunk keeps their vertices), each object's shape by name, and
    the objects as ``(x, y, radius)``."""
    polys: list[list[tuple[float, float]]] = []
    for _, poly in config.obstacle_polygons():
        shape = pymunk.Poly(space.static_body, list(poly), radius=0.0)
        shape.friction = 0.5
        shape.filter = pymunk.ShapeFilter(categories=CAT_WALL)
        space.add(shape)
        # Pymunk keeps its own (hull) order of the vertices; the vectorised laser
        # uses that very order to do the same arithmetic.
        polys.append([(v.x, v.y) for v in shape.get_vertices()])
    object_shapes: dict[str, pymunk.Circle] = {}
    circles: list[tuple[float, float, float]] = []
    for obj in config.objects:
        circle = pymunk.Circle(space.static_body, obj.radius, offset=(obj.x, obj.y))
        circle.friction = 0.5
        circle.filter = pymunk.ShapeFilter(categories=CAT_OBJECT)
        space.add(circle)
        object_shapes[obj.name] = circle
        circles.append((obj.x, obj.y, obj.radius))
    return polys, object_shapes, circles


def add_robot(space: pymunk.Space, r: Robot) -> tuple[pymunk.Body, pymunk.Body]:
    """The robot, added to ``space``: a dynamic disc that follows a kinematic control
    body (returned as ``(body, control)``)."""
    body = pymunk.Body(r.mass, pymunk.moment_for_circle(r.mass, 0.0, r.radius))
    body.position = (r.x, r.y)
    body.angle = math.radians(r.yaw_deg)
    robot_shape = pymunk.Circle(body, r.radius)
    robot_shape.friction = 0.3
    robot_shape.filter = pymunk.ShapeFilter(group=ROBOT_GROUP, categories=CAT_ROBOT)
    control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    control.position = body.position
    control.angle = body.angle
    pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
    pivot.max_bias = 0.0  # track velocity only; no positional correction
    pivot.max_force = r.mass * 10.0  # grip: ~1 g of acceleration, then the wheels slip
    gear = pymunk.GearJoint(control, body, 0.0, 1.0)
    gear.max_bias = 0.0
    gear.max_force = body.moment * 50.0
    space.add(body, robot_shape, control, pivot, gear)
    return body, control


def add_puck(space: pymunk.Space, p: Puck) -> PuckBody:
    """Puck ``p``, added to ``space``, with its floor friction."""
    body = pymunk.Body(p.mass, pymunk.moment_for_circle(p.mass, 0.0, p.radius))
    body.position = (p.x, p.y)
    pshape = pymunk.Circle(body, p.radius)
    pshape.friction = 0.3
    pshape.filter = pymunk.ShapeFilter(categories=CAT_PUCK)
    # Floor friction as in tank.py: velocity joints to the static body.
    fp = pymunk.PivotJoint(space.static_body, body, (0, 0), (0, 0))
    fp.max_bias = 0.0
    fg = pymunk.GearJoint(space.static_body, body, 0.0, 1.0)
    fg.max_bias = 0.0
    forces = (p.mass * _GRAVITY * 0.5, body.moment * 20.0)
    fp.max_force, fg.max_force = forces
    space.add(body, pshape, fp, fg)
    return PuckBody(p.name, p.color, p.radius, body, pshape, (fp, fg), forces)


def hold(space: pymunk.Space, robot: pymunk.Body, pb: PuckBody) -> tuple[pymunk.Constraint, ...]:
    """The gripper's hold of puck ``pb``: joints, added to ``space``, that attach it to
    the robot's body; returned to be removed by :func:`release`."""
    # Rigidly attached where it is: no teleport, so a puck caught near a wall is
    # not pushed into it. It still collides with walls (and so does the robot, through it).
    pb.shape.filter = pymunk.ShapeFilter(group=ROBOT_GROUP, categories=CAT_PUCK)
    for joint in pb.floor:
        joint.max_force = 0.0
    pivot = pymunk.PivotJoint(robot, pb.body, pb.body.position)
    gear = pymunk.GearJoint(robot, pb.body, pb.body.angle - robot.angle, 1.0)
    space.add(pivot, gear)
    return (pivot, gear)


def release(space: pymunk.Space, joints: tuple[pymunk.Constraint, ...], pb: PuckBody) -> None:
    """Let go of puck ``pb``: its hold's ``joints`` removed, its floor friction back."""
    space.remove(*joints)
    pb.shape.filter = pymunk.ShapeFilter(categories=CAT_PUCK)
    pb.floor[0].max_force, pb.floor[1].max_force = pb.floor_force
