"""The paper's behaviors, conditions and discovery rule, and a registry for deployment files.

Every class here is built from keyword arguments only, so a deployment file can name
it and give its parameters::

    goals:
      - name: visit_blue
        behavior: {type: go_to_target, params: {target: blue, x: 5.0, y: 6.0}}
        condition: {type: target_visited, params: {x: 5.0, y: 6.0, radius: 0.5}}
        latch: true

The behaviors read only the robot's own devices (:mod:`distarch.devices`) from the
cycle's :class:`~distarch.Snapshot`; where something is in the world (a target) comes
in their parameters. Nothing here imports the simulator.

=========================  ======================  ==========  ===========================
registry name              class                   mutexes     state variables
=========================  ======================  ==========  ===========================
``go_to_target``           :class:`GoToTarget`     motor       distance_m, yaw_rad,
                                                               time_to_start_s; denial
``smart_wander``           :class:`SmartWander`    motor (by   --
                                                   delegation)
``center_on_color``        :class:`CenterOnColor`  motor       distance_m, yaw_rad,
                                                               time_to_start_s; denial
``swivel_camera``          :class:`SwivelCamera`   camera      pan_rad
``center_camera_on_target`` :class:`CenterCameraOnTarget`  camera  pan_error_rad
``grasp``                  :class:`Grasp`          gripper,    distance_m, yaw_rad (no
                                                   motor       motor: grip_m); attempts,
                                                               denial
=========================  ======================  ==========  ===========================

The goal factories (:func:`visit_target_goal`, :func:`camera_tracking_goal`,
:func:`grasp_goal`) wire the usual goal trees: a go-to with its smart-wander
prerequisite toward the same target; a camera that sweeps until it sees a colour
and then keeps it centred. :data:`GOALS` offers them to deployment files, which
name a goal and let a factory build its whole tree::

    goals:
      - name: visit_blue
        factory: {type: visit_target, params: {target: blue, x: 5.0, y: 6.0}}
      - name: track_green
        factory: {type: camera_tracking, params: {colors: green}}

The tree is then exactly the one the factory builds in process (same goal and
behavior names, same parameters), which is what the in-process tests of the
paper's experiments run.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

from ..behavior import Behavior, Snapshot
from ..goals import DiscoveryRule, Goal
from .camera import CenterCameraOnTarget, SwivelCamera
from .color import CenterOnColor, ColorSeen
from .conditions import (
    DEFAULT_MARGIN,
    ROBOT_RADIUS,
    BlobInView,
    ClearOfObstacles,
    FacingColor,
    Holding,
    TargetVisited,
)
from .grasp import Grasp
from .motion import DEFAULT_TIME_TO_START, GoToTarget, SmartWander, TargetRef, target_ref

__all__ = [
    "BEHAVIORS",
    "CONDITIONS",
    "DEFAULT_TIME_TO_START",
    "DISCOVERY",
    "GOALS",
    "BlobInView",
    "CenterCameraOnTarget",
    "CenterOnColor",
    "ClearOfObstacles",
    "ColorSeen",
    "FacingColor",
    "GoToTarget",
    "Grasp",
    "Holding",
    "SmartWander",
    "SwivelCamera",
    "TargetRef",
    "TargetVisited",
    "camera_tracking",
    "camera_tracking_goal",
    "grasp_goal",
    "target_ref",
    "visit_target",
    "visit_target_goal",
]

Condition = Callable[[Snapshot], bool]

BEHAVIORS: dict[str, type[Behavior]] = {
    "go_to_target": GoToTarget,
    "smart_wander": SmartWander,
    "center_on_color": CenterOnColor,
    "swivel_camera": SwivelCamera,
    "center_camera_on_target": CenterCameraOnTarget,
    "grasp": Grasp,
}
"""Behavior classes by the ``type`` a deployment file names them with."""

CONDITIONS: dict[str, Callable[..., Condition]] = {
    "target_visited": TargetVisited,
    "clear_of_obstacles": ClearOfObstacles,
    "facing_color": FacingColor,
    "blob_in_view": BlobInView,
    "holding": Holding,
}
"""Goal condition classes by ``type``; each instance is a ``condition(snap) -> bool``."""

DISCOVERY: dict[str, type[DiscoveryRule]] = {
    "color_seen": ColorSeen,
}
"""Discovery rule classes by ``type``."""


def visit_target_goal(
    name: str,
    x: float,
    y: float,
    *,
    radius: float = 0.5,
    time_to_start: float = DEFAULT_TIME_TO_START,
    with_wander: bool = True,
    min_range: float = 1.0,
    margin: float = DEFAULT_MARGIN,
    robot_radius: float = ROBOT_RADIUS,
    speed: float = 0.45,
    wander_speed: float = 0.4,
    goal_name: str | None = None,
    yaw: str = "none",
    denial_scalar: float = 1000.0,
    detour: bool = True,
) -> Goal:
    """The goal "visit target ``name`` at ``(x, y)``", as the paper's experiments use it.

    * goal ``visit_<name>`` (or ``goal_name``; latched :class:`TargetVisited` with
      ``radius``), served by :class:`GoToTarget` ``go_to_<name>`` with
      ``time_to_start``, ``speed``, ``arrive_radius = radius``, ``yaw``,
      ``denial_scalar`` and ``detour`` (see :class:`GoToTarget`);
    * with ``with_wander``, its prerequisite ``clear_<name>``: :class:`ClearOfObstacles`
      toward the same target (``min_range``, ``margin``), served by
      :class:`SmartWander` ``smart_wander_<name>`` with ``lookahead = min_range``. The
      factory builds both from the one target, which is how the wander knows where
      its parent is going.
    """
    go = GoToTarget(
        f"go_to_{name}",
        target=name,
        x=x,
        y=y,
        time_to_start=time_to_start,
        speed=speed,
        arrive_radius=radius,
        margin=margin,
        robot_radius=robot_radius,
        yaw=yaw,
        denial_scalar=denial_scalar,
        detour=detour,
    )
    prereqs: list[Goal] = []
    if with_wander:
        wander = SmartWander(
            f"smart_wander_{name}",
            target=name,
            x=x,
            y=y,
            lookahead=min_range,
            margin=margin,
            robot_radius=robot_radius,
            speed=wander_speed,
        )
        clear = ClearOfObstacles(min_range, x, y, robot_radius=robot_radius, margin=margin)
        prereqs.append(Goal(f"clear_{name}", wander, clear))
    return Goal(
        goal_name or f"visit_{name}",
        go,
        TargetVisited(x, y, radius),
        prerequisites=prereqs,
        latch=True,
    )


def camera_tracking_goal(
    colors: Sequence[str] | str,
    *,
    name: str | None = None,
    sweep: float = math.radians(80.0),
    max_range: float = math.inf,
    goal_name: str | None = None,
) -> Goal:
    """The standing goal "the camera tracks a blob of ``colors``".

    Goal ``track_<colors>`` (or ``goal_name``; never met), served by
    :class:`CenterCameraOnTarget`, with the prerequisite ``see_<colors>``
    (:class:`BlobInView`) served by :class:`SwivelCamera`. While no such blob is in
    view, the prerequisite is unmet and the swivel acts with the camera ownership of
    its parent (delegation); once one is in view, the centring acts. So exactly one
    camera request is made in every cycle and the camera mutex is owned in every
    cycle, beside the motor's auction.
    """
    cs = (colors,) if isinstance(colors, str) else tuple(colors)
    label = name or "_".join(cs)
    swivel = SwivelCamera(f"swivel_camera_{label}", sweep=sweep)
    see = Goal(f"see_{label}", swivel, BlobInView(cs, max_range))
    centre = CenterCameraOnTarget(f"center_camera_{label}", colors=cs, max_range=max_range)
    return Goal(goal_name or f"track_{label}", centre, None, prerequisites=[see])


def grasp_goal(puck: str, *, approach: bool = True, **params: Any) -> Goal:
    """The goal "hold puck ``puck``": :class:`Holding` served by :class:`Grasp`
    (``params`` go to the behavior). Not latched: a dropped puck is grasped again."""
    return Goal(
        f"hold_{puck}",
        Grasp(f"grasp_{puck}", puck=puck, approach=approach, **params),
        Holding(puck),
    )


def visit_target(name: str, *, target: str, x: float, y: float, **params: Any) -> Goal:
    """Goal factory ``visit_target`` of deployment files: :func:`visit_target_goal`
    for ``target`` at ``(x, y)``, the goal named ``name`` (``params``: the other
    keyword arguments of :func:`visit_target_goal`)."""
    return visit_target_goal(target, x, y, goal_name=name, **params)


def camera_tracking(
    name: str, *, colors: Sequence[str] | str, label: str | None = None, **params: Any
) -> Goal:
    """Goal factory ``camera_tracking`` of deployment files:
    :func:`camera_tracking_goal` for ``colors``, the goal named ``name``; ``label``
    names its behaviors (``swivel_camera_<label>``, ...; default: the colours)."""
    return camera_tracking_goal(colors, name=label, goal_name=name, **params)


GOALS: dict[str, Callable[..., Goal]] = {
    "visit_target": visit_target,
    "camera_tracking": camera_tracking,
}
"""Goal factories by ``type`` (a deployment's ``factory:``): each is called as
``factory(name=<the goal's name>, **params)`` and returns the whole goal tree."""
