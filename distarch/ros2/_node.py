"""The one module of distarch that imports rclpy: a ROS 2 node on a thread of its own.

:class:`RosLink` owns an rclpy context (its own, never the global one), one node and a
single-threaded executor spinning on a daemon thread. A subscription's callback runs
on that thread and does one thing: it hands the message, with its arrival time, to the
host's event loop (``loop.call_soon_threadsafe``). Everything else (converting,
storing, deciding) happens on the loop's thread, as Zenoh's samples do in the
runtime. Publishing is done from the loop's thread (rclpy's publishers may be used from
any thread).

rclpy's own signal handlers are not installed: the host's event loop owns SIGINT and
SIGTERM, and its way out (a cancelled run, then :meth:`RosLink.close`) is what stops
the robot.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, ShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .params import QoSSpec

__all__ = ["MessageTypes", "RosLink", "qos_profile"]

log = logging.getLogger(__name__)

#: Called on the event loop's thread: (subscription name, message, time.monotonic()).
Handler = Callable[[str, Any, float], None]


class MessageTypes:
    """The message classes distarch uses, imported on first need."""

    def __init__(self) -> None:
        from geometry_msgs.msg import Twist, TwistStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import LaserScan
        from std_msgs.msg import Float64MultiArray, String

        self.Twist: Any = Twist
        self.TwistStamped: Any = TwistStamped
        self.Odometry: Any = Odometry
        self.LaserScan: Any = LaserScan
        self.Float64MultiArray: Any = Float64MultiArray
        self.String: Any = String


def qos_profile(spec: QoSSpec) -> QoSProfile:
    """The rclpy profile of a deployment's QoS settings (history: keep last ``depth``)."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=spec.depth,
        reliability=(
            ReliabilityPolicy.RELIABLE
            if spec.reliability == "reliable"
            else ReliabilityPolicy.BEST_EFFORT
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL
            if spec.durability == "transient_local"
            else DurabilityPolicy.VOLATILE
        ),
    )


class RosLink:
    """A node of its own context, spinning on its own thread.

    Build it on the event loop's thread; ``handler`` is called there for every message
    of every subscription made with :meth:`subscribe`.
    """

    def __init__(
        self,
        node_name: str,
        namespace: str,
        domain_id: int | None,
        loop: asyncio.AbstractEventLoop,
        handler: Handler,
    ) -> None:
        self.loop = loop
        self.handler = handler
        self.types = MessageTypes()
        self.context = Context()
        rclpy.init(
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        try:
            self.node = rclpy.create_node(
                node_name,
                namespace=namespace or None,
                context=self.context,
                enable_rosout=False,
                start_parameter_services=False,
            )
        except Exception:
            rclpy.try_shutdown(context=self.context)
            raise
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread: threading.Thread | None = None
        self._closed = False

    # -- set-up (before start) ---------------------------------------------------------
    def subscribe(self, name: str, msg_type: Any, topic: str, qos: QoSSpec) -> None:
        """Hand every message of ``topic`` to the loop as ``handler(name, msg, t)``."""

        def on_message(msg: Any) -> None:
            # On the executor's thread: the arrival time, and over to the loop. Nothing
            # else (a slow callback here would delay every other topic's messages).
            # RuntimeError: the loop is closed, the host is on its way out.
            with contextlib.suppress(RuntimeError):
                self.loop.call_soon_threadsafe(self.handler, name, msg, time.monotonic())

        self.node.create_subscription(msg_type, topic, on_message, qos_profile(qos))

    def publisher(self, msg_type: Any, topic: str, qos: QoSSpec) -> Any:
        """A publisher of ``topic`` (use it from the loop's thread)."""
        return self.node.create_publisher(msg_type, topic, qos_profile(qos))

    def resolve(self, topic: str) -> str:
        """The full name of ``topic`` in the node's namespace."""
        full: str = self.node.resolve_topic_name(topic)
        return full

    def start(self) -> None:
        """Start spinning the executor on its own (daemon) thread."""
        self._thread = threading.Thread(target=self._spin, name="rclpy-executor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        # close() shuts the context or the executor down: then spin() ends or raises.
        with contextlib.suppress(ExternalShutdownException, ShutdownException):
            self.executor.spin()

    # -- the way out -------------------------------------------------------------------
    def flush(self, publishers: Sequence[Any], timeout: float) -> None:
        """Wait (at most ``timeout`` s) until reliable subscribers have every message
        published so far: the last words (a zero Twist) must leave before the exit."""
        for pub in publishers:
            with contextlib.suppress(Exception):  # best effort: a publisher without acks
                pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))

    def close(self) -> None:
        """Stop the executor, destroy the node and shut the context down (idempotent)."""
        if self._closed:
            return
        self._closed = True
        with contextlib.suppress(Exception):
            self.executor.shutdown(timeout_sec=1.0)
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
