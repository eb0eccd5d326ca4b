"""A mutex host's decisions (requests per mutex, shared maxima, custom levels asked
for, auctions), driven with scripted requests messages: no event loop, no transport."""

from __future__ import annotations

from distarch.auction import Request
from distarch.engine import MaximaMode
from distarch.runtime import messages as M
from distarch.runtime.protocol.mutex import Auctions


def requests(host: str, *reqs: Request) -> M.Requests:
    wire = M.requests_wire(host=host, epoch=1, cycle=4, requests=reqs)
    msg = M.validate(wire)
    assert isinstance(msg, M.Requests)
    return msg


def req(behavior: str, mutex: str, d: float, *, custom: bool = False) -> Request:
    return Request(behavior, mutex, {"distance_m": d}, rank=(0, 0, behavior),
                   custom_activation=custom)  # fmt: skip


CYCLE = {
    "nav": requests("nav", req("go", "motor", 2.0), req("look", "camera", 8.0)),
    "nav2": requests("nav2", req("wander", "motor", 4.0)),
}


def test_global_maxima_span_every_mutex_and_per_mutex_do_not() -> None:
    glob = Auctions(["motor"], MaximaMode.GLOBAL).bids(CYCLE)
    assert [r.behavior for r in glob.by_mutex["motor"]] == ["go", "wander"]
    assert glob.sender[("motor", "wander")] == "nav2"
    assert glob.maxima == {"motor": {"distance_m": 8.0}}  # the camera's request counts
    local = Auctions(["motor"], MaximaMode.PER_MUTEX).bids(CYCLE)
    assert local.maxima == {"motor": {"distance_m": 4.0}}


def test_the_closer_behavior_wins_with_the_shared_maxima() -> None:
    a = Auctions(["motor"], MaximaMode.GLOBAL)
    bids = a.bids(CYCLE)
    assert a.wanted(4, bids) == {}
    (result,) = a.run(4, bids, {})
    # Eq. (6) with one variable and no counters: go 1 - 2/8, wander 1 - 4/8.
    assert result.winner == "go"
    assert result.activations == {"go": 0.75, "wander": 0.5}


def test_custom_levels_are_asked_of_their_host_and_a_missing_one_is_left_out() -> None:
    cycle = {**CYCLE, "nav3": requests("nav3", req("own", "motor", 1.0, custom=True))}
    a = Auctions(["motor"], MaximaMode.GLOBAL)
    bids = a.bids(cycle)
    wanted = a.wanted(4, bids)
    assert list(wanted) == ["nav3"]
    (w,) = wanted["nav3"]
    assert (w.mutex, w.behavior, w.maxima) == ("motor", "own", {"distance_m": 8.0})
    (without,) = a.run(4, bids, {("motor", "own"): None})
    assert [b.behavior for b in without.bids] == ["go", "wander"]
    b = Auctions(["motor"], MaximaMode.GLOBAL)
    (with_level,) = b.run(4, b.bids(cycle), {("motor", "own"): 0.9})
    assert with_level.winner == "own"


def test_a_behavior_name_two_hosts_request_for_is_taken_once_and_the_other_refused() -> None:
    # Two hosts whose behaviors share a name (the same discovery rule on both, adding
    # the same goal): the auction would refuse the cycle ("requested twice"), and the
    # mutex host with it. The first host in host order keeps its request; the other's
    # is left out and reported, and the auction runs.
    a = Auctions(["motor"], MaximaMode.GLOBAL)
    cycle = {
        "nav": requests("nav", req("face", "motor", 2.0)),
        "vision": requests("vision", req("face", "motor", 1.0), req("look", "motor", 3.0)),
    }
    bids = a.bids(cycle)
    assert [r.behavior for r in bids.by_mutex["motor"]] == ["face", "look"]
    assert bids.sender[("motor", "face")] == "nav"
    assert bids.refused == [("vision", "motor", "face")]
    (result,) = a.run(4, bids, {})
    assert result.winner in {"face", "look"}
    assert {b.behavior for b in result.bids} == {"face", "look"}
