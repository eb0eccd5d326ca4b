"""Grasp a puck: approach it with the base, close the gripper on it."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..activation import Counter, CounterSpec
from ..behavior import Behavior, Snapshot
from ..devices import (
    BLOBFINDER,
    GRIPPER,
    POSITION2D,
    Blobs,
    GripperCommand,
    GripperState,
    Odometry,
    VelocityCommand,
)
from ._geometry import ObjectMemory, clamp, find_blob
from .conditions import ROBOT_RADIUS

__all__ = ["Grasp"]

MOTOR = "motor"
GRIPPER_MUTEX = "gripper"


class Grasp(Behavior):
    """Pick up a puck; ``gripper`` mutex, and ``motor`` for the approach.

    A grasp is useless without bringing the paddles to the puck, so by default the
    behavior needs both mutexes (``approach=False``: the gripper only, for a puck that
    something else brings between the paddles). It competes for the motor like any
    go-to; when it owns the gripper but not the motor it waits with open paddles.

    State distances (``sensors``: ``position2d``, ``blobfinder``, ``gripper``):

    * with ``approach`` (it drives): ``distance_m``, the distance from the front of the
      robot (where the paddles are) to the puck, ``0`` while holding it: the type a
      go-to reports, so that a grasp and a go-to that want the motor are compared on
      the way each has left (with no variable in common, every ratio is 1 and the
      denial counters alone decide: the motor changed hands every cycle); and
      ``yaw_rad``, ``|bearing|`` of the puck;
    * without ``approach`` (the gripper only): ``grip_m``, the same distance.

    Counters: ``attempts``, the closes that caught nothing (``attempts_spec``), so that
    a grasp that keeps failing gets more insistent; and the denial counter, scaled by
    ``denial_scalar`` (default 1000, as a go-to's, for the same reason: a goal on its
    way to completion keeps the motor).

    Act: turn toward the puck and drive up slowly; once the puck is ``close_at`` m or
    less from the robot's centre and within ``aim`` rad of straight ahead, stop and
    close; a close that caught nothing opens again (one more attempt). While holding
    the puck, keep the paddles closed and stop. Its goal's condition is
    :class:`~distarch.behaviors.Holding`.
    """

    sensors = (POSITION2D, BLOBFINDER, GRIPPER)
    denial = CounterSpec()

    def __init__(
        self,
        name: str | None = None,
        *,
        puck: str | None = None,
        color: str | None = None,
        approach: bool = True,
        robot_radius: float = ROBOT_RADIUS,
        close_at: float = 0.40,
        aim: float = math.radians(6.0),
        speed: float = 0.2,
        turn_gain: float = 2.0,
        max_turn: float = 1.0,
        attempts_spec: CounterSpec | None = None,
        denial_scalar: float = 1000.0,
    ) -> None:
        if puck is None and color is None:
            raise ValueError("Grasp needs a puck (object id) or a color")
        super().__init__(name or f"grasp_{puck or color}")
        self.mutexes = (MOTOR, GRIPPER_MUTEX) if approach else (GRIPPER_MUTEX,)
        self.puck = puck
        self.color = color
        self.approach = approach
        self.robot_radius = float(robot_radius)
        self.close_at = float(close_at)
        self.aim = float(aim)
        self.speed = float(speed)
        self.turn_gain = float(turn_gain)
        self.max_turn = float(max_turn)
        self.attempts_spec = attempts_spec or CounterSpec()
        self.denial = CounterSpec(scalar=denial_scalar, res=denial_scalar)
        self.attempts = 0
        self.memory = ObjectMemory()
        self._closing = False

    def initialise(self, snap: Snapshot) -> None:
        self.memory.clear()
        self._closing = False

    def _holding(self, state: GripperState) -> bool:
        return state.holding is not None and (self.puck is None or state.holding == self.puck)

    def _locate(self, snap: Snapshot) -> tuple[float, float] | None:
        pose = snap.reading(POSITION2D, Odometry)
        colors = () if self.color is None else (self.color,)
        blob = find_blob(snap.reading(BLOBFINDER, Blobs), object_id=self.puck, colors=colors)
        if blob is not None:
            self.memory.update(pose, blob, snap.t)
            return blob.range, blob.bearing
        return self.memory.relative(pose)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        dist = "distance_m" if self.approach else "grip_m"
        if self._holding(snap.reading(GRIPPER, GripperState)):
            out = {dist: 0.0, "yaw_rad": 0.0}
        else:
            where = self._locate(snap)
            if where is None:
                out = {dist: -1.0, "yaw_rad": -1.0}
            else:
                out = {dist: max(0.0, where[0] - self.robot_radius), "yaw_rad": abs(where[1])}
        if not self.approach:
            del out["yaw_rad"]
        return out

    def counters(self, snap: Snapshot) -> Mapping[str, Counter]:
        return {"attempts": self.attempts_spec.at(self.attempts)}

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        state = snap.reading(GRIPPER, GripperState)
        out: dict[str, Any] = {}
        stop = VelocityCommand(0.0, 0.0)
        if self._holding(state):
            if GRIPPER_MUTEX in owned:
                out[GRIPPER_MUTEX] = GripperCommand(close=True)
            if MOTOR in owned:
                out[MOTOR] = stop
            return out
        if state.closed:
            # Closed on nothing (or on another puck): open and try again.
            if self._closing:
                self.attempts += 1
                self._closing = False
            if GRIPPER_MUTEX in owned:
                out[GRIPPER_MUTEX] = GripperCommand(close=False)
            if MOTOR in owned:
                out[MOTOR] = stop
            return out
        where = self._locate(snap)
        if where is None:
            if MOTOR in owned:  # look for it: turn slowly
                out[MOTOR] = VelocityCommand(0.0, 0.5 * self.max_turn)
            return out
        rng, bearing = where
        in_reach = rng <= self.close_at and abs(bearing) <= self.aim
        if in_reach:
            if MOTOR in owned:
                out[MOTOR] = stop
            if GRIPPER_MUTEX in owned:
                out[GRIPPER_MUTEX] = GripperCommand(close=True)
                self._closing = True
            return out
        if MOTOR in owned:
            w = clamp(self.turn_gain * bearing, self.max_turn)
            facing = max(0.0, 1.0 - abs(bearing) / math.radians(30.0))
            near = min(1.0, max(0.25, (rng - self.robot_radius) / 0.5))
            out[MOTOR] = VelocityCommand(self.speed * facing * near, w)
        if GRIPPER_MUTEX in owned:
            out[GRIPPER_MUTEX] = GripperCommand(close=False)
        return out
