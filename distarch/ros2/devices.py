"""The device set ``ros2``: a ROS 2 robot's topics behind the runtime's device protocol.

A device host with ``devices: {type: ros2, params: ...}`` (:class:`Ros2Params`) runs a
ROS 2 node (:mod:`distarch.ros2._node`, on a thread of its own) and, on the host's
event loop:

* keeps the newest message of each subscribed topic: ``odom`` -> ``position2d``
  (:class:`~distarch.devices.Odometry`), ``scan`` -> ``laser``
  (:class:`~distarch.devices.LaserScan`), each of ``inputs`` -> a reading of its own
  name (:class:`~distarch.ros2.values.VelocityInput`); a reading older than
  ``reading_max_age`` is left out of the cycle's snapshot;
* publishes the owner's command of each cycle: the motor's to ``cmd_vel`` (``Twist``,
  or ``TwistStamped`` with ``stamped: true``; clipped to ``max_speed`` and
  ``max_turn_rate``), the camera's and the gripper's to their position controllers
  (``Float64MultiArray``);
* publishes the **safe state for real**: a zero Twist in every cycle the motor has no
  owner (the owner lost, its host gone), when the watchdog finds no command for
  ``command_max_age``, and on every way out of the host (the run's end, SIGTERM,
  Ctrl-C, an error; :meth:`Ros2Devices.close`, and at interpreter exit if that was
  skipped). A SIGKILLed device host can say nothing: the robot's own command timeout
  (diff_drive_controller's ``cmd_vel_timeout``) is the last guard. The camera and the
  gripper hold where they are (nothing is published);
* on the clock host, publishes each cycle's owners and auction margins as JSON on
  ``status`` (``std_msgs/msg/String``): ``ros2 topic echo /distarch/status``.

The runtime calls ``readings``, ``apply``, ``idle`` and ``step``; ``distarch host``
also awaits :meth:`Ros2Devices.wait_ready` before joining the run (the first odometry
and scan), calls :meth:`Ros2Devices.report` with each cycle's report on the clock, and
:meth:`Ros2Devices.close` on the way out.
"""

from __future__ import annotations

import asyncio
import atexit
import json
import logging
import math
import time
from typing import Any

from distarch.devices import (
    CAMERA,
    GRIPPER,
    LASER,
    POSITION2D,
    GripperCommand,
    PanTiltCommand,
    VelocityCommand,
)
from distarch.errors import ConfigError, DistarchError

from . import convert
from .params import Ros2Params, parse_params
from .values import VelocityInput

__all__ = ["ROS2", "Ros2", "Ros2Devices", "status_of"]

log = logging.getLogger(__name__)

_ODOM = "odom"
_SCAN = "scan"


class Ros2:
    """The factory registered as device set ``ros2`` (params: :class:`Ros2Params`)."""

    def __call__(self, **params: Any) -> Ros2Devices:
        return Ros2Devices(parse_params(params))

    def check(self, **params: Any) -> None:
        """Validate the params (``distarch check``: no ROS needed, nothing built).

        Raises:
            ConfigError: one line per problem.
        """
        parse_params(params)


ROS2 = Ros2()
"""The registered device-set factory (stateless)."""


#: Seconds after start-up by which the motor's command topic should have a subscriber
#: (DDS discovery takes a moment); with none then, a warning says so, once.
UNHEARD_AFTER = 3.0


class Ros2Devices:
    """A ROS 2 robot as a device set (see the module's docstring).

    Build it on the host's event loop (the runtime does). Raises :class:`ConfigError`
    when rclpy or the message packages are not installed.
    """

    def __init__(self, params: Ros2Params) -> None:
        try:
            self.loop = asyncio.get_running_loop()
        except RuntimeError:
            raise ConfigError(
                "devices ros2: build the device set in its host's event loop"
                " (run it with distarch run or distarch host)"
            ) from None
        try:
            from ._node import RosLink
        except ImportError as e:
            raise ConfigError(
                f"devices ros2 needs rclpy and the ROS 2 message packages: pip install"
                f" 'distarch[ros2]' ({type(e).__name__}: {e})"
            ) from None
        self.params = params
        self._latest: dict[str, tuple[Any, float]] = {}
        self._inputs: dict[str, tuple[float, float, float, int]] = {}
        self._refused: dict[str, int] = {}
        self._refused_why: dict[str, str] = {}  # the last reason, by subscription
        self._stale: set[str] = set()  # devices whose reading is past reading_max_age
        self._started = time.monotonic()
        self._unheard_said = False  # the warning that nobody takes the motor's commands
        self._first = asyncio.Event()
        self._closed = False
        self.published = 0
        """Commands published to actuators so far (zero Twists included)."""
        self.link = RosLink(
            params.node_name, params.namespace, params.domain_id, self.loop, self._on_message
        )
        try:
            self._build()
        except Exception:
            self.link.close()
            raise
        self.link.start()
        # The last guard of the exits that skip close(): an interpreter exit without the
        # host's finally (close() makes this a no-op).
        atexit.register(self.close)

    def _build(self) -> None:
        p, t, link = self.params, self.link.types, self.link
        link.subscribe(_ODOM, t.Odometry, p.odom.topic, p.odom.qos)
        if p.scan is not None:
            link.subscribe(_SCAN, t.LaserScan, p.scan.topic, p.scan.qos)
        for name, spec in p.inputs.items():
            link.subscribe(
                "input:" + name, t.TwistStamped if spec.stamped else t.Twist, spec.topic, spec.qos
            )
        self._cmd = link.publisher(
            t.TwistStamped if p.stamped else t.Twist, p.cmd_vel.topic, p.cmd_vel.qos
        )
        self.device_of: dict[str, str] = {"motor": POSITION2D}
        """Mutex -> the actuator it guards (the motor; the camera and gripper if given)."""
        self._positions: dict[str, Any] = {}
        if p.camera is not None:
            self.device_of["camera"] = CAMERA
            self._positions[CAMERA] = link.publisher(
                t.Float64MultiArray, p.camera.topic, p.camera.qos
            )
        if p.gripper is not None:
            self.device_of["gripper"] = GRIPPER
            self._positions[GRIPPER] = link.publisher(
                t.Float64MultiArray, p.gripper.topic, p.gripper.qos
            )
        self._status = (
            link.publisher(t.String, p.status.topic, p.status.qos) if p.status is not None else None
        )

    # -- the executor's messages, on the loop's thread ------------------------------------
    def _on_message(self, name: str, msg: Any, arrived: float) -> None:
        try:
            if name == _ODOM:
                self._check_frames(msg)
                self._latest[POSITION2D] = (convert.odometry_from_msg(msg), arrived)
            elif name == _SCAN:
                fov = math.radians(self.params.laser_fov_deg)
                self._latest[LASER] = (convert.laser_from_msg(msg, fov), arrived)
            else:
                input_name = name.removeprefix("input:")
                spec = self.params.inputs[input_name]
                v, w = convert.twist_of(msg, spec.stamped)
                count = self._inputs.get(input_name, (0.0, 0.0, 0.0, 0))[3] + 1
                self._inputs[input_name] = (v, w, arrived, count)
        except ValueError as e:
            n = self._refused[name] = self._refused.get(name, 0) + 1
            self._refused_why[name] = str(e)
            if n == 1 or n % 100 == 0:  # say it, but not at the topic's rate
                log.warning("ros2: message on %s refused (%d so far): %s", name, n, e)
            return
        if self._ready_now():
            self._first.set()

    def _check_frames(self, msg: Any) -> None:
        p = self.params
        frame = msg.header.frame_id.lstrip("/")
        child = msg.child_frame_id.lstrip("/")
        if frame and frame != p.odom_frame:
            raise ValueError(f"odometry in frame {frame!r}, expected odom_frame {p.odom_frame!r}")
        if child and child != p.base_frame:
            raise ValueError(f"odometry of frame {child!r}, expected base_frame {p.base_frame!r}")

    def _ready_now(self) -> bool:
        need = [POSITION2D] + ([LASER] if self.params.scan is not None else [])
        return all(d in self._latest for d in need)

    async def wait_ready(self) -> None:
        """Until the first odometry (and scan) message has come.

        Raises:
            DistarchError: none within ``ready_timeout``, naming the topics.
        """
        try:
            await asyncio.wait_for(self._first.wait(), self.params.ready_timeout)
        except TimeoutError:
            missing = [
                (name, self.link.resolve(spec.topic))
                for name, dev, spec in (
                    (_ODOM, POSITION2D, self.params.odom),
                    (_SCAN, LASER, self.params.scan),
                )
                if spec is not None and dev not in self._latest
            ]
            refused = [(n, t) for n, t in missing if n in self._refused]
            if refused:
                # Messages came, none usable: say why, not "no message".
                raise DistarchError(
                    "devices ros2: "
                    + "; ".join(
                        f"every message on {t} within {self.params.ready_timeout:g} s was"
                        f" refused ({self._refused[n]}, the last: {self._refused_why[n]})"
                        for n, t in refused
                    )
                ) from None
            raise DistarchError(
                f"devices ros2: no message on {', '.join(t for _, t in missing)} within"
                f" {self.params.ready_timeout:g} s (is the robot up, on the same"
                " ROS_DOMAIN_ID and RMW_IMPLEMENTATION, and the topic names right?)"
            ) from None

    @property
    def refused(self) -> dict[str, int]:
        """Messages refused so far (another frame, a non-finite number), by subscription
        (``odom``, ``scan``, ``input:<name>``)."""
        return dict(self._refused)

    # -- the device protocol ------------------------------------------------------------
    @property
    def mutexes(self) -> tuple[str, ...]:
        """The mutexes whose actuators this device set drives."""
        return tuple(self.device_of)

    def readings(self) -> dict[str, object]:
        """Every fresh reading now, by device name (older than ``reading_max_age``: left
        out), and every input that has had a message (its age tells how fresh)."""
        now = time.monotonic()
        limit = self.params.reading_max_age
        out: dict[str, object] = {
            dev: value for dev, (value, t) in self._latest.items() if now - t <= limit
        }
        stale = {dev for dev in self._latest if dev not in out}
        for dev in stale - self._stale:
            # Said once when it happens (the behaviors' own "no reading" lines follow every
            # cycle, and do not say that the robot's topic went silent).
            spec = self.params.odom if dev == POSITION2D else self.params.scan
            topic = self.link.resolve(spec.topic) if spec is not None else dev
            log.warning(
                "ros2: no message on %s for %.1f s (reading_max_age %g s): reading %s left out;"
                " the behaviors that read it are withdrawn and the motor stops",
                topic, now - self._latest[dev][1], limit, dev,
            )  # fmt: skip
        for dev in self._stale - stale:
            log.warning("ros2: reading %s is fresh again", dev)
        self._stale = stale
        for name, (v, w, t, count) in self._inputs.items():
            out[name] = VelocityInput(v=v, w=w, age=max(0.0, now - t), count=count)
        return out

    def apply(self, mutex: str, payload: object) -> None:
        """Publish the owner's command for ``mutex``.

        Raises:
            KeyError: a mutex whose actuator this robot does not have.
            TypeError: ``payload`` is not that actuator's command.
        """
        device = self._device(mutex)
        if device == POSITION2D:
            if not isinstance(payload, VelocityCommand):
                raise TypeError(f"mutex {mutex!r} takes a VelocityCommand, not {payload!r}")
            self._twist(payload.v, payload.w)
        elif device == CAMERA:
            if not isinstance(payload, PanTiltCommand):
                raise TypeError(f"mutex {mutex!r} takes a PanTiltCommand, not {payload!r}")
            assert self.params.camera is not None
            values = [payload.pan, payload.tilt] if self.params.camera.tilt else [payload.pan]
            self._position(CAMERA, values)
        else:
            if not isinstance(payload, GripperCommand):
                raise TypeError(f"mutex {mutex!r} takes a GripperCommand, not {payload!r}")
            g = self.params.gripper
            assert g is not None
            self._position(GRIPPER, [g.closed if payload.close else g.open])

    def idle(self, mutex: str) -> None:
        """No owner's command for ``mutex``: the motor stops (a zero Twist is published);
        the camera and the gripper hold (nothing is published)."""
        if self._device(mutex) == POSITION2D:
            self._twist(0.0, 0.0)

    def step(self, dt: float) -> None:
        """Nothing: a real robot's time passes on its own."""

    def _device(self, mutex: str) -> str:
        try:
            return self.device_of[mutex]
        except KeyError:
            raise KeyError(
                f"no actuator behind mutex {mutex!r} on this robot (mutexes:"
                f" {', '.join(self.device_of)}; give camera or gripper in its params)"
            ) from None

    def _twist(self, v: float, w: float) -> None:
        if self._closed:
            return
        t, p = self.link.types, self.params
        limits = (p.max_speed, p.max_turn_rate)
        if p.stamped:
            msg = convert.fill_twist(
                t.TwistStamped(),
                v,
                w,
                limits=limits,
                frame_id=p.base_frame,
                stamp=self.link.node.get_clock().now().to_msg(),
            )
        else:
            msg = convert.fill_twist(t.Twist(), v, w, limits=limits)
        self._cmd.publish(msg)
        self.published += 1
        if not self._unheard_said and time.monotonic() - self._started > UNHEARD_AFTER:
            count = getattr(self._cmd, "get_subscription_count", None)
            if count is not None and count() == 0:
                self._unheard_said = True
                log.warning(
                    "ros2: nobody subscribes to %s as %s: the robot does not hear the"
                    " motor's commands (the topic's name, or stamped: %s against the"
                    " robot's message type?)",
                    self.link.resolve(p.cmd_vel.topic),
                    "TwistStamped" if p.stamped else "Twist",
                    "false" if p.stamped else "true",
                )

    def _position(self, device: str, values: list[float]) -> None:
        if self._closed:
            return
        msg = convert.fill_positions(self.link.types.Float64MultiArray(), values)
        self._positions[device].publish(msg)
        self.published += 1

    # -- status, on the clock -------------------------------------------------------------
    def report(self, report: Any) -> None:
        """Publish one cycle's owners and margins (a :class:`CycleReport`) on ``status``."""
        if self._status is None or self._closed:
            return
        msg = self.link.types.String()
        msg.data = json.dumps(status_of(report), separators=(",", ":"))
        self._status.publish(msg)

    # -- the way out ----------------------------------------------------------------------
    def close(self) -> None:
        """Stop the robot (a zero Twist, waited for until acknowledged or 0.5 s), then
        close the node. Idempotent; also run at interpreter exit."""
        if self._closed:
            return
        try:
            self._twist(0.0, 0.0)
            self.link.flush([self._cmd], timeout=0.5)
        except Exception as e:  # the exit path must go on whatever ROS says
            log.warning("ros2: the zero Twist at exit failed: %s: %s", type(e).__name__, e)
        finally:
            self._closed = True
            atexit.unregister(self.close)
            self.link.close()


def status_of(report: Any) -> dict[str, Any]:
    """The status message of one cycle: its owners, and per mutex the winner, its level,
    its margin over the runner-up (its level when alone), the rule and every level."""
    mutexes: dict[str, Any] = {}
    for m, a in sorted(report.auctions.items()):
        levels = {b.behavior: b.activation for b in a.bids}
        ranked = sorted(levels.values(), reverse=True)
        level = levels.get(a.winner) if a.winner is not None else None
        others = {b: lv for b, lv in levels.items() if b != a.winner}
        runner_up = max(others, key=lambda b: others[b]) if others else None
        margin = None
        if level is not None:
            margin = level - ranked[1] if len(ranked) > 1 else level
        mutexes[m] = {
            "winner": a.winner,
            "level": level,
            "margin": margin,
            "runner_up": runner_up,
            "reason": getattr(a.reason, "value", str(a.reason)),
            "levels": levels,
        }
    return {"cycle": report.cycle, "t": report.t, "owners": report.owners, "mutexes": mutexes}
