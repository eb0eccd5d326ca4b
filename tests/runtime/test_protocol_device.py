"""A device host's decisions (the fault table's stale awards and the watchdog's safe
state), driven with scripted commands and plain numbers for the time."""

from __future__ import annotations

from distarch.runtime.layout import CycleMode, CycleSettings
from distarch.runtime.protocol.device import Watchdog, candidates, too_late


def cmd(mutex: str, behavior: str, via: str | None = None) -> tuple[object, ...]:
    return (mutex, behavior, via, {})  # a CommandItem: (mutex, behavior, via, payload)


def test_a_host_that_fell_behind_applies_nothing_of_the_old_cycle() -> None:
    assert too_late(newest_tick=8, cycle=7, is_clock=False)
    assert not too_late(newest_tick=7, cycle=7, is_clock=False)
    assert not too_late(newest_tick=8, cycle=7, is_clock=True)  # the clock sets the pace


def test_only_its_own_actuators_and_with_offers_only_the_winners() -> None:
    batches = [
        [cmd("motor", "go"), cmd("camera", "look")],
        [cmd("motor", "wander", via="go"), cmd("motor", "lose", via="lose")],
    ]
    after = candidates(batches, ("motor",), {"motor": "go"}, offered=False)
    assert [c[1] for c in after] == ["go", "wander", "lose"]  # the gate decides
    offered = candidates(batches, ("motor",), {"motor": "go"}, offered=True)
    # A loser's offer is dropped unread; the delegated one (via the winner) and the
    # one with no via (the gate checks it) stay.
    assert [c[1] for c in offered] == ["go", "wander"]


def test_the_watchdog_makes_an_actuator_safe_once_when_commands_stop() -> None:
    rt = CycleSettings(mode=CycleMode.REALTIME, period=0.1)
    w = Watchdog.of(rt)
    assert w.max_age == 0.2 and w.check_every == 0.05 and Watchdog.runs(rt)
    assert not Watchdog.runs(CycleSettings(mode=CycleMode.LOCKSTEP))
    assert w.expired(100.0, ["motor"]) == []  # never driven: left as it is
    w.applied("motor", 100.0)
    assert w.expired(100.19, ["motor"]) == []
    assert w.expired(100.21, ["motor"]) == ["motor"]
    assert w.expired(101.0, ["motor"]) == []  # once
    w.applied("motor", 101.0)
    assert w.expired(101.3, ["motor"]) == ["motor"]  # driven again, then silent again
    w.applied("motor", 102.0)
    w.made_safe(["motor"])  # safe for another reason (the clock is gone)
    assert w.expired(103.0, ["motor"]) == []
    assert Watchdog.of(CycleSettings(mode=CycleMode.REALTIME, command_max_age=1.5)).max_age == 1.5
