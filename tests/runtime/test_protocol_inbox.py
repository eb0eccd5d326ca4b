"""The inbox's decisions, driven with scripted messages and a number for the time: no
event loop, no transport, no clock."""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from distarch.runtime.protocol.inbox import AGAIN, Inbox


@dataclass(frozen=True)
class Msg:
    kind: str
    host: str
    epoch: int
    cycle: int


def tick(cycle: int, epoch: int = 7) -> Msg:
    return Msg("tick", "robot", epoch, cycle)


def test_a_message_is_filed_once_and_a_copy_is_not_a_refusal() -> None:
    box = Inbox()
    m = Msg("requests", "nav", 1, 0)
    assert box.file(m, 100, 42) is None
    assert box.of("requests", 0) == {"nav": m}
    assert box.file(m, 100, 42) == AGAIN  # sent again on request: ignored quietly
    other = Msg("requests", "nav", 1, 0)
    assert box.file(other, 100, 43) == "conflict"  # same sender, cycle, epoch: new bytes
    assert box.of("requests", 0)["nav"] is m  # the first stays


def test_past_cycles_are_stale_and_future_ones_beyond_the_window_refused() -> None:
    box = Inbox(window=2)
    box.tick_taken(5, now=0.0)
    box.close(4)
    assert box.file(Msg("awards", "robot", 7, 4), 10, 1) == "stale"
    assert box.file(Msg("awards", "robot", 7, 7), 10, 1) is None  # newest tick 5 + 2
    assert box.file(Msg("awards", "robot", 7, 8), 10, 2) == "future"
    box.tick_taken(6, now=0.1)
    assert box.file(Msg("awards", "robot", 7, 8), 10, 2) is None  # the window moved


def test_the_clock_epoch_is_pinned_by_its_first_word() -> None:
    box = Inbox()
    assert box.clock_heard(7) is None
    assert box.clock_heard(7) is None
    assert box.clock_heard(8) == "epoch"
    assert box.check_tick(8, 0, now=0.0) == "epoch"
    assert box.check_tick(7, 0, now=0.0) is None


def test_a_tick_cannot_jump_further_than_time_allows() -> None:
    box = Inbox(window=2, min_cycle=0.01)
    assert box.check_tick(7, 100, now=5.0) is None  # the first tick a host hears: any cycle
    box.tick_taken(100, now=5.0)
    assert box.check_tick(7, 102, now=5.0) is None
    assert box.check_tick(7, 103, now=5.0) == "tick"
    # After a cut of a second, up to a hundred cycles (one per min_cycle) have passed.
    assert box.check_tick(7, 202, now=6.0) is None
    assert box.check_tick(7, 10**9, now=6.0) == "tick"


def test_what_one_sender_may_leave_waiting_is_bounded() -> None:
    box = Inbox(window=1000, max_messages=3, max_bytes=1000)
    kinds = ["requests", "scores", "commands", "sense"]
    assert [box.file(Msg(k, "nav", 1, 1), 10, i) for i, k in enumerate(kinds)] == [
        None, None, None, "budget"
    ]  # fmt: skip
    assert box.held("nav") == (3, 30)
    assert box.file(Msg("requests", "nav2", 1, 1), 999, 0) is None  # others are not held back
    assert box.file(Msg("scores", "nav2", 1, 1), 2, 0) == "budget"  # bytes
    box.close(1)
    assert box.held("nav") == (0, 0) and box.held("nav2") == (0, 0)
    assert box.file(Msg("requests", "nav", 1, 2), 10, 0) is None


def test_a_newer_epoch_replaces_an_old_one_unless_the_old_is_the_member() -> None:
    box = Inbox(window=5)
    old = Msg("requests", "nav", 1, 3)
    new = Msg("requests", "nav", 2, 3)
    assert box.file(old, 10, 1) is None
    assert box.file(new, 10, 2, member_epoch=2) == "replaced"
    assert box.of("requests", 3) == {"nav": new}
    assert box.file(old, 10, 1, member_epoch=2) == "epoch"  # the member's stays
    assert box.held("nav") == (1, 10)


def test_closing_a_cycle_returns_its_messages_and_forgets_the_older() -> None:
    box = Inbox(window=10)
    for c in range(4):
        box.file(Msg("requests", "nav", 1, c), 10, c)
    last = box.close(2)
    assert [m.cycle for m in last] == [2]
    assert box.cycles("requests") == [3]
    assert box.floor == 2 and box.held("nav") == (1, 10)
    box.drop("requests", 4)
    assert box.cycles("requests") == [] and box.held("nav") == (0, 0)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(["requests", "awards", "commands", "tick"]),
            st.sampled_from(["nav", "nav2", "robot"]),
            st.integers(0, 3),
            st.integers(-2, 12),
            st.integers(1, 400),
            st.integers(0, 3),
        ),
        max_size=60,
    ),
    st.integers(0, 10),
)
def test_held_counts_always_match_what_is_filed(events: list, close_at: int) -> None:  # type: ignore[type-arg]
    """Whatever arrives, a sender's held count and bytes are what the inbox keeps, and
    never above the bounds."""
    box = Inbox(window=3, max_messages=5, max_bytes=1000)
    for i, (kind, host, epoch, cycle, size, digest) in enumerate(events):
        if i == len(events) // 2:
            box.close(close_at)
        if kind == "tick":
            box.tick_taken(cycle, now=float(i))
        box.file(Msg(kind, host, epoch, cycle), size, digest)
        for h in ("nav", "nav2", "robot"):
            kept = [
                f
                for k in ("requests", "awards", "commands", "tick")
                for c in box.cycles(k)
                for hh, f in box._by[k][c].items()
                if hh == h
            ]
            assert box.held(h) == (len(kept), sum(f.size for f in kept))
            assert len(kept) <= 5 and sum(f.size for f in kept) <= 1000
            assert all(c > box.floor for k in ("requests",) for c in box.cycles(k))
