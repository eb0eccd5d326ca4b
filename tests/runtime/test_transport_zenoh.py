"""The Zenoh transport between two sessions of this process (explicit loopback
endpoints, multicast scouting off)."""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import AsyncIterator

import pytest
import pytest_asyncio

from distarch.runtime import keys, zenoh_receive
from distarch.runtime.ports import free_tcp_port, loopback_endpoint
from distarch.runtime.transport import Transport, TransportClosedError, wait_for_tokens
from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport, build_config

T = 5.0  # generous timeout for anything awaited; normally milliseconds


async def _pair(batch: bool, receive: str = "loop") -> tuple[ZenohTransport, ZenohTransport]:
    ep = loopback_endpoint()
    a = ZenohTransport(ZenohSettings(listen=(ep,), batch=batch, receive=receive), name="a")  # type: ignore[arg-type]
    b = ZenohTransport(ZenohSettings(connect=(ep,), batch=batch, receive=receive), name="b")  # type: ignore[arg-type]
    await a.start()
    await b.start()
    return a, b


@pytest_asyncio.fixture(
    params=[(True, "loop"), (False, "loop"), (True, "channels")],
    ids=["batch", "nobatch", "channels"],
)
async def pair(request: pytest.FixtureRequest) -> AsyncIterator[tuple[ZenohTransport, ...]]:
    a, b = await _pair(*request.param)
    try:
        yield a, b
    finally:
        await b.close()
        await a.close()


async def _ready(watcher: Transport, other: Transport, name: str) -> None:
    """*other* declares a token; wait until *watcher* sees it (readiness rule)."""
    other.declare_token(keys.host_token("t", name))
    await wait_for_tokens(watcher, keys.host_tokens("t"), [keys.host_token("t", name)], T)


def test_config_builder_is_explicit() -> None:
    s = ZenohSettings(
        mode="client",
        connect=("tcp/127.0.0.1:7000",),
        lease_ms=500,
        namespace="ns",
        gossip=False,
        extra={"transport/link/rx/max_message_size": 100000},
    )
    c = build_config(s)
    assert json.loads(c.get_json("mode")) == "client"
    assert json.loads(c.get_json("listen/endpoints")) == []
    assert json.loads(c.get_json("connect/endpoints")) == ["tcp/127.0.0.1:7000"]
    assert json.loads(c.get_json("scouting/multicast/enabled")) is False
    assert json.loads(c.get_json("scouting/gossip/enabled")) is False
    assert json.loads(c.get_json("transport/link/tx/lease")) == 500
    assert json.loads(c.get_json("transport/link/tx/keep_alive")) == 4
    assert json.loads(c.get_json("namespace")) == "ns"
    assert json.loads(c.get_json("transport/link/rx/max_message_size")) == 100000
    with pytest.raises(ValueError):
        ZenohSettings(mode="nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        ZenohSettings(lease_ms=0)


def test_ports() -> None:
    p = free_tcp_port()
    assert 0 < p < 65536
    assert loopback_endpoint(p) == f"tcp/127.0.0.1:{p}"
    with pytest.raises(ValueError):
        loopback_endpoint(70000)


@pytest.mark.asyncio
async def test_pubsub_both_ways_in_order_on_the_loop_thread(
    pair: tuple[ZenohTransport, ZenohTransport],
) -> None:
    a, b = pair
    n = 2000
    loop_thread = threading.get_ident()
    threads: set[int] = set()
    got_b: list[bytes] = []
    done_b = asyncio.get_running_loop().create_future()

    def on_b(key: str, payload: bytes) -> None:
        threads.add(threading.get_ident())
        assert key == "x/data"
        got_b.append(payload)
        if len(got_b) == n:
            done_b.set_result(None)

    b.subscribe("x/*", on_b)
    await _ready(a, b, "b")
    for i in range(n):
        a.publish("x/data", i.to_bytes(4, "big"))
    await asyncio.wait_for(done_b, T)
    assert got_b == [i.to_bytes(4, "big") for i in range(n)]  # reliable and ordered
    assert threads == {loop_thread}

    got_a: asyncio.Queue[tuple[str, bytes]] = asyncio.Queue()
    a.subscribe("y/**", lambda k, p: got_a.put_nowait((k, p)))
    await _ready(b, a, "a")
    b.publish("y/1/2", b"back")
    assert await asyncio.wait_for(got_a.get(), T) == ("y/1/2", b"back")

    sa, sb = a.statistics(), b.statistics()
    assert sa.published == n and sb.delivered == n
    assert sb.received >= n
    if b.blocks:
        # Taken by the pump task (nobody blocked): only the liveliness changes woke it.
        assert sb.loop_wakeups <= sb.liveliness_events
    elif b.settings.batch:
        assert sb.loop_wakeups < sb.received  # a burst was merged into fewer wake-ups
    else:
        assert sb.loop_wakeups == sb.received


@pytest.mark.asyncio
async def test_liveliness_history_put_delete(
    pair: tuple[ZenohTransport, ZenohTransport],
) -> None:
    a, b = pair
    tok = b.declare_token("live/b1")
    await _ready(a, b, "b")  # b1 is declared before and reaches a before this one
    events: asyncio.Queue[tuple[str, bool]] = asyncio.Queue()
    a.watch_liveliness("live/*", lambda k, alive: events.put_nowait((k, alive)))
    assert await asyncio.wait_for(events.get(), T) == ("live/b1", True)  # history
    b.declare_token("live/b2")
    assert await asyncio.wait_for(events.get(), T) == ("live/b2", True)
    tok.undeclare()
    tok.undeclare()
    assert await asyncio.wait_for(events.get(), T) == ("live/b1", False)
    await b.close()  # closing the session withdraws its remaining tokens
    assert await asyncio.wait_for(events.get(), T) == ("live/b2", False)


@pytest.mark.asyncio
async def test_put_right_after_token_is_delivered() -> None:
    """Measurement made a test: a fresh session declares its subscriber, then its
    token; the other side publishes *inside* the handler that reports the token.
    Every such put arrived (eclipse-zenoh/zenoh#495 concerns puts made before the
    subscriber's declaration has reached the publisher; the token, declared
    after the subscriber on the same link, cannot overtake it)."""
    ep = loopback_endpoint()
    a = ZenohTransport(ZenohSettings(listen=(ep,)), name="a")
    await a.start()
    try:
        rounds = 20
        for i in range(rounds):
            key, token = f"fresh/{i}/data", f"fresh/{i}/alive"
            a.watch_liveliness(token, lambda k, alive, key=key: alive and a.publish(key, b"hi"))
            c = ZenohTransport(ZenohSettings(connect=(ep,)), name=f"c{i}")
            await c.start()
            try:
                got = asyncio.get_running_loop().create_future()
                c.subscribe(key, lambda k, p, got=got: got.done() or got.set_result(p))
                c.declare_token(token)
                assert await asyncio.wait_for(got, T) == b"hi"
            finally:
                await c.close()
    finally:
        await a.close()


@pytest.mark.asyncio
@pytest.mark.parametrize("receive", ["loop", "channels"])
async def test_closed_subscription_and_transport(receive: str) -> None:
    a, b = await _pair(batch=True, receive=receive)
    try:
        got: list[bytes] = []
        sub = b.subscribe("k", lambda k, p: got.append(p))
        last: asyncio.Queue[bytes] = asyncio.Queue()
        b.subscribe("k", lambda k, p: last.put_nowait(p))
        await _ready(a, b, "b")
        a.publish("k", b"1")
        assert await asyncio.wait_for(last.get(), T) == b"1"
        sub.close()
        sub.close()
        a.publish("k", b"2")
        assert await asyncio.wait_for(last.get(), T) == b"2"
        assert got == [b"1"]
        assert b.statistics().subscriptions == 1  # (the watch made by _ready is closed)
        tok = b.declare_token("late/token")
    finally:
        await b.close()
        await b.close()
        await a.close()
    sub.close()
    tok.undeclare()  # after close: harmless, counters stay consistent
    assert (b.statistics().subscriptions, b.statistics().tokens) == (0, 0)
    with pytest.raises(TransportClosedError):
        a.publish("k", b"")
    with pytest.raises(TransportClosedError):
        await a.start()
    with pytest.raises(TransportClosedError):
        ZenohTransport().publish("k", b"")


@pytest.mark.asyncio
async def test_handler_error_is_reported_not_raised() -> None:
    ep = loopback_endpoint()
    errors: list[BaseException] = []
    a = ZenohTransport(ZenohSettings(listen=(ep,)), name="a", on_handler_error=errors.append)
    await a.start()
    try:
        ok: asyncio.Queue[bytes] = asyncio.Queue()

        def bad(key: str, payload: bytes) -> None:
            raise ValueError("boom")

        a.subscribe("k", bad)
        a.subscribe("k", lambda k, p: ok.put_nowait(p))
        a.publish("k", b"x")  # own publications are delivered locally
        assert await asyncio.wait_for(ok.get(), T) == b"x"
        assert [str(e) for e in errors] == ["boom"]
        assert a.statistics().handler_errors == 1
    finally:
        await a.close()


@pytest.mark.asyncio
async def test_invalid_keyexprs_are_refused_before_zenoh() -> None:
    a = ZenohTransport(ZenohSettings(), name="solo")
    await a.start()
    try:
        with pytest.raises(keys.InvalidKeyExprError):
            a.subscribe("a//b", lambda k, p: None)
        with pytest.raises(keys.InvalidKeyExprError):
            a.publish("a/$*", b"")
    finally:
        await a.close()


# -- receive="channels": the loop thread takes the messages itself ---------------------


async def _channels_pair() -> tuple[ZenohTransport, ZenohTransport]:
    a, b = await _pair(batch=True, receive="channels")
    assert a.blocks and b.blocks
    return a, b


def _in_thread(fn: object) -> threading.Thread:
    """Run *fn* on another thread (what a peer does while this thread blocks)."""
    t = threading.Thread(target=fn, daemon=True)  # type: ignore[arg-type]
    t.start()
    return t


@pytest.mark.asyncio
async def test_block_returns_once_the_message_is_handled(monkeypatch: pytest.MonkeyPatch) -> None:
    # A block that missed its message would hold the thread for a minute: the wait
    # for the join below would then fail.
    monkeypatch.setattr(zenoh_receive, "MAX_BLOCK", 60.0)
    a, b = await _channels_pair()
    try:
        got: list[tuple[str, bytes]] = []
        other: list[bytes] = []
        all_other = asyncio.Event()

        def on_other(key: str, payload: bytes) -> None:
            other.append(payload)
            if len(other) == 20:
                all_other.set()

        a.subscribe("phase/*", lambda k, p: got.append((k, p)))
        a.subscribe("other/*", on_other)
        await _ready(b, a, "a")
        session = b.session
        for i in range(20):
            got.clear()
            sender = _in_thread(
                lambda i=i: (
                    session.put("other/b", b"side %d" % i),
                    session.put("phase/b", b"msg %d" % i),
                )
            )
            took = False
            while not got:  # woken by the phase's message (or a wake-up), never stuck
                took = a.block("phase/*", None)
            sender.join(T)
            assert took  # it says it handed a message over
            assert got == [("phase/b", b"msg %d" % i)]
        # What came for another kind meanwhile is handed over by the pump task (the
        # loop's turn): in order, none lost.
        await asyncio.wait_for(all_other.wait(), T)
        assert other == [b"side %d" % i for i in range(20)]
    finally:
        await b.close()
        await a.close()


@pytest.mark.asyncio
async def test_block_without_message_ends_at_its_timeout() -> None:
    a, b = await _channels_pair()
    try:
        got: list[bytes] = []
        a.subscribe("quiet/*", got.append)
        t0 = asyncio.get_running_loop().time()
        assert a.block("quiet/*", 0.05) is False  # woken, no message
        assert asyncio.get_running_loop().time() - t0 >= 0.05  # the waker, not before
        assert got == []
        # A key nobody blocks on and a closed transport: nothing to wait for.
        a.block("never/subscribed", 10.0)
    finally:
        await b.close()
        await a.close()
    a.block("quiet/*", 10.0)


@pytest.mark.asyncio
async def test_a_short_block_ends_at_its_deadline_not_at_the_wakers_next_look(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # A realtime phase's deadline is a few milliseconds away: the waker must look at
    # the block's own deadline, not at its next periodic look (here an hour away, so
    # a block that waited for it would fail the wait below by far).
    monkeypatch.setattr(zenoh_receive, "MAX_BLOCK", 60.0)
    monkeypatch.setattr(zenoh_receive, "_WAKE_GRANULE", 3600.0)
    a, b = await _channels_pair()
    try:
        a.subscribe("quiet/*", lambda k, p: None)
        loop = asyncio.get_running_loop()
        # The first block starts the waker thread; later ones find it asleep (until
        # the granule) and must tell it of their sooner deadline.
        for timeout in (0.01, 0.005, 0.02, 0.0):
            t0 = loop.time()
            assert a.block("quiet/*", timeout) is False
            took = loop.time() - t0
            assert timeout <= took < 30.0
    finally:
        await b.close()
        await a.close()


@pytest.mark.asyncio
async def test_a_liveliness_change_ends_a_block(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(zenoh_receive, "MAX_BLOCK", 60.0)
    a, b = await _channels_pair()
    try:
        events: asyncio.Queue[tuple[str, bool]] = asyncio.Queue()
        a.subscribe("phase/*", lambda k, p: None)
        a.watch_liveliness("live/*", lambda k, alive: events.put_nowait((k, alive)))
        await _ready(b, a, "a")
        session = b.session
        tokens: list[object] = []
        t0 = asyncio.get_running_loop().time()
        _in_thread(lambda: tokens.append(session.liveliness().declare_token("live/x")))
        assert a.block("phase/*", None) is False  # only the token's news ends it
        assert asyncio.get_running_loop().time() - t0 < 30.0
        assert await asyncio.wait_for(events.get(), T) == ("live/x", True)
    finally:
        await b.close()
        await a.close()


@pytest.mark.asyncio
async def test_a_wake_up_key_carries_no_message_and_a_payload_on_it_is_delivered() -> None:
    a, b = await _channels_pair()
    try:
        got: asyncio.Queue[tuple[str, bytes]] = asyncio.Queue()
        a.subscribe("k/*", lambda k, p: got.put_nowait((k, p)))
        await _ready(b, a, "a")
        wake = "k/~wake"
        b.session.put(wake, b"")  # what the waker puts (from a peer here: the same)
        b.session.put(wake, b"not empty")  # a message like any other: for the host
        b.publish("k/b", b"after")
        assert await asyncio.wait_for(got.get(), T) == (wake, b"not empty")
        assert await asyncio.wait_for(got.get(), T) == ("k/b", b"after")
        assert got.empty()
    finally:
        await b.close()
        await a.close()
