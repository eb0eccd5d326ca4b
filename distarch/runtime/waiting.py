"""The waits of a host: a phase's messages, the next tick, the start-up hellos.

Each wait asks a pure object of :mod:`.protocol.clock` (or :mod:`.protocol.members`)
whether it is over, whom to ask again and when to look next, and then only waits for
a message of the kind (the :class:`.endpoint.Endpoint`'s event) or that instant.

In lockstep mode every wait is for all parties (a silent party past
``phase_timeout`` is left out, and the clock declares it gone); in realtime mode each
wait ends at a deadline, and a party that missed it is left out of that cycle and
counted.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import TypeVar, cast

from distarch.auction import AuctionResult
from distarch.commands import Command, Rejection
from distarch.errors import DistarchError

from . import messages as M
from .endpoint import Endpoint
from .layout import CycleMode
from .protocol.clock import PhaseWait, TickWait, phase_deadline
from .protocol.members import admitted, told_anew

__all__ = ["Cycle", "HostFailure", "collect", "gather", "next_tick", "startup"]

log = logging.getLogger("distarch.host")

_T = TypeVar("_T", bound=M._Base)


class HostFailure(DistarchError):
    """The run cannot go on (a silent host in lockstep, a start-up that never completed)."""


@dataclass
class Cycle:
    """The state of one cycle on this host, phase to phase (what the roles share)."""

    n: int
    t: float
    start: float
    tick: M.Tick
    readings: dict[str, object] = field(default_factory=dict)
    missed: dict[str, tuple[str, ...]] = field(default_factory=dict)
    requests: dict[str, M.Requests] = field(default_factory=dict)
    winners: dict[str, str | None] = field(default_factory=dict)
    auctions: dict[str, AuctionResult] = field(default_factory=dict)
    applied: dict[str, Command] = field(default_factory=dict)
    rejected: list[Rejection] = field(default_factory=list)
    applied_elsewhere: dict[str, str] = field(default_factory=dict)
    act_faults: dict[str, list[M.FaultMsg]] = field(default_factory=dict)
    """By behavior host, the cycle's faults its commands carried (the paper's order)."""


async def gather(
    ep: Endpoint, kind: str, cycle: int, senders: Iterable[str], deadline: float | None
) -> tuple[dict[str, M.Message], tuple[str, ...]]:
    """Wait for ``kind`` messages of ``cycle`` from every one of ``senders``.

    ``deadline`` (a ``time.monotonic()`` instant) bounds the wait in realtime
    mode; in lockstep, the phase timeout does and its expiry fails the run.
    Returns the messages and the senders that missed.
    """
    members = ep.mem.members
    dead = ep.mem.dead
    want = {h for h in senders if not members or h in members}
    ep.waiting = (kind, cycle, want)
    none = ep.resends.none_of(kind, cycle)
    check_clock(ep)
    have = _current(ep, kind, cycle, members)
    if not (want - dead - none <= have.keys()) and ep.stop_msg is None:
        have = await _wait_phase(ep, kind, cycle, want, deadline, none)
    missing = tuple(sorted(want - have.keys()))
    if missing and ep.stop_msg is None:
        lockstep = ep.layout.cycle.mode is CycleMode.LOCKSTEP
        # Lockstep: a host silent for a whole phase timeout (or whose token went)
        # is left out like a late one in realtime; the clock then declares it gone.
        for h in missing:
            ep.missed[f"{kind}:{h}"] += 1
        if lockstep:
            log.warning(
                "host %s: no %s of cycle %d from %s (%s)",
                ep.name,
                kind,
                cycle,
                ", ".join(missing),
                "gone" if set(missing) <= dead else "timed out",
            )
    return {h: m for h, m in have.items() if h in want}, missing


async def _wait_phase(
    ep: Endpoint, kind: str, cycle: int, want: set[str], deadline: float | None, none: set[str]
) -> dict[str, M.Message]:
    """:func:`gather`'s wait, once the phase is not complete on arrival: until it is,
    or the stop, or its end (lockstep: the phase timeout; realtime: ``deadline``);
    the messages of the phase it has then."""
    members = ep.mem.members
    dead = ep.mem.dead
    event = ep.event(kind)
    # When the phase is complete, whom to ask again (a message lost on the way: a
    # congested or cut link drops rather than blocks) and when it is over: the
    # protocol's decisions; this loop only waits for a message or that instant.
    wait = PhaseWait(ep.layout.cycle, want, time.monotonic(), deadline)
    try:
        while True:
            check_clock(ep)
            have = _current(ep, kind, cycle, members)
            if wait.complete(have.keys(), dead, none) or ep.stop_msg is not None:
                return have
            event.clear()
            poll = wait.poll(time.monotonic(), have.keys(), dead, none)
            if poll.ask:
                ep.ask_again(kind, cycle, poll.ask)
            if poll.expired:
                return _current(ep, kind, cycle, members)
            # Woken by the last of them only (or by anything else that may end the
            # wait: a host gone, a "none", the stop), not by each message that comes.
            ep.awaiting(kind, cycle, want - dead - none - have.keys())
            await wait_kind(ep, kind, event, poll.wake_in)
    finally:
        ep.awaiting(kind, cycle, None)


def _current(
    ep: Endpoint, kind: str, cycle: int, members: Mapping[str, int]
) -> dict[str, M.Message]:
    """The messages of ``cycle`` from members of their current epoch."""
    return cast(dict[str, M.Message], ep.box.current(kind, cycle, members))


def check_clock(ep: Endpoint) -> None:
    """Fail once the clock has been gone for a phase timeout.

    Not at once: a host that was itself frozen, or cut off, sees every other
    token go when its links expire, and the clock's comes back when the links do.
    """
    mem = ep.mem
    # No host dead (the usual case): no clock to read (25 calls a cycle).
    if mem.dead_since and mem.clock_lost(time.monotonic()):
        raise HostFailure(f"host {ep.name}: the clock host {ep.layout.clock!r} is gone")


async def collect(
    ep: Endpoint, cyc: Cycle, kind: str, senders: Iterable[str], stage: int, cls: type[_T]
) -> list[tuple[str, _T]]:
    """:func:`gather` for phase ``stage`` of ``cyc`` (realtime: until its deadline,
    :func:`.clock.phase_deadline`), recording misses in the cycle; messages in sender
    order."""
    deadline = phase_deadline(ep.layout.cycle, cyc.start, stage)
    got, miss = await gather(ep, kind, cyc.n, senders, deadline)
    if miss:
        cyc.missed[kind] = miss
    out: list[tuple[str, _T]] = []
    for h in sorted(got):
        msg = got[h]
        assert isinstance(msg, cls)
        out.append((h, msg))
    return out


async def next_tick(ep: Endpoint, n: int) -> int | None:
    """Non-clock hosts: the cycle to run next, from the ticks received.

    Lockstep runs every cycle; realtime skips to the newest tick when this host
    fell behind (the skipped cycles are counted as missed).
    """
    box = ep.box
    event = ep.event("tick")
    wait = TickWait(ep.layout.cycle, ep.layout.clock, n, time.monotonic())
    ep.waiting = f"tick {n}"
    while ep.stop_msg is None:
        check_clock(ep)
        got = wait.ready(box.cycles("tick"))
        if got is not None:
            cycle, skipped = got
            if skipped:
                ep.missed["tick:behind"] += skipped
                box.drop("tick", cycle)
            return cycle
        event.clear()
        # The tick may have been lost (a congested link drops): asked for again.
        poll = wait.poll(time.monotonic(), ep.mem.clock_dead())
        if poll.ask:
            ep.ask_again("tick", n, poll.ask)
        if poll.expired:
            raise HostFailure(
                f"host {ep.name}: no tick from clock {ep.layout.clock!r} for"
                f" {wait.patience} s (after cycle {n - 1})"
            )
        await wait_kind(ep, "tick", event, poll.wake_in)
    return None


async def startup(ep: Endpoint) -> int:
    """Hello exchange; returns the first cycle this host takes part in.

    Hearing a host's hello means its subscribers were declared before it (a
    session's declarations travel in order), so publications to it are not
    lost. At the start the clock waits until every host reports having heard
    its whole audience (:meth:`Layout.audience`): behavior hosts need not hear
    each other, so they may all connect to one listening host only. A host
    that joins later (restarted, or declared gone and back) keeps saying hello
    until a tick lists it, with this epoch, among the members.
    """
    ep.hello_changed = changed = asyncio.Event()
    mem = ep.mem
    settings = ep.layout.cycle
    deadline = time.monotonic() + settings.startup_timeout
    delay = 0.01
    ep.waiting = "start-up (hellos)"
    while ep.stop_msg is None:
        ep.send(M.Hello(**ep.head(), heard=mem.heard_by_me()))
        if ep.is_clock and mem.everyone_hears_their_audience():
            mem.first_members(ep.epoch)
            return 0
        if not ep.is_clock:
            first = _admitted(ep)
            if first is not None:
                return first
            if _told_anew(ep):
                ep.new_epoch()
                log.warning("host %s: declared gone; rejoining as a new epoch", ep.name)
                continue
            check_clock(ep)
        if time.monotonic() > deadline:
            raise HostFailure(
                f"host {ep.name}: start-up timed out after"
                f" {settings.startup_timeout} s; {mem.startup_problem()}."
                " Check the Zenoh listen/connect endpoints"
            )
        changed.clear()
        await wait_for(changed, delay)
        delay = min(delay * 2, 0.2)
    return 0


def _told_anew(ep: Endpoint) -> bool:
    """Whether the newest tick tells this host (this epoch) to rejoin anew."""
    box = ep.box
    cycles = box.cycles("tick")
    tick = box.of("tick", cycles[-1]).get(ep.layout.clock) if cycles else None
    return told_anew(tick.anew if isinstance(tick, M.Tick) else None, ep.name, ep.epoch)


def _admitted(ep: Endpoint) -> int | None:
    """The first received tick that lists this host (this epoch) as a member."""
    box = ep.box
    clock = ep.layout.clock
    ticks = [(c, box.of("tick", c).get(clock)) for c in box.cycles("tick")]
    first = admitted(((c, t.members) for c, t in ticks if isinstance(t, M.Tick)), ep.name, ep.epoch)
    if first is not None:
        box.drop("tick", first)
    return first


async def wait_kind(ep: Endpoint, kind: str, event: asyncio.Event, timeout: float | None) -> None:
    """Wait for a message of ``kind`` (``event``), at most ``timeout`` seconds.

    Over a transport that takes its messages on this thread (:attr:`Endpoint.block`),
    block on that kind's channel, and give the loop a turn (liveliness, signals,
    other tasks) if no message came; the caller looks again whatever woke it.
    """
    block = ep.block
    key = ep.kind_keys.get(kind)
    if block is None or key is None or event.is_set():
        await wait_for(event, timeout)
        return
    cap = ep.block_cap
    if cap is not None:
        timeout = cap if timeout is None else min(timeout, cap)
    if not block(key, timeout):
        # Woken by no message (its deadline, a host gone): the loop's turn, for the
        # liveliness handlers, signals and the other kinds' messages.
        await asyncio.sleep(0)


async def wait_for(event: asyncio.Event, timeout: float | None) -> None:
    """Wait for ``event`` at most ``timeout`` seconds, without a task per wait.

    ``asyncio.wait_for`` wraps the wait in a new task every call; on the cycle's hot
    path a timer handle that wakes the event is cheaper.
    """
    if timeout is None:
        await event.wait()
        return
    handle = asyncio.get_running_loop().call_later(timeout, event.set)
    try:
        await event.wait()
    finally:
        handle.cancel()
