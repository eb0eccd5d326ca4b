"""The cycle's time decisions (``docs/faults.md``'s "phase deadline", lost messages
asked for again, the clock lost, the stop), driven with plain numbers for the time: no
event loop, no sleeps, no clock."""

from __future__ import annotations

import pytest

from distarch.runtime.layout import CycleMode, CycleSettings
from distarch.runtime.protocol import clock as C

LOCKSTEP = CycleSettings(mode=CycleMode.LOCKSTEP, step=0.1, phase_timeout=5.0)
REALTIME = CycleSettings(mode=CycleMode.REALTIME, period=0.2, deadline=0.5, phase_timeout=5.0)
NONE: frozenset[str] = frozenset()


def test_a_phase_is_complete_when_every_live_party_sent_or_said_it_has_none() -> None:
    w = C.PhaseWait(LOCKSTEP, {"nav", "nav2", "vision"}, now=0.0, deadline=None)
    assert not w.complete({"nav"}, dead=NONE, none=NONE)
    assert not w.complete({"nav"}, dead={"nav2"}, none=NONE)
    assert w.complete({"nav"}, dead={"nav2"}, none={"vision"})
    assert w.missing({"nav"}) == ("nav2", "vision")


def test_lockstep_waits_a_phase_timeout_asking_again_with_a_growing_interval() -> None:
    w = C.PhaseWait(LOCKSTEP, {"nav", "nav2"}, now=100.0, deadline=None)
    have = {"nav"}
    p = w.poll(100.05, have, NONE, NONE)
    assert p == C.Poll((), False, pytest.approx(0.05))  # not yet: wake at the first ask
    asks = []
    t = 100.0
    while True:
        t += 0.01
        p = w.poll(t, have, NONE, NONE)
        if p.ask:
            asks.append(round(t, 2))
            assert p.ask == ("nav2",)
        if p.expired:
            break
        assert p.wake_in <= C.RESEND_MAX + 1e-9
    # 0.1 s, then 0.2, 0.4, 0.8, then every second, up to the phase timeout.
    gaps = [round(b - a, 2) for a, b in zip([100.0, *asks], asks, strict=False)]
    assert gaps[:5] == [0.1, 0.2, 0.4, 0.8, 1.0] and set(gaps[5:]) == {1.0}
    assert t == pytest.approx(105.0, abs=0.011)  # the phase timeout ends it


def test_realtime_phase_deadlines_share_the_period() -> None:
    start = 10.0
    ds = [C.phase_deadline(REALTIME, start, stage) for stage in range(5)]
    # Requests get half the period; the later stages share the rest; done ends at 98 %.
    assert ds == pytest.approx([10.1, 10.125, 10.15, 10.175, 10.196])
    assert C.phase_deadline(LOCKSTEP, start, 0) is None


def test_a_realtime_wait_ends_at_its_deadline_and_the_late_party_is_missed() -> None:
    deadline = C.phase_deadline(REALTIME, 0.0, 0)
    w = C.PhaseWait(REALTIME, {"nav"}, now=0.0, deadline=deadline)
    p = w.poll(0.05, set(), NONE, NONE)
    assert not p.expired and p.wake_in == pytest.approx(0.05)  # the deadline comes first
    assert w.poll(0.1, set(), NONE, NONE).expired
    assert w.missing(set()) == ("nav",)


def test_the_tick_wait_runs_every_cycle_in_lockstep_and_skips_in_realtime() -> None:
    lock = C.TickWait(LOCKSTEP, "robot", 4, now=0.0)
    assert lock.ready([2, 3]) is None
    assert lock.ready([3, 4, 5, 6]) == (4, 0)
    rt = C.TickWait(REALTIME, "robot", 4, now=0.0)
    assert rt.ready([4, 5, 6]) == (6, 2)  # fell behind: the newest, 2 skipped


def test_the_tick_is_asked_for_unless_the_clock_is_gone_and_the_wait_gives_up() -> None:
    w = C.TickWait(LOCKSTEP, "robot", 0, now=0.0)
    assert w.poll(0.1, clock_dead=False).ask == ("robot",)
    p = w.poll(0.15, clock_dead=True)
    assert p.ask == () and p.wake_in <= C.TickWait.CLOCK_GONE_POLL
    # Long past the time to ask, the clock still gone: a poll's wait, never a spin.
    gone = [w.poll(t, clock_dead=True).wake_in for t in (3.0, 3.0, 3.1)]
    assert gone == [C.TickWait.CLOCK_GONE_POLL] * 3
    assert not w.poll(14.9, clock_dead=False).expired
    assert w.poll(15.0, clock_dead=False).expired  # three phase timeouts
    manual = C.TickWait(CycleSettings(manual=True), "robot", 0, now=0.0)
    assert not manual.poll(1e6, clock_dead=False).expired  # stepped by hand: no limit


def test_ticks_are_due_on_the_period_in_realtime_at_once_in_lockstep() -> None:
    assert C.tick_due(REALTIME, 50.0, 3) == pytest.approx(50.6)
    assert C.tick_due(LOCKSTEP, 50.0, 3) is None
    assert C.tick_time(LOCKSTEP, 7) == pytest.approx(0.7)
    assert C.tick_time(REALTIME, 7) == pytest.approx(1.4)


def test_the_run_stops_when_goals_are_met_or_at_the_cycle_limit() -> None:
    s = CycleSettings(max_cycles=10, until_goals_met=True)
    assert C.stop_reason(s, 3, [], True, False) == ("all goals met", False)
    assert C.stop_reason(s, 3, [], True, True) == (None, False)  # an added goal waits
    assert C.stop_reason(s, 3, [], False, False) == (None, False)  # no goals at all
    assert C.stop_reason(s, 3, ["visit"], True, False) == (None, False)
    assert C.stop_reason(s, 9, ["visit"], True, False) == (
        "cycle limit 10 reached with goals unmet: visit",
        True,
    )
    never = CycleSettings(max_cycles=None, until_goals_met=False)
    assert C.stop_reason(never, 10**6, [], True, False) == (None, False)
