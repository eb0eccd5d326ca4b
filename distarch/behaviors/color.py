"""Centre the robot on a coloured object, and the discovery rule that asks for it."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from ..activation import CounterSpec
from ..behavior import Behavior, Snapshot, check_name
from ..devices import BLOBFINDER, POSITION2D, Blobs, Odometry, VelocityCommand
from ..errors import ConfigError
from ..goals import DiscoveryRule, Goal
from ._geometry import ObjectMemory, clamp, find_blob
from .conditions import FacingColor

__all__ = ["CenterOnColor", "ColorSeen"]

MOTOR = "motor"


class CenterOnColor(Behavior):
    """Turn the robot to face a coloured object; competes for the ``motor`` mutex.

    It works on one object (``object_id``), or on the nearest blob of ``color``. It
    remembers where it last saw the object (odometry frame), so it keeps turning the
    right way while the camera looks elsewhere.

    State distances (``sensors``: ``position2d``, ``blobfinder``):

    * ``distance_m``: range to the object;
    * ``yaw_rad``: ``|bearing|`` of the object, the turn still needed;
    * ``time_to_start_s``: ``max(0, time_to_start - t)``. The default ``0`` says a
      discovered object is to be looked at *now* (it may leave the view). Without this
      term the go-tos' own time term (equal for both, so a ratio of 1 and a 0 in their
      sums) would leave centre-on-colour with one variable fewer, and a nearby target
      would usually outbid it; with it the discovered goal wins the motor, as the
      paper's experiment C needs. Give ``time_to_start=None`` to leave the term out.

    All distances are ``-1`` (cannot estimate) until the object has been seen, and
    again, ``time_to_start_s`` included, once it has been out of sight for more than
    ``lost_s`` seconds (hidden behind a wall, say): where it is, how far the robot is
    from facing it and whether to start now can no longer be told, so the behavior
    says so (paper III-D.1) and, with nothing but its denial counter left, stops
    outbidding the go-tos; they drive on, and when the camera sees the object again
    its distances come back and it takes the motor. (Turning to a remembered object
    it cannot see would never meet its goal, which needs the blobfinder to see it.)

    Counters: the motor mutex's denial counter, scaled by ``denial_scalar`` (count /
    scalar, saturating at 1.0 from ``denial_scalar`` denials on). The default, 1000,
    is the go-tos' (see :class:`~distarch.behaviors.GoToTarget`). With go-tos that
    leave out ``yaw_rad``, the discovered goal's own terms win the motor at once (its
    time to start is 0 against the go-tos' equal ones) and keep it while it turns in
    place (the go-tos' distances do not change); a larger counter term would only
    let a lost object win the motor on denials alone. (Before issue 12 the default
    was 20, to beat a go-to's yaw term; that made one-cycle blips.)
    Act: while owning the motor, turn in place toward the object.
    Parameters: ``color`` / ``object_id``, ``time_to_start``, ``turn_gain``,
    ``max_turn`` (rad/s), ``denial_scalar``, ``lost_s`` (s).
    Its goal's condition is :class:`~distarch.behaviors.FacingColor`.
    """

    mutexes = (MOTOR,)
    sensors = (POSITION2D, BLOBFINDER)
    denial = CounterSpec()

    def __init__(
        self,
        name: str | None = None,
        *,
        color: str | None = None,
        object_id: str | None = None,
        time_to_start: float | None = 0.0,
        turn_gain: float = 2.0,
        max_turn: float = 1.2,
        denial_scalar: float = 1000.0,
        lost_s: float = 2.0,
    ) -> None:
        if color is None and object_id is None:
            raise ValueError("CenterOnColor needs a color or an object_id")
        super().__init__(name or f"center_on_{object_id or color}")
        self.denial = CounterSpec(scalar=denial_scalar, res=denial_scalar)
        self.color = color
        self.object_id = object_id
        self.time_to_start = None if time_to_start is None else float(time_to_start)
        self.turn_gain = float(turn_gain)
        self.max_turn = float(max_turn)
        self.lost_s = float(lost_s)
        self.memory = ObjectMemory()

    def initialise(self, snap: Snapshot) -> None:
        self.memory.clear()

    def _locate(self, snap: Snapshot) -> tuple[float, float] | None:
        pose = snap.reading(POSITION2D, Odometry)
        blobs = snap.reading(BLOBFINDER, Blobs)
        colors = () if self.color is None else (self.color,)
        blob = find_blob(blobs, object_id=self.object_id, colors=colors)
        if blob is not None:
            self.memory.update(pose, blob, snap.t)
            return blob.range, blob.bearing
        return self.memory.relative(pose)

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        where = self._locate(snap)
        out: dict[str, float] = {}
        seen = self.memory.seen_at
        if seen is not None and snap.t - seen > self.lost_s:
            # Out of sight for a while (hidden behind a wall, say): where it is and how
            # far the robot is from facing it cannot be estimated, nor can its start.
            out = {"distance_m": -1.0, "yaw_rad": -1.0}
            if self.time_to_start is not None:
                out["time_to_start_s"] = -1.0
            return out
        if where is None:
            out = {"distance_m": -1.0, "yaw_rad": -1.0}
        else:
            out = {"distance_m": where[0], "yaw_rad": abs(where[1])}
        if self.time_to_start is not None:
            out["time_to_start_s"] = max(0.0, self.time_to_start - snap.t)
        return out

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if MOTOR not in owned:
            return {}
        where = self._locate(snap)
        if where is None:
            return {MOTOR: VelocityCommand(0.0, 0.0)}
        w = clamp(self.turn_gain * where[1], self.max_turn)
        return {MOTOR: VelocityCommand(0.0, w)}


class ColorSeen(DiscoveryRule):
    """Adds a goal "face <object>" when the blobfinder sees ``color`` within
    ``max_range`` m.

    The goal is named ``face_<object_id>`` and served by a :class:`CenterOnColor` named
    ``center_on_<object_id>``, with condition :class:`FacingColor` (``tolerance`` rad)
    and ``latch=True``: once met it stays met, and the goal set never adds a goal of
    the same name twice, so each object is faced once.
    ``behavior`` holds extra keyword arguments for the :class:`CenterOnColor`.
    """

    sensors = (BLOBFINDER,)

    def __init__(
        self,
        name: str | None = None,
        *,
        color: str,
        max_range: float = 3.0,
        tolerance: float = math.radians(8.0),
        behavior: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__(name or f"{color}_seen")
        self.color = color
        self.max_range = float(max_range)
        self.tolerance = float(tolerance)
        self.behavior_params = dict(behavior or {})
        # Built once here, so that a bad parameter is refused with the file (by
        # distarch check too), not by a TypeError each cycle once an object is seen.
        try:
            CenterOnColor("center_on_x", color=color, object_id="x", **self.behavior_params)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"discovery {self.name!r}: behavior params: {e}") from None

    def discover(self, snap: Snapshot) -> Iterable[Goal]:
        blobs = snap.reading(BLOBFINDER, Blobs)
        out: list[Goal] = []
        for b in blobs.of_color(self.color):
            if b.range > self.max_range:
                continue
            oid = check_name("object", b.object_id)
            out.append(
                Goal(
                    f"face_{oid}",
                    CenterOnColor(
                        f"center_on_{oid}", color=self.color, object_id=oid, **self.behavior_params
                    ),
                    FacingColor(color=self.color, object_id=oid, tolerance=self.tolerance),
                    latch=True,
                )
            )
        return out
