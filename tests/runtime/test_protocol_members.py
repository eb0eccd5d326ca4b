"""Membership's decisions (``docs/faults.md``'s rows "member gone", "rejoin anew",
proof of life, the clock lost), driven with scripted calls and plain numbers for the
time: no event loop, no transport, no clock."""

from __future__ import annotations

from distarch.runtime.layout import CycleMode, CycleSettings, Layout
from distarch.runtime.protocol.members import LAST_WORDS, Membership

HOSTS = ("robot", "nav", "nav2")
EVERYONE = {"robot", "nav", "nav2"}


def layout(mode: CycleMode = CycleMode.LOCKSTEP, **cycle: float) -> Layout:
    return Layout(
        deployment="d",
        hosts=HOSTS,
        behavior_hosts=("nav", "nav2"),
        mutex_hosts={"robot": ("motor",)},
        device_hosts={"robot": ("motor",)},
        clock="robot",
        cycle=CycleSettings(mode=mode, **cycle),  # type: ignore[arg-type]
    )


def started(lay: Layout | None = None) -> Membership:
    """The clock's membership once every host said hello hearing everyone."""
    mem = Membership(lay or layout(), "robot")
    for i, h in enumerate(HOSTS):
        mem.hello(h, 10 + i, EVERYONE - {h})
    assert mem.everyone_hears_their_audience()
    assert mem.first_members(10) == {"robot": 10, "nav": 11, "nav2": 12}
    return mem


def test_start_up_waits_until_every_host_hears_its_audience() -> None:
    mem = Membership(layout(), "robot")
    mem.hello("robot", 1, ["nav", "nav2"])
    mem.hello("nav", 2, ["robot"])  # behavior hosts need not hear each other
    assert not mem.everyone_hears_their_audience()
    assert "not heard from: nav2" in mem.startup_problem()
    mem.hello("nav2", 3, [])
    assert "nav2 (not robot)" in mem.startup_problem()
    mem.hello("nav2", 3, ["robot", "elsewhere"])  # names that are no host are dropped
    assert mem.heard["nav2"] == {"robot"}
    assert mem.everyone_hears_their_audience()


def test_a_member_whose_token_went_is_gone_at_the_end_of_the_cycle() -> None:
    mem = started()
    assert mem.token_went("nav2", now=5.0)
    assert not mem.token_went("robot", now=5.0)  # its own token: not news
    assert not mem.token_went("stranger", now=5.0)
    ch = mem.end_of_cycle(missed=set())
    # The next tick also tells its epoch to rejoin anew, should that process still be
    # there (frozen, cut off) and never see the tick that leaves it out.
    assert (ch.gone, ch.joined, ch.anew) == (["nav2"], [], {"nav2": 12})
    assert "nav2" not in mem.members and mem.gone_epoch["nav2"] == 12


def test_lockstep_one_missed_phase_is_gone_realtime_max_missed_in_a_row() -> None:
    mem = started()
    assert mem.end_of_cycle({"nav"}).gone == ["nav"]  # lockstep: a whole phase timeout
    rt = started(layout(CycleMode.REALTIME, max_missed=3))
    assert rt.end_of_cycle({"nav"}).gone == []
    assert rt.end_of_cycle({"nav"}).gone == []
    assert rt.end_of_cycle(set()).gone == []  # the run of misses is broken: counts anew
    assert [rt.end_of_cycle({"nav"}).gone for _ in range(3)] == [[], [], ["nav"]]


def test_the_clock_itself_is_never_declared_gone() -> None:
    mem = started()
    assert mem.end_of_cycle({"robot"}).gone == []


def test_a_gone_host_saying_hello_under_its_old_epoch_is_told_to_rejoin_anew() -> None:
    mem = started()
    mem.token_went("nav2", now=1.0)
    mem.end_of_cycle(set())
    mem.token_came("nav2")  # a link came back: the same process
    mem.hello("nav2", 12, EVERYONE - {"nav2"})
    ch = mem.end_of_cycle(set())
    assert (ch.joined, ch.anew) == ([], {"nav2": 12})
    # Under a new epoch, hearing its audience among the members: it joins.
    mem.hello("nav2", 99, ["robot"])
    ch = mem.end_of_cycle(set())
    assert (ch.joined, ch.anew) == (["nav2"], {})
    assert mem.members["nav2"] == 99


def test_a_new_epoch_joins_only_alive_and_hearing_its_audience() -> None:
    mem = started()
    mem.token_went("nav", now=1.0)
    mem.end_of_cycle(set())
    mem.hello("nav", 50, [])  # restarted, hears nobody yet
    assert mem.end_of_cycle(set()).joined == []
    mem.hello("nav", 50, ["robot"])
    assert mem.end_of_cycle(set()).joined == []  # its token is still gone here
    assert mem.token_came("nav")
    assert mem.end_of_cycle(set()).joined == ["nav"]


def test_any_message_is_proof_of_life_but_not_last_words_nor_the_gone_epoch() -> None:
    mem = started()
    mem.token_went("nav", now=10.0)
    assert not mem.spoke("nav", 11, now=10.0 + LAST_WORDS / 2)  # on its way before it died
    assert "nav" in mem.dead
    assert mem.spoke("nav", 11, now=10.0 + 2 * LAST_WORDS)
    assert "nav" not in mem.dead
    assert not mem.spoke("nav", 11, now=20.0)  # not dead: nothing to bring back
    mem.token_went("nav", now=30.0)
    mem.end_of_cycle(set())  # declared gone under epoch 11
    assert not mem.spoke("nav", 11, now=40.0)  # the gone epoch speaks: still gone
    assert mem.spoke("nav", 77, now=40.0)  # a new process


def test_a_host_gives_up_on_the_clock_only_after_a_phase_timeout() -> None:
    mem = Membership(layout(phase_timeout=2.0), "nav")
    assert not mem.clock_lost(now=100.0)
    mem.token_went("robot", now=100.0)
    assert mem.clock_dead()
    assert not mem.clock_lost(now=102.0)
    assert mem.clock_lost(now=102.001)
    mem.token_went("robot", now=101.0)  # a second report: the first time counts
    assert mem.clock_lost(now=102.001)
    assert mem.token_came("robot") and not mem.clock_lost(now=200.0)
    clock = started(layout(phase_timeout=2.0))
    clock.token_went("nav", now=0.0)
    assert not clock.clock_lost(now=100.0)  # the clock never gives up on itself


def test_the_clock_may_close_once_every_other_host_is_dead() -> None:
    mem = started()
    mem.token_went("nav", now=0.0)
    assert not mem.all_others_gone()
    mem.token_went("nav2", now=0.0)
    assert mem.all_others_gone()


def test_a_joining_host_starts_at_the_first_tick_that_lists_its_epoch() -> None:
    from distarch.runtime.protocol.members import admitted, told_anew

    ticks = [(7, {"robot": 1}), (8, {"robot": 1, "nav": 4}), (9, {"robot": 1, "nav": 5})]
    assert admitted(ticks, "nav", 5) == 9
    assert admitted(ticks, "nav", 4) == 8
    assert admitted(ticks, "nav", 6) is None
    assert told_anew({"nav": 4}, "nav", 4)
    assert not told_anew({"nav": 4}, "nav", 5)  # already a new epoch
    assert not told_anew(None, "nav", 4)
