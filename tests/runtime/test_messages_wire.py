"""The plain-data builders of the per-cycle messages say exactly what the models say."""

from __future__ import annotations

import msgpack
import pytest

from distarch import Command, Counter, CounterSpec, Request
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


def test_requests_wire_decodes_to_the_model_the_conversions_build() -> None:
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
        unmet=1,
        goals={"visit": "met"},
        commands=cmds,
    )
    model = M.Requests(
        v=M.PROTOCOL_VERSION,
        host="nav",
        epoch=42,
        cycle=7,
        requests=[M.request_to_msg(r) for r in reqs],
        events=[M.event_to_msg(e) for e in events],
        faults=[M.fault_to_msg(f) for f in faults],
        unmet=1,
        goals={"visit": "met"},
        commands=[M.command_to_msg(c) for c in cmds],
    )
    got = M.decode(M.encode(wire))
    assert got == M.decode(M.encode(model)) == M.validate(wire)
    assert isinstance(got, M.Requests)
    assert [M.request_from_msg(r) for r in got.requests] == reqs
    assert M.command_from_msg(7, got.commands[0]) == cmds[0]
    # Fields at their defaults are left out of the bytes, and come back as defaults.
    bare = M.requests_wire(host="nav", epoch=1, cycle=0, requests=reqs[1:])
    assert set(bare) == {"kind", "v", "host", "epoch", "cycle", "requests", "unmet", "goals"}
    assert set(bare["requests"][0]) == {"behavior", "mutex", "distances", "rank", "custom"}
    back = M.decode(M.encode(bare))
    assert isinstance(back, M.Requests) and back.commands == [] and back.events == []
    assert [M.request_from_msg(r) for r in back.requests] == reqs[1:]


def test_commands_wire_decodes_to_the_model() -> None:
    cmds = [Command(3, "motor", "go", None, VelocityCommand(0.0, 0.5))]
    wire = M.commands_wire(host="nav", epoch=1, cycle=3, commands=cmds)
    model = M.Commands(
        v=M.PROTOCOL_VERSION,
        host="nav",
        epoch=1,
        cycle=3,
        commands=[M.command_to_msg(c) for c in cmds],
    )
    assert M.decode(M.encode(wire)) == model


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
