"""Bad deployment files get clear errors with lines; bad messages are counted, never applied."""

from __future__ import annotations

import asyncio

import msgpack
import pytest

from distarch.runtime import keys
from distarch.runtime import messages as M
from distarch.runtime.deployment import DeploymentError, parse_deployment
from distarch.runtime.endpoint import Endpoint
from distarch.runtime.host import Host, HostParts
from distarch.runtime.layout import CycleSettings, Layout
from distarch.runtime.memory import MemoryBus

ROBOT = """\
name: t
hosts:
  - name: robot
    devices: {type: corridor}
    mutexes: [motor, camera]
"""

GOAL = """\
  - name: nav
    goals:
      - name: visit
        behavior: {type: corridor_go_to, params: {target: 3.0}}
"""


def errors(text: str) -> str:
    with pytest.raises(DeploymentError) as e:
        parse_deployment(text, "dep.yaml")
    return str(e.value)


def test_a_good_file_loads() -> None:
    plan = parse_deployment(ROBOT + GOAL, "dep.yaml")
    assert plan.layout().behavior_hosts == ("nav",)


def test_a_host_named_twice() -> None:
    assert "dep.yaml:10: hosts[2].name: host 'nav' is named twice" in errors(ROBOT + GOAL + GOAL)


def test_a_goal_with_no_behavior() -> None:
    text = ROBOT + "  - name: nav\n    goals:\n      - name: idle\n"
    assert "dep.yaml:8: hosts[1].goals[0]: goal 'idle' has no behavior" in errors(text)


def test_a_behavior_needing_a_mutex_no_host_runs() -> None:
    text = ROBOT.replace("[motor, camera]", "[camera]") + GOAL
    assert "needs mutex 'motor', which no host runs" in errors(text)


def test_a_mutex_on_two_hosts_and_a_guard_of_no_mutex() -> None:
    text = ROBOT + "  - name: other\n    mutexes: [motor]\n    guards: [gripper]\n"
    out = errors(text)
    assert "dep.yaml:7: hosts[1].mutexes[0]: mutex 'motor' already runs on host 'robot'" in out
    assert "mutex 'gripper' runs on no host" in out


def test_unknown_keys_and_types_name_the_line() -> None:
    out = errors(ROBOT.replace("mutexes:", "mutexs:"))
    assert "dep.yaml:5: hosts[0].mutexs: unknown key" in out
    out = errors(ROBOT + GOAL.replace("corridor_go_to", "teleport"))
    assert "unknown behavior type 'teleport'" in out and "dep.yaml:9" in out


def test_bad_params_are_reported() -> None:
    out = errors(ROBOT + GOAL.replace("target: 3.0", "tagret: 3.0"))
    assert "bad params" in out and "tagret" in out


def test_duplicate_yaml_keys() -> None:
    assert "duplicate key" in errors("name: a\nname: b\nhosts: []\n")


@pytest.mark.asyncio
async def test_malformed_messages_are_counted_and_the_run_goes_on() -> None:
    from distarch import Goal, GoalSet
    from distarch.examples.corridor import Corridor, GoTo1D, at

    layout = Layout(
        deployment="t",
        hosts=("robot", "nav"),
        behavior_hosts=("nav",),
        mutex_hosts={"robot": ("motor",)},
        device_hosts={"robot": ("motor",)},
        clock="robot",
        cycle=CycleSettings(step=0.5, max_cycles=40, until_goals_met=False, phase_timeout=10),
    )
    gs = GoalSet(mutexes=["motor"])
    gs.add_goal(Goal("visit", GoTo1D("go", 3.0), at(3.0), latch=True))
    bus = MemoryBus()
    robot = Host(
        layout, HostParts("robot", auctions=("motor",), devices=Corridor()), bus.transport("robot")
    )
    nav = Host(layout, HostParts("nav", goals=gs), bus.transport("nav"))
    evil = bus.transport("evil")
    for t in (robot.transport, nav.transport, evil):
        await t.start()
    key = keys.key("t", "requests", "nav")
    good = M.Requests(v=M.PROTOCOL_VERSION, host="nav", cycle=30, requests=[])
    bad = [
        b"\x00\xffnot msgpack",
        msgpack.packb([1, 2, 3]),
        msgpack.packb({**good.model_dump(), "v": 99}),
        msgpack.packb({**good.model_dump(), "requests": "lots"}),
        msgpack.packb({**good.model_dump(), "host": "stranger"}),
        b"\x00" * (M.MAX_MESSAGE_BYTES + 1),
    ]

    def inject(report) -> None:  # type: ignore[no-untyped-def]
        if report.cycle == 5:
            for payload in bad:
                evil.publish(key, payload)
            # a NaN distance is refused by the schema
            nan = good.model_dump()
            nan["requests"] = [
                ["x", "motor", {"distance_m": float("nan")}, [0, 0, "x"], {}, None, False]
            ]
            evil.publish(key, msgpack.packb(nan))

    robot.on_cycle = inject
    async with asyncio.timeout(30), asyncio.TaskGroup() as tg:
        tg.create_task(robot.run())
        tg.create_task(nav.run())
    stats = robot.statistics()
    assert stats.cycles == 40
    assert stats.rejected_messages == {
        "msgpack": 1,
        "schema": 3,
        "version": 1,
        "sender": 1,  # the payload names 'stranger', the key names nav
        "size": 1,
    }
    # Nothing of the injected requests was applied: only `go` ever bid.
    assert {b.behavior for r in robot.reports for a in r.auctions.values() for b in a.bids} == {
        "go"
    }


def test_a_key_that_passed_the_sender_checks_still_refuses_what_they_refuse() -> None:
    # The hot path skips the sender checks for a key whose last message of the same
    # kind, naming the key's host, passed them: anything else on that key is checked.
    layout = Layout(
        deployment="t",
        hosts=("robot", "nav"),
        behavior_hosts=("nav",),
        mutex_hosts={"robot": ("motor",)},
        device_hosts={"robot": ("motor",)},
        clock="robot",
        cycle=CycleSettings(step=0.5, max_cycles=40, until_goals_met=False, phase_timeout=10),
    )
    ep = Endpoint(layout, "robot", MemoryBus().transport("robot"))
    key = keys.key("t", "requests", "nav")
    head = {"v": M.PROTOCOL_VERSION, "host": "nav", "epoch": 7}

    def requests(cycle: int, **changes: object) -> bytes:
        return M.encode({"kind": "requests", **head, "cycle": cycle, "requests": [], **changes})

    ep.on_message(key, requests(0))  # passes the checks: the key is remembered
    assert ep.refusals.counts == {}
    # Naming another host on nav's key.
    ep.on_message(key, requests(1, host="robot"))
    assert ep.refusals.counts == {"sender": 1}
    # A kind nav may not send (a tick), on the same key, naming nav.
    tick = {"kind": "tick", **head, "cycle": 1, "t": 0.5, "readings": {}}
    ep.on_message(key, M.encode(tick))
    assert ep.refusals.counts == {"sender": 1, "role": 1}
    # Another kind nav may send, under the requests key: taken, and counted as such.
    ep.on_message(key, M.encode({"kind": "commands", **head, "cycle": 1, "commands": []}))
    assert ep.relabeled == 1
    # And the key's own kind again: taken without a refusal.
    ep.on_message(key, requests(1))
    assert ep.refusals.counts == {"sender": 1, "role": 1}
    assert set(ep.box.of("requests", 1)) == {"nav"}
    assert set(ep.box.of("commands", 1)) == {"nav"}
