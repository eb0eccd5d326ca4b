"""Answers to ``resend`` (``docs/protocol.md``, "Lost messages"; the fault table's
"resend/none" decisions), driven with scripted requests and plain numbers for the
time: no event loop, no transport, no clock."""

from __future__ import annotations

from distarch.runtime.protocol.resend import AGAIN_EVERY, Answer, Reply, Resends, out_of


def answer(r: Resends, want: str, cycle: int, now: float, **kw: bool) -> Reply:
    args = {"asked_me": True, "clock_stopped": False, "out": False, **kw}
    return r.answer(want, cycle, now, **args)


def test_a_kept_copy_is_sent_again_at_most_every_tenth_of_a_second() -> None:
    r = Resends()
    key = "distarch/d/requests/nav"
    r.keep("requests", 5, key, b"bytes")
    assert answer(r, "requests", 5, 10.0) == Reply(Answer.AGAIN, (key, b"bytes"))
    assert answer(r, "requests", 5, 10.0 + AGAIN_EVERY / 2).answer is Answer.NOTHING
    assert answer(r, "requests", 5, 10.0 + 2 * AGAIN_EVERY).answer is Answer.AGAIN
    assert r.resent == 2
    assert answer(r, "requests", 5, 20.0, asked_me=False).answer is Answer.NOTHING


def test_a_host_out_of_the_cycle_says_none_and_one_that_may_still_send_waits() -> None:
    r = Resends()
    assert answer(r, "requests", 7, 1.0, out=False).answer is Answer.NOTHING
    assert answer(r, "requests", 7, 1.0, out=True).answer is Answer.NONE
    assert answer(r, "requests", 7, 1.05, out=True).answer is Answer.NOTHING  # said lately
    # A tick is never answered "none": the asker is waiting for the clock itself.
    assert answer(r, "tick", 7, 5.0, out=True).answer is Answer.NOTHING


def test_the_clock_asked_for_a_tick_after_the_run_sends_its_stop() -> None:
    r = Resends()
    assert answer(r, "tick", 99, 0.0, clock_stopped=True).answer is Answer.STOP
    assert answer(r, "requests", 99, 0.0, clock_stopped=True).answer is Answer.NOTHING


def test_out_of_a_cycle_started_is_the_floor_starting_only_a_tick_that_leaves_it_out() -> None:
    assert out_of(True, 4, floor=4, tick_members=None, me="nav", epoch=1)
    assert not out_of(True, 5, floor=4, tick_members=None, me="nav", epoch=1)
    # Starting: without the tick it cannot tell (the asker may have had the tick that
    # admits it: a "none" then would get it declared gone).
    assert not out_of(False, 3, floor=9, tick_members=None, me="nav", epoch=1)
    assert not out_of(False, 3, floor=9, tick_members={"nav": 1}, me="nav", epoch=1)
    assert out_of(False, 3, floor=9, tick_members={"nav": 0}, me="nav", epoch=1)
    assert out_of(False, 3, floor=9, tick_members={"robot": 5}, me="nav", epoch=1)


def test_what_was_asked_for_is_not_counted_stale_and_is_forgotten_later() -> None:
    r = Resends()
    assert r.ask("awards", 3, []) == [] and r.asked == 0  # nothing to ask
    assert r.ask("awards", 3, {"robot", "arm"}) == ["arm", "robot"]
    assert r.asked == 1 and r.was_asked("awards", 3, "arm")
    assert not r.was_asked("awards", 4, "arm")
    r.none_of("awards", 3).add("arm")
    r.keep("requests", 3, "k", b"p")
    r.keep("requests", 5, "k", b"q")
    r.forget(4)
    assert set(r.sent) == {("requests", 5)} and ("awards", 3) not in r.none
    assert r.was_asked("awards", 3, "arm")  # kept until there are many: late copies
