"""The Foxglove WebSocket server of the live view (foxglove-sdk).

Every channel of a run record (:data:`~distarch.record.channels.CHANNELS`: the
record's own and the scene's) is advertised at once, with the record's schema
(``jsonschema``) and JSON messages, so that Foxglove or Lichtblick shows a live run
as it shows the run's record. The SDK's server speaks the Foxglove WebSocket protocol
under the subprotocol ``foxglove.sdk.v1`` (the SDK's name for ``foxglove.websocket.v1``,
the same protocol; a client that offers only the old name is refused by the SDK).

A client that subscribes late is sent, on that subscription and to it alone, what
the channel carried so far: the run's opening (``/meta``, the world) and the
channel's messages of the last ``history`` cycles, so that the path, the plots and the
owner timeline are whole. The server's own queue per client drops the oldest
messages of a client that does not keep up (``backlog``): a slow browser never holds
the viewer, let alone the robot.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Iterable
from typing import Any, cast

from distarch.errors import ConfigError
from distarch.record.channels import CHANNELS, Message, channel_schemas

__all__ = ["FoxgloveView", "foxglove_available"]


def foxglove_available() -> bool:
    """Whether the Foxglove SDK is installed (``pip install distarch[view]``)."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        return False
    return True


class FoxgloveView:
    """A Foxglove WebSocket server with a run record's channels.

    ``on_subscribe`` is called (on the SDK's thread) with a channel's topic each time a
    client subscribes to it. Raises :class:`~distarch.errors.ConfigError` when the SDK
    is missing, and the SDK's error when the port cannot be bound.
    """

    def __init__(
        self,
        *,
        host: str = "127.0.0.1",
        port: int = 8765,
        name: str = "distarch",
        history: int = 3000,
        backlog: int | None = None,
        on_subscribe: Callable[[str], None] | None = None,
    ) -> None:
        try:
            import foxglove
            from foxglove.websocket import Capability
        except ImportError:
            raise ConfigError(
                "the live view needs the Foxglove SDK: pip install 'distarch[view]'"
            ) from None
        self._lock = threading.Lock()
        self._opening: list[Message] = []
        self._history: deque[tuple[Message, ...]] = deque(maxlen=max(0, history))
        self._on_subscribe = on_subscribe
        self.cycles = 0
        """Cycles served since the server started (or since the last new run)."""
        self.subscriptions = 0
        """Channel subscriptions clients have made."""
        self._ctx = foxglove.Context()
        schemas = channel_schemas()
        self._channels: dict[str, Any] = {}
        for topic in CHANNELS:
            schema_name, data = schemas[topic]
            self._channels[topic] = foxglove.Channel(
                topic,
                message_encoding="json",
                schema=foxglove.Schema(name=schema_name, encoding="jsonschema", data=data),
                context=self._ctx,
            )
        # Each cycle logs about ten messages: room for the replayed history in the queue.
        queue = backlog if backlog is not None else max(1024, 16 * (history + 1))
        self._server = foxglove.start_server(
            name=name,
            host=host,
            port=port,
            context=self._ctx,
            capabilities=[Capability.Time],
            server_listener=cast(Any, _Listener(self)),
            message_backlog_size=queue,
        )

    @property
    def port(self) -> int:
        """The port the server listens on (the one asked for, or the free one given)."""
        port: int = self._server.port
        return port

    def opening(self, messages: Iterable[Message]) -> None:
        """The run's opening (``/meta``, the world): sent now and to every late client."""
        with self._lock:
            self._opening = list(messages)
            self._log(self._opening)

    def cycle(self, t: float, messages: Iterable[Message]) -> None:
        """One cycle's messages: to every subscribed client, and kept for late ones."""
        batch = tuple(messages)
        with self._lock:
            self._log(batch)
            self._history.append(batch)
            self.cycles += 1
        self._server.broadcast_time(max(0, round(t * 1e9)))

    def new_run(self) -> None:
        """The clock started a run again (its cycles began anew): clients reset."""
        with self._lock:
            self._history.clear()
            self.cycles = 0
            self._server.clear_session()
            self._log(self._opening)

    def stop(self) -> None:
        """Stop the server (idempotent)."""
        self._server.stop()

    def _log(self, messages: Iterable[Message], sink: int | None = None) -> None:
        channels = self._channels
        for topic, ns, data in messages:
            channels[topic].log(data, log_time=ns, sink_id=sink)

    def _replay(self, client: int, topic: str) -> None:
        # The SDK's thread: what ``topic`` carried so far, to this client only.
        with self._lock:
            self.subscriptions += 1
            old = [m for m in self._opening if m[0] == topic]
            for batch in self._history:
                old += [m for m in batch if m[0] == topic]
            self._log(old, sink=client)
        if self._on_subscribe is not None:
            self._on_subscribe(topic)


class _Listener:
    """The SDK's server listener: a subscription gets the channel's story so far."""

    def __init__(self, view: FoxgloveView) -> None:
        self._view = view

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._view._replay(int(client.id), str(channel.topic))

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None
