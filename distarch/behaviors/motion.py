"""Behaviors that drive the base: go to a target, and smart wander around walls.

Both read only the robot's own devices (``position2d``, ``laser``); a target's
position comes in the parameters (a deployment file copies it from the world),
never from the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..activation import CounterSpec
from ..behavior import Behavior, Snapshot
from ..devices import LASER, POSITION2D, LaserScan, Odometry, VelocityCommand, wrap_angle
from ..errors import ConfigError
from ._geometry import (
    ScanMemory,
    bearing_to,
    clamp,
    corridor_free,
    obstacle_ends,
    to_odometry,
    way_clear,
    way_round,
)
from .conditions import DEFAULT_MARGIN, ROBOT_RADIUS

__all__ = ["DEFAULT_TIME_TO_START", "GoToTarget", "SmartWander", "TargetRef", "target_ref"]

#: Default start time of a go-to (s). Experiments A and C give both go-tos this same
#: value, so their ``time_to_start_s`` are equal in every cycle (ratio 1, or 0 when both
#: reach 0) and distance and yaw alone decide; experiment B gives red a much smaller one.
DEFAULT_TIME_TO_START = 60.0

MOTOR = "motor"
#: How a go-to reports ``yaw_rad`` (see :class:`GoToTarget`).
YAW_MODES = ("none", "bearing")


class TargetRef:
    """A named point the robot should go to, in the odometry frame (m)."""

    __slots__ = ("label", "x", "y")

    def __init__(self, label: str, x: float, y: float) -> None:
        self.label = label
        self.x = float(x)
        self.y = float(y)
        if not (math.isfinite(self.x) and math.isfinite(self.y)):
            raise ConfigError(f"target {label!r}: x and y must be finite, got {x!r}, {y!r}")

    def __repr__(self) -> str:
        return f"TargetRef({self.label!r}, {self.x}, {self.y})"


def target_ref(
    target: str | Mapping[str, Any] | TargetRef | None, x: float | None, y: float | None
) -> TargetRef:
    """Build a :class:`TargetRef` from a behavior's parameters.

    Accepted forms (as a deployment file writes them)::

        target: blue, x: 5.0, y: 6.0
        target: {name: blue, x: 5.0, y: 6.0}
        x: 5.0, y: 6.0                      # unnamed
    """
    if isinstance(target, TargetRef):
        return target
    if isinstance(target, Mapping):
        try:
            return TargetRef(
                str(target.get("name", "target")), float(target["x"]), float(target["y"])
            )
        except KeyError as e:
            raise ConfigError(f"target {dict(target)!r} needs keys x and y") from e
    if x is None or y is None:
        raise ConfigError(
            f"target {target!r} has no position: give x and y (the behavior does not read"
            " the world; copy the target's coordinates from the world file)"
        )
    return TargetRef(target or "target", x, y)


def _steer(
    heading_error: float, speed: float, turn_gain: float, max_turn: float, turn_in_place: float
) -> VelocityCommand:
    """Turn toward ``heading_error``; drive forward only when roughly facing it."""
    w = clamp(turn_gain * heading_error, max_turn)
    v = speed * max(0.0, 1.0 - abs(heading_error) / turn_in_place)
    return VelocityCommand(v, w)


class GoToTarget(Behavior):
    """Drive to a target point; competes for the ``motor`` mutex (paper Table I).

    State distances (``sensors``: ``position2d``; ``laser`` for the detour):

    * ``distance_m``: Euclidean distance from the robot's centre to the target, less
      ``arrive_radius`` (at least 0): the distance still to travel to the goal state.
      :func:`~distarch.behaviors.visit_target_goal` sets it to the visit radius, so the
      distance is 0 exactly when the goal is met. Why it matters (with
      ``yaw="bearing"``, as before issue 12): in experiment A the
      robot starts facing between the targets, nearer blue in distance but nearer red
      in heading; with the bare centre distances (4.47 m vs 7.76 m) red's smaller yaw
      outbids blue's smaller distance in cycle 0 (0.110 vs 0.106), the winner turns
      toward its target and its yaw term then holds the motor -- red first, against
      the paper. Measured to the visit circle (3.97 m vs 7.26 m) blue's distance term
      wins cycle 0 (0.113) and the run settles on blue;
    * ``yaw_rad``: ``-1`` ("cannot estimate", paper III-D.1) by default (``yaw="none"``).
      The goal state of a go-to is a position, reached with any heading, so no yaw
      distance to it exists; the turn toward the target (``yaw="bearing"``:
      ``|heading error|``) is a cost of the way, not a distance to the goal state. As
      a state distance it weighs as much as the whole distance (the better-aligned
      go-to's ratio is 0, its term 1), so a heading that sweeps across the farther
      target's bearing hands it the motor: on 100 generated worlds of family A, the
      closer target came first in 59 % of the clear cases with it and in all of them
      without it (``docs/worlds.md``). Centre-on-colour, whose goal state *is* a
      heading, keeps its yaw;
    * ``time_to_start_s``: ``max(0, time_to_start - t)``; ``time_to_start`` is the
      time (s, from the start of the run) by which the goal should start. The default
      :data:`DEFAULT_TIME_TO_START` is the same for every go-to, so that distance
      decides unless a deployment sets a smaller one on some goal.

    Counters: the motor mutex's denial counter, scaled by ``denial_scalar`` (default
    1000: each denial adds 0.001 before the division by ``Np + Nc``). The paper lets
    the scalar be "estimated by the different outputs" of the distance ratios: an
    owner approaching completion gains on its rival by about ``v dt / d_max`` a
    cycle (0.45 m/s x 0.1 s over up to 14 m: 0.003), less when the rival's target
    lies the same way; with the paper's 100 (0.01 a cycle) a denied go-to outgrows
    that and wins one cycle every few seconds (its counter then resets and it loses
    again: a one-cycle blip). At 1000 the counter still breaks near ties and lets a
    long-denied goal in, but a goal on its way to completion keeps its mutex, as the
    paper says it should ("as one of the conflicting goals approaches completion,
    the activation level increases").

    Act: while it owns the motor, turn toward :meth:`heading` (in place when the
    error exceeds ``turn_in_place`` rad) and drive at up to ``speed`` m/s. With
    ``detour`` and a laser, a wall seen across the straight way is headed round by
    its nearer end (Tangent Bug's heuristic) before it is close; close to it, give
    its goal a "clear of obstacles" prerequisite served by :class:`SmartWander`
    (see :func:`distarch.behaviors.visit_target_goal`), which follows it round.

    Parameters: ``target`` / ``x`` / ``y`` (see :func:`target_ref`), ``time_to_start``,
    ``speed``, ``turn_gain``, ``max_turn`` (rad/s), ``turn_in_place`` (rad),
    ``arrive_radius`` (m), ``yaw`` (``"none"`` or ``"bearing"``), ``denial_scalar``,
    ``detour``, ``margin`` and ``robot_radius`` (m, the corridor the detour checks).
    """

    mutexes = (MOTOR,)
    sensors = (POSITION2D, LASER)
    denial = CounterSpec()

    def __init__(
        self,
        name: str | None = None,
        *,
        target: str | Mapping[str, Any] | TargetRef | None = None,
        x: float | None = None,
        y: float | None = None,
        time_to_start: float = DEFAULT_TIME_TO_START,
        speed: float = 0.45,
        turn_gain: float = 2.0,
        max_turn: float = 1.5,
        turn_in_place: float = math.radians(60.0),
        arrive_radius: float = 0.0,
        yaw: str = "none",
        denial_scalar: float = 1000.0,
        detour: bool = True,
        margin: float = DEFAULT_MARGIN,
        robot_radius: float = ROBOT_RADIUS,
    ) -> None:
        self.target = target_ref(target, x, y)
        super().__init__(name or f"go_to_{self.target.label}")
        if yaw not in YAW_MODES:
            raise ConfigError(
                f"go-to {self.name!r}: yaw must be one of {', '.join(YAW_MODES)}, not {yaw!r}"
            )
        self.yaw_mode = yaw
        self.detour = bool(detour)
        self.margin = float(margin)
        self.robot_radius = float(robot_radius)
        self._side = 0
        self._end: tuple[float, float] | None = None  # the end headed for (odometry frame)
        self.denial = CounterSpec(scalar=denial_scalar, res=denial_scalar)
        self.arrive_radius = float(arrive_radius)
        self.time_to_start = float(time_to_start)
        self.speed = float(speed)
        self.turn_gain = float(turn_gain)
        self.max_turn = float(max_turn)
        self.turn_in_place = float(turn_in_place)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        pose = snap.reading(POSITION2D, Odometry)
        dist, bearing = bearing_to(pose, self.target.x, self.target.y)
        return {
            "distance_m": max(0.0, dist - self.arrive_radius),
            "yaw_rad": abs(bearing) if self.yaw_mode == "bearing" else -1.0,
            "time_to_start_s": max(0.0, self.time_to_start - snap.t),
        }

    def heading(self, snap: Snapshot) -> float:
        """The direction to drive in (rad, relative to the heading): the target's bearing,
        or, while the laser shows an obstacle across the straight way (a corridor as
        wide as the robot plus ``margin``), the nearer end of it by Tangent Bug's
        heuristic (:func:`~distarch.behaviors._geometry.obstacle_ends`; an end it sees
        before one the laser only loses out of its field of view,
        :func:`~distarch.behaviors._geometry.way_round`), keeping the side it chose
        until the way is clear, and heading on for that end while the turn toward it
        has put the target out of view. Computed from the snapshot alone, whether
        or not the behavior owns the motor."""
        pose = snap.reading(POSITION2D, Odometry)
        dist, bearing = bearing_to(pose, self.target.x, self.target.y)
        scan = snap.get(LASER)
        if not self.detour or not isinstance(scan, LaserScan):
            return bearing
        half = self.robot_radius + self.margin
        length = min(dist, scan.range_max)
        lo, hi = scan.angle_min, scan.angle(len(scan.ranges) - 1)
        if not lo <= bearing <= hi:
            if self._end is not None:
                # Heading for an end, the target went out of view: turning back toward
                # it would face the obstacle again, and the end away again (the two
                # rules took turns: the robot turned in place for ever). Go on to the
                # end, but only while the laser sees the way there clear (up to its
                # last robot width: the end lies beside its obstacle); an end the robot
                # cannot reach straight (remembered from elsewhere: another goal drove
                # it meanwhile) is dropped, never driven at blind.
                to_end, at = bearing_to(pose, *self._end)
                if (
                    to_end > half
                    and lo <= at <= hi
                    and way_clear(scan, at, min(to_end - half, scan.range_max), half)
                ):
                    return at
                self._end = None
            return bearing  # behind: turn toward it first, then look
        if way_clear(scan, bearing, length, half):
            self._side = 0
            self._end = None
            return bearing
        ends = obstacle_ends(scan, dist, bearing, half + 0.05)
        if not ends or not any(e.seen for e in ends.values()):
            # No end in sight (the obstacle runs on out of view both ways): nothing to
            # head for; drive at the target, and the smart wander follows the obstacle
            # once it is near (the end the walk found lay on the arena's wall, behind).
            self._end = None
            return bearing
        if self._side not in ends:
            self._side = way_round(ends)
        end = ends[self._side]
        self._end = to_odometry(pose, end.x, end.y)  # for the cycles it is out of view
        return math.atan2(end.y, end.x)

    def initialise(self, snap: Snapshot) -> None:
        """Starting (again): no end is remembered from an earlier run of it."""
        self._end = None

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        direction = self.heading(snap)
        if MOTOR not in owned:
            return {}
        return {
            MOTOR: _steer(direction, self.speed, self.turn_gain, self.max_turn, self.turn_in_place)
        }


class SmartWander(Behavior):
    """Steer round obstacles toward a target; runs only by delegation of the motor.

    It is the behavior of a go-to's "clear of obstacles" prerequisite
    (:class:`~distarch.behaviors.ClearOfObstacles` toward the same target): it never
    requests the motor itself (the goal set sees that its parent's behavior needs the
    motor too and delegates), and acts in the cycles where its parent won the motor
    and the way to the target is blocked.

    How it gets round a wall (a bug-style boundary follower on the laser):

    1. Every cycle it looks, over the laser's field of view in steps of ``step`` rad,
       for the directions in which the robot (radius + ``margin``) can drive
       ``lookahead`` m (or up to the target) without touching a laser return. Where
       no direction is free with the whole margin (a gap of a metre between a wall's
       end and the arena's wall leaves about 0.3 m to spare), it looks again with
       half the margin, then with ``min_margin`` and a shorter lookahead: it squeezes
       through any gap the robot fits through, and keeps the full margin elsewhere.
    2. The first time it finds the target's direction blocked, it picks a side: the
       side (left/right of the target's bearing) with the smaller turn to a free
       direction. It remembers that side, and where it chose it, across the
       stretches in which the way was clear and its go-to drove (a robot that drives
       back into the same wall goes on round the same end, instead of dithering).
    3. It steers toward the free direction nearest the target on that side. Hugging
       the boundary of the free directions follows the wall at about ``margin`` from
       it; once past the wall's end the target's own direction is free, the goal is
       met, and the parent go-to drives straight at the target.
    4. It revises the side: when for ``stuck_s`` seconds the robot has come no
       closer to the target than ``progress`` m beyond its best, while staying
       within ``roam`` m of where the side was chosen (a trap: a dead end, a gap it
       cannot pass, a corner it turns in), it takes the other side. Once the robot
       is more than ``roam`` m from that place, the place moves on with it while it
       is still going round (it steered in the cycle before: a long wall), and
       otherwise the memory is dropped and the next wall gets a fresh choice.
       :attr:`revisions` counts the revisions, a measure of how often it was
       trapped.

    With no free direction at all it turns in place toward its side. Everything it
    remembers comes from the snapshots (pose, laser, time), never from whether its
    parent won the motor, so both act modes drive it the same way.

    Parameters: ``target`` / ``x`` / ``y`` (the parent's target), ``lookahead`` (m; give
    it the prerequisite's ``min_range``), ``margin`` (m), ``min_margin`` (m),
    ``robot_radius`` (m), ``speed`` (m/s), ``turn_gain``, ``max_turn`` (rad/s),
    ``step`` (rad), ``stuck_s`` (s), ``progress`` (m), ``roam`` (m).
    """

    mutexes = (MOTOR,)
    sensors = (POSITION2D, LASER)

    def __init__(
        self,
        name: str | None = None,
        *,
        target: str | Mapping[str, Any] | TargetRef | None = None,
        x: float | None = None,
        y: float | None = None,
        lookahead: float = 1.0,
        margin: float = DEFAULT_MARGIN,
        min_margin: float = 0.04,
        robot_radius: float = ROBOT_RADIUS,
        speed: float = 0.4,
        turn_gain: float = 2.0,
        max_turn: float = 1.5,
        step: float = math.radians(5.0),
        stuck_s: float = 8.0,
        progress: float = 0.3,
        roam: float = 2.0,
    ) -> None:
        self.target = target_ref(target, x, y)
        super().__init__(name or f"smart_wander_{self.target.label}")
        self.lookahead = float(lookahead)
        self.margin = float(margin)
        self.min_margin = min(float(min_margin), self.margin)
        self.robot_radius = float(robot_radius)
        self.speed = float(speed)
        self.turn_gain = float(turn_gain)
        self.max_turn = float(max_turn)
        self.step = float(step)
        self.stuck_s = float(stuck_s)
        self.progress = float(progress)
        self.roam = float(roam)
        self.side: int = 0
        """+1: keeps the obstacle on its right (goes round it to the left); -1: the
        other way; 0: not chosen yet."""
        self.revisions = 0
        """How many times it took the other side because it made no progress."""
        self._anchor: tuple[float, float] | None = None
        self._best = math.inf
        self._since = 0.0
        self._last_cycle: int | None = None  # the last snapshot it steered in
        self.memory = ScanMemory(radius=self.lookahead + self.robot_radius + self.margin + 0.5)

    def _remember(self, pose: Odometry, dist: float, t: float, following: bool = False) -> None:
        """Keep, drop or revise the side (rule 4), from the pose and the time alone.

        ``following``: it also steered in the cycle before, so it is still going round
        the same obstacle. Then leaving ``roam`` of the anchor is progress along it (a
        wall longer than ``roam``): the anchor moves on with the robot, the side stays.
        A fresh choice there would be made with the target behind the robot, out of the
        laser's view, and sent it back the way it came (it went up and down one long
        wall for ever)."""
        if (
            self._anchor is not None
            and math.hypot(pose.x - self._anchor[0], pose.y - self._anchor[1]) > self.roam
        ):
            if following and self.side != 0:
                self._anchor = (pose.x, pose.y)
                self._best = dist
                self._since = t
                return
            self.side = 0
            self._anchor = None
        if self.side == 0:
            return
        if dist < self._best - self.progress:
            self._best = dist
            self._since = t
        elif t - self._since >= self.stuck_s:
            self.side = -self.side
            self.revisions += 1
            self._best = dist
            self._since = t
            self._anchor = (pose.x, pose.y)

    def _free(
        self, pose: Odometry, scan: LaserScan, dist: float, bearing: float
    ) -> list[tuple[float, float]]:
        """The free directions (rule 1) as ``(direction, penalty)``: a direction free
        only with half the margin costs a turn of 20 degrees more, one free only with
        ``min_margin`` 45 degrees more, so the robot squeezes only where that saves a
        detour."""
        lo, hi = scan.angle_min, scan.angle(len(scan.ranges) - 1)
        n = int((hi - lo) / self.step)
        candidates = [lo + k * (hi - lo) / n for k in range(n + 1)]
        if lo <= bearing <= hi:
            candidates.append(bearing)
        levels = (
            (self.margin, self.lookahead, 0.0),
            (self.margin / 2, self.lookahead, math.radians(20.0)),
            (self.min_margin, 0.6 * self.lookahead, math.radians(45.0)),
        )
        out: dict[float, float] = {}
        for margin, ahead, penalty in levels:
            length = min(ahead, dist)
            half = self.robot_radius + margin
            points = self.memory.points(pose, within=length + half + 0.01)
            for a in candidates:
                if a not in out and corridor_free(points, a, half) >= length:
                    out[a] = penalty
        return list(out.items())

    def _side_by_detour(self, scan: LaserScan, dist: float, bearing: float) -> int:
        """The side whose end of the blocking obstacle makes the shorter way (rule 2:
        :func:`~distarch.behaviors._geometry.obstacle_ends`); 0 when that cannot be
        told (the target out of the field of view, or its ray not blocked)."""
        ends = obstacle_ends(scan, dist, bearing, self.robot_radius + self.margin)
        if not ends:
            return 0
        return way_round(ends)

    def choose(
        self, pose: Odometry, scan: LaserScan, t: float = 0.0, cycle: int | None = None
    ) -> float | None:
        """The direction (rad, relative to the heading) to drive in now, or ``None``
        when no direction is free (then turn toward the side). ``cycle``: the snapshot's
        (whether it steered in the one before, see :meth:`_remember`)."""
        dist, bearing = bearing_to(pose, self.target.x, self.target.y)
        following = cycle is not None and self._last_cycle == cycle - 1
        self._last_cycle = cycle
        self._remember(pose, dist, t, following)
        self.memory.update(pose, scan, t)
        free = self._free(pose, scan, dist, bearing)

        def turn(a: float, side: int) -> float:
            """The turn from the target's bearing to ``a`` going round ``side``."""
            return (side * (a - bearing)) % math.tau

        if self.side == 0:
            side = self._side_by_detour(scan, dist, bearing)
            if side == 0:
                best: tuple[float, int] | None = None
                for sd in (1, -1):
                    for a, pen in free:
                        if best is None or turn(a, sd) + pen < best[0]:
                            best = (turn(a, sd) + pen, sd)
                if best is None:
                    return None
                side = best[1]
            self.side = side
            self._anchor = (pose.x, pose.y)
            self._best = dist
            self._since = t
        if not free:
            return None
        return min(free, key=lambda ap: turn(ap[0], self.side) + ap[1])[0]

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        pose = snap.reading(POSITION2D, Odometry)
        scan = snap.reading(LASER, LaserScan)
        direction = self.choose(pose, scan, snap.t, snap.cycle)
        if MOTOR not in owned:
            return {}
        if direction is None:
            side = self.side or 1
            return {MOTOR: VelocityCommand(0.0, side * self.max_turn)}
        return {
            MOTOR: _steer(
                wrap_angle(direction), self.speed, self.turn_gain, self.max_turn, math.radians(60.0)
            )
        }
