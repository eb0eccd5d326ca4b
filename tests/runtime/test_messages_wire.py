"""The plain-data builders of the per-cycle messages say exactly what the models say."""

from __future__ import annotations

import msgpack
import pytest

from distarch import Command, Counter, CounterSpec, Request
from distarch.auction import AuctionResult, MutexAuction
from distarch.devices import VelocityCommand
from distarch.goals import BehaviorFault, GoalEvent, GoalEventKind
from distarch.runtime import messages as M


def _requests() -> list[Request]:
    return [
        Request(
            behavior="go",
            mutex="motor",
            distances={"distance_m": 2.5, "yaw_rad": -1.0},
            counters={"attempts": Counter(3, 50.0, 10.0)},
            rank=(0, 1, "go"),
            denial=CounterSpec(100.0, 100.0),
        ),
        Request(
            behavior="look",
            mutex="camera",
            distances={},
            counters={},
            rank=(2, 0, "look"),
            custom_activation=True,
        ),
    ]


# The protocol's bytes, written out by hand from docs/protocol.md and the models'
# fields, not by any of messages.py's builders: what the builders must produce.
# A request: (behavior, mutex, distances, rank, counters, denial, custom), every
# element present; a counter (count, scalar, res), a denial (scalar, res).
GO = [
    "go", "motor", {"distance_m": 2.5, "yaw_rad": -1.0}, [0, 1, "go"],
    {"attempts": [3, 50.0, 10.0]}, [100.0, 100.0], False,
]  # fmt: skip
LOOK = ["look", "camera", {}, [2, 0, "look"], {}, None, True]
# A command: (mutex, behavior, via, payload).
MOVE = ["motor", "go", "go", {"$t": "VelocityCommand", "v": 0.3, "w": -0.1}]


def _unpacked(wire: object) -> object:
    """The bytes of ``wire`` read back by msgpack alone (no distarch model)."""
    return msgpack.unpackb(M.encode(wire), raw=False)  # type: ignore[arg-type]


def test_requests_wire_is_the_protocols_bytes() -> None:
    reqs = _requests()
    events = [GoalEvent(7, 0.7, "visit", GoalEventKind.MET)]
    faults = [BehaviorFault(7, "look", "act", "RuntimeError: boom")]
    cmds = [Command(7, "motor", "go", "go", VelocityCommand(0.3, -0.1))]
    wire = M.requests_wire(
        host="nav",
        epoch=42,
        cycle=7,
        requests=reqs,
        events=events,
        faults=faults,
        unmet=["visit"],
        goals={"visit": "met"},
        commands=cmds,
    )
    assert _unpacked(wire) == {
        "kind": "requests", "v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 42, "cycle": 7,
        "requests": [GO, LOOK], "unmet": ["visit"], "goals": {"visit": "met"},
        "events": [{"goal": "visit", "event": "met"}],
        "faults": [{"behavior": "look", "hook": "act", "error": "RuntimeError: boom"}],
        "commands": [MOVE],
    }  # fmt: skip
    got = M.decode(M.encode(wire))
    assert isinstance(got, M.Requests)
    assert got == M.validate(wire)
    assert (got.host, got.epoch, got.cycle, got.unmet) == ("nav", 42, 7, ["visit"])
    assert [(e.goal, e.event) for e in got.events] == [("visit", GoalEventKind.MET)]
    assert [M.request_from_msg(r) for r in got.requests] == reqs
    assert M.command_from_msg(7, got.commands[0]) == cmds[0]
    # The message's fields at their defaults are left out of the bytes, and come back
    # as defaults.
    bare = M.requests_wire(host="nav", epoch=1, cycle=0, requests=reqs[1:])
    assert _unpacked(bare) == {
        "kind": "requests", "v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 1, "cycle": 0,
        "requests": [LOOK], "unmet": [], "goals": {},
    }  # fmt: skip
    back = M.decode(M.encode(bare))
    assert isinstance(back, M.Requests) and back.commands == [] and back.events == []
    assert [M.request_from_msg(r) for r in back.requests] == reqs[1:]


def test_commands_wire_is_the_protocols_bytes() -> None:
    cmds = [Command(3, "motor", "go", None, VelocityCommand(0.0, 0.5))]
    wire = M.commands_wire(host="nav", epoch=1, cycle=3, commands=cmds)
    move = ["motor", "go", None, {"$t": "VelocityCommand", "v": 0.0, "w": 0.5}]
    expected = {"kind": "commands", "v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 1,
                "cycle": 3, "commands": [move]}  # fmt: skip
    assert {k: v for k, v in _unpacked(wire).items() if k != "faults"} == expected  # type: ignore[attr-defined]
    got = M.decode(M.encode(wire))
    assert isinstance(got, M.Commands)
    assert [M.command_from_msg(3, c) for c in got.commands] == cmds
    # Bytes packed by hand (not by distarch) decode to the same message.
    assert M.decode(msgpack.packb(expected, use_bin_type=True)) == got


def test_a_bad_wire_message_is_a_message_error_not_a_crash() -> None:
    wire = M.commands_wire(host="nav", epoch=1, cycle=3, commands=[])
    wire["cycle"] = -1
    with pytest.raises(M.MessageError, match="cycle"):
        M.validate(wire)
    with pytest.raises(M.MessageError, match="cycle"):
        M.decode(M.encode(wire))


def test_encode_after_a_value_that_cannot_be_packed_is_clean() -> None:
    """encode reuses one msgpack Packer per thread: a failed pack leaves nothing behind
    in it, and the next message's bytes are exactly its own."""
    good = M.requests_wire(host="nav", epoch=1, cycle=4, requests=[])
    with pytest.raises(TypeError):
        M.encode({**good, "goals": {"visit": object()}})
    assert M.decode(M.encode(good)) == M.validate(good)
    assert M.encode(good) == msgpack.packb(good, use_bin_type=True)


def _auction() -> AuctionResult:
    auction = MutexAuction("motor")
    auction.run(0, [r for r in _requests() if r.mutex == "motor"], {"distance_m": 5.0})
    reqs = [
        Request(
            behavior="go",
            mutex="motor",
            distances={"distance_m": 2.5},
            counters={"attempts": Counter(3, 50.0, 10.0)},
            rank=(0, 1, "go"),
        ),
        Request(behavior="wait", mutex="motor", distances={"distance_m": 4.0}, rank=(1, 0, "wait")),
    ]
    return auction.run(1, reqs, {"distance_m": 5.0, "yaw_rad": 1.0})


def test_an_auction_crosses_the_wire_with_every_term_it_explains() -> None:
    """The auctions message carries inputs and levels only; the clock's result derives
    the terms of eq. (6) and equals the mutex host's, ``explain()`` and all."""
    a = _auction()
    wire = {
        "kind": "auctions",
        "v": M.PROTOCOL_VERSION,
        "host": "nav",
        "epoch": 1,
        "cycle": 1,
        "results": [M.auction_wire(a)],
    }
    msg = M.decode(M.encode(wire))
    assert isinstance(msg, M.Auctions)
    back = M.auction_from_item(msg.results[0])
    assert back == a
    assert [b.ratios for b in back.bids] == [b.ratios for b in a.bids]
    assert [b.counter_terms for b in back.bids] == [b.counter_terms for b in a.bids]
    assert back.explain() == a.explain()
    # What a record keeps (every term) is the same from either side.
    assert M.auction_to_msg(back) == M.auction_to_msg(a)
    # A bid is (behavior, distances, counters, activation, custom, run_start, rank):
    # no ratios, no counter terms.
    bid = msgpack.unpackb(M.encode(wire))["results"][0]["bids"][0]
    assert bid == ["go", {"distance_m": 2.5}, {"attempts": [3, 50.0, 10.0]},
                   a.bids[0].activation, False, a.bids[0].run_start, [0, 1, "go"]]  # fmt: skip


@pytest.mark.parametrize(
    ("path", "value", "where"),
    [
        ((3,), 1.5, r"bids\.0\.3: Input should be less than or equal to 1"),  # activation
        ((2, "attempts", 0), -1, r"bids\.0\.2\.attempts\.0: Input should be greater"),  # count
        ((6,), [0, 1], r"bids\.0\.6"),  # rank
        ((7,), {"distance_m": 0.5}, r"bids\.0: Tuple should have at most 7 items"),  # ratios
    ],
)
def test_a_bad_bid_in_an_auctions_message_is_refused(
    path: tuple[int | str, ...], value: object, where: str
) -> None:
    item = M.auction_wire(_auction())
    bid = msgpack.unpackb(msgpack.packb(item["bids"][0]))  # lists, to edit
    item["bids"] = [bid]
    target = bid
    for k in path[:-1]:
        target = target[k]
    if path[-1] == len(target):
        target.append(value)  # an element too many
    else:
        target[path[-1]] = value
    wire = {"kind": "auctions", "v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 1, "cycle": 1}
    with pytest.raises(M.MessageError, match=where):
        M.decode(M.encode({**wire, "results": [item]}))


@pytest.mark.parametrize(
    ("path", "value", "where"),
    [
        ((2, "distance_m"), "2.5", r"0\.2\.distance_m: Input should be a valid number"),
        ((2, "distance_m"), True, r"0\.2\.distance_m: Input should be a valid number"),
        ((3, 0), "0", r"0\.3\.0: Input should be a valid integer"),
        ((3, 1), False, r"0\.3\.1: Input should be a valid integer"),
        ((4, "attempts", 0), 3.0, r"0\.4\.attempts\.0: Input should be a valid integer"),
        ((4, "attempts", 1), "50", r"0\.4\.attempts\.1: Input should be a valid number"),
        ((5, 0), "100", r"0\.5\.0: Input should be a valid number"),
        ((6,), 1, r"0\.6: Input should be a valid boolean"),
        ((6,), "true", r"0\.6: Input should be a valid boolean"),
        ((0,), b"go", r"0\.0: Input should be a valid string"),
        ((1,), 7, r"0\.1: Input should be a valid string"),
    ],
)
def test_a_request_takes_no_string_for_a_number_and_no_number_for_a_flag(
    path: tuple[int | str, ...], value: object, where: str
) -> None:
    # pydantic's lax mode would read "2.5" as 2.5, 1 and "true" as True, 3.0 as 3 and
    # b"go" as "go": a sender's bug or a forger's probe would pass for a value.
    item: list = msgpack.unpackb(msgpack.packb(GO))  # type: ignore[type-arg]
    target = item
    for k in path[:-1]:
        target = target[k]
    target[path[-1]] = value
    head = {"kind": "requests", "v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 1, "cycle": 1}
    assert M.decode(msgpack.packb({**head, "requests": [GO]})).requests  # the unchanged one
    with pytest.raises(M.MessageError, match=rf"requests\.requests\.{where}"):
        M.decode(msgpack.packb({**head, "requests": [item]}, use_bin_type=True))
