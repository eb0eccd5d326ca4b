"""Semantics of the in-memory transport twin."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator

import pytest
import pytest_asyncio

from distarch.runtime import keys
from distarch.runtime.memory import MemoryBus, MemoryTransport
from distarch.runtime.transport import (
    Transport,
    TransportClosedError,
    TransportStatistics,
    wait_for_tokens,
)


@pytest_asyncio.fixture
async def pair() -> AsyncIterator[tuple[MemoryBus, MemoryTransport, MemoryTransport]]:
    bus = MemoryBus()
    a, b = bus.transport("a"), bus.transport("b")
    await a.start()
    await b.start()
    try:
        yield bus, a, b
    finally:
        await a.close()
        await b.close()


def test_memory_transport_satisfies_the_protocol() -> None:
    t: Transport = MemoryBus().transport("x")
    assert t.name == "x"


@pytest.mark.asyncio
async def test_publish_is_asynchronous_and_ordered(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    got: list[tuple[str, bytes]] = []
    b.subscribe("x/*", lambda k, p: got.append((k, p)))
    for i in range(100):
        a.publish("x/y", str(i).encode())
    assert got == []  # never delivered inside publish
    await bus.settled()
    assert got == [("x/y", str(i).encode()) for i in range(100)]


@pytest.mark.asyncio
async def test_matching_and_own_delivery(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    got_a: list[str] = []
    got_b: list[str] = []
    a.subscribe("r/**", lambda k, p: got_a.append(k))
    b.subscribe("r/*/z", lambda k, p: got_b.append(k))
    for k in ["r", "r/q/z", "r/q/w", "s/q/z"]:
        a.publish(k, b"")
    await bus.settled()
    assert got_a == ["r", "r/q/z", "r/q/w"]  # own publications too, as Zenoh
    assert got_b == ["r/q/z"]


@pytest.mark.asyncio
async def test_routing_is_decided_at_publish_and_close_stops_delivery(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    early: list[bytes] = []
    a.publish("k", b"before")
    b.subscribe("k", lambda k, p: early.append(p))  # declared after the publish
    late: list[bytes] = []
    sub = b.subscribe("k", lambda k, p: late.append(p))
    a.publish("k", b"after")
    sub.close()  # closed before the loop delivers: must not be called
    sub.close()
    await bus.settled()
    assert early == [b"after"]
    assert late == []
    assert b.statistics().dropped == 1


@pytest.mark.asyncio
async def test_payload_is_copied(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    got: list[bytes] = []
    b.subscribe("k", lambda k, p: got.append(p))
    buf = bytearray(b"abc")
    a.publish("k", buf)  # type: ignore[arg-type]  # robustness against callers
    buf[0] = ord("X")
    await bus.settled()
    assert got == [b"abc"]


@pytest.mark.asyncio
async def test_liveliness_history_put_delete_and_kill(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    ta = a.declare_token(keys.host_token("d", "a"))
    events: list[tuple[str, bool]] = []
    b.watch_liveliness(keys.host_tokens("d"), lambda k, alive: events.append((k, alive)))
    await bus.settled()
    assert events == [(keys.host_token("d", "a"), True)]  # history
    c = bus.transport("c")
    await c.start()
    c.declare_token(keys.host_token("d", "c"))
    c.declare_token(keys.host_token("other", "c"))  # not watched
    await bus.settled()
    assert events[-1] == (keys.host_token("d", "c"), True)
    bus.kill(c)
    await bus.settled()
    assert events[-1] == (keys.host_token("d", "c"), False)
    assert c.killed
    c.publish("k", b"ignored")  # a dead process's publications reach nobody
    await c.close()
    ta.undeclare()
    ta.undeclare()
    await bus.settled()
    assert events[-1] == (keys.host_token("d", "a"), False)
    assert bus.alive_tokens() == frozenset()


@pytest.mark.asyncio
async def test_killed_transport_handlers_never_run(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    got: list[bytes] = []
    b.subscribe("k", lambda k, p: got.append(p))
    a.publish("k", b"in flight")
    bus.kill(b)
    await bus.settled()
    assert got == []


@pytest.mark.asyncio
async def test_duplicate_tokens_count_once(
    pair: tuple[MemoryBus, MemoryTransport, MemoryTransport],
) -> None:
    bus, a, b = pair
    events: list[bool] = []
    a.watch_liveliness("t/*", lambda k, alive: events.append(alive))
    t1 = a.declare_token("t/x")
    t2 = b.declare_token("t/x")
    t1.undeclare()
    await bus.settled()
    assert events == [True]
    t2.undeclare()
    await bus.settled()
    assert events == [True, False]


@pytest.mark.asyncio
async def test_close_withdraws_tokens_and_is_idempotent() -> None:
    bus = MemoryBus()
    a, b = bus.transport("a"), bus.transport("b")
    await a.start()
    await b.start()
    events: list[bool] = []
    a.watch_liveliness("t/b", lambda k, alive: events.append(alive))
    b.declare_token("t/b")
    await b.close()
    await b.close()
    await bus.settled()
    assert events == [True, False]
    with pytest.raises(TransportClosedError):
        b.publish("k", b"")
    with pytest.raises(TransportClosedError):
        await b.start()
    await a.close()


@pytest.mark.asyncio
async def test_not_started_transport_refuses_work() -> None:
    t = MemoryBus().transport()
    with pytest.raises(TransportClosedError):
        t.publish("k", b"")
    with pytest.raises(TransportClosedError):
        t.subscribe("k", lambda k, p: None)


@pytest.mark.asyncio
async def test_handler_errors_are_counted_and_reported() -> None:
    bus = MemoryBus()
    errors: list[BaseException] = []
    a = bus.transport("a", on_handler_error=errors.append)
    await a.start()
    got: list[bytes] = []

    def bad(key: str, payload: bytes) -> None:
        raise ValueError(payload)

    a.subscribe("k", bad)
    a.subscribe("k", lambda k, p: got.append(p))
    a.publish("k", b"1")
    a.publish("k", b"2")
    await bus.settled()
    assert got == [b"1", b"2"]  # one bad handler does not stop the others
    assert [str(e) for e in errors] == ["b'1'", "b'2'"]
    s = a.statistics()
    assert isinstance(s, TransportStatistics)
    assert (s.published, s.delivered, s.handler_errors, s.subscriptions) == (2, 4, 2, 2)
    await a.close()
    assert a.statistics().subscriptions == 0


@pytest.mark.asyncio
async def test_wait_for_tokens() -> None:
    bus = MemoryBus()
    a, b = bus.transport("a"), bus.transport("b")
    await a.start()
    await b.start()
    names = [keys.host_token("d", h) for h in ("b1", "b2")]
    waiter = asyncio.create_task(wait_for_tokens(a, keys.host_tokens("d"), names, timeout=1.0))
    await bus.settled()
    assert not waiter.done()
    b.declare_token(names[0])
    await bus.settled()
    assert not waiter.done()
    b.declare_token(names[1])
    await asyncio.wait_for(waiter, 1.0)
    assert a.statistics().subscriptions == 0  # the watch is closed afterwards
    with pytest.raises(TimeoutError, match="d/host/zz"):
        await wait_for_tokens(a, keys.host_tokens("d"), [keys.host_token("d", "zz")], 0.01)
    with pytest.raises(ValueError, match="does not match"):
        await wait_for_tokens(a, keys.host_tokens("d"), ["elsewhere"], 0.01)
    await wait_for_tokens(a, keys.host_tokens("d"), [], 0.01)
    await a.close()
    await b.close()
