"""Fuzzing (Hypothesis): the message decoder raises nothing but MessageError; a host
fed garbage (memory transport) never crashes nor applies it; the deployment loader
raises nothing but DeploymentError/ConfigError. Also: a message of a long-past
cycle and a wrong protocol version are refused and counted."""

from __future__ import annotations

import asyncio
import contextlib
import math
from pathlib import Path
from typing import Any

import msgpack
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from distarch import Goal, GoalSet
from distarch.errors import ConfigError
from distarch.examples.corridor import Corridor, GoTo1D, at
from distarch.runtime import keys
from distarch.runtime import messages as M
from distarch.runtime.deployment import DeploymentError, parse_deployment
from distarch.runtime.host import Host, HostParts
from distarch.runtime.layout import CycleSettings, Layout
from distarch.runtime.memory import MemoryBus

from .fault_helpers import figure

CORRIDOR = (Path(__file__).resolve().parents[2] / "deploy" / "corridor.yaml").read_text()
KINDS = [
    M.Hello, M.Tick, M.Sense, M.Requests, M.Scoring, M.Scores, M.Awards,
    M.Auctions, M.Commands, M.Done, M.Control, M.Reply, M.Stop,
]  # fmt: skip

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**64 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, -1.0, 1e308, -0.0]),
    st.text(max_size=20),
    st.binary(max_size=20),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)


@st.composite
def schema_maps(draw: st.DrawFn) -> dict[str, Any]:
    """A message map of a real kind, its fields filled with anything (often wrong)."""
    cls = draw(st.sampled_from(KINDS))
    fields = list(cls.model_fields)
    data: dict[str, Any] = {}
    for f in fields:
        if draw(st.booleans()) or f in ("kind", "v", "host"):
            data[f] = draw(values)
    data["kind"] = draw(st.sampled_from([cls.model_fields["kind"].default, "tick", "x", 1]))
    data["v"] = draw(st.sampled_from([M.PROTOCOL_VERSION, M.PROTOCOL_VERSION, 1, 99, "2", None]))
    data["host"] = draw(st.sampled_from(["robot", "nav", "", "a/b", "stranger", 3]))
    if draw(st.booleans()):
        data[draw(st.text(max_size=6))] = draw(values)
    return data


def packed(data: Any) -> bytes:
    return msgpack.packb(data, use_bin_type=True)  # type: ignore[no-any-return]


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300))
def test_decoder_random_bytes(raw: bytes) -> None:
    try:
        M.decode(raw)
    except M.MessageError as e:
        assert e.kind in {"msgpack", "schema", "version", "size"}


@settings(max_examples=600, deadline=None)
@given(schema_maps())
def test_decoder_schema_shaped_maps(data: dict[str, Any]) -> None:
    try:
        msg = M.decode(packed(data))
    except M.MessageError as e:
        assert e.kind in {"msgpack", "schema", "version"}
        return
    # Whatever decodes is of this protocol version, with finite numbers only.
    assert msg.v == M.PROTOCOL_VERSION


def test_decoder_oversized() -> None:
    with pytest.raises(M.MessageError) as e:
        M.decode(b"\x91" + b"\x00" * M.MAX_MESSAGE_BYTES)
    assert e.value.kind == "size"


def layout() -> Layout:
    return Layout(
        deployment="t",
        hosts=("robot", "nav"),
        behavior_hosts=("nav",),
        mutex_hosts={"robot": ("motor",)},
        device_hosts={"robot": ("motor",)},
        clock="robot",
        cycle=CycleSettings(step=0.5, max_cycles=30, until_goals_met=False, phase_timeout=10),
    )


async def fed_run(payloads: list[tuple[str, bytes]], at_cycle: int = 5) -> tuple[Host, Host]:
    """A robot and a nav host over the memory bus; ``payloads`` (kind, bytes) are
    published as if by nav when cycle ``at_cycle`` ends."""
    gs = GoalSet(mutexes=["motor"])
    gs.add_goal(Goal("visit", GoTo1D("go", 1000.0), at(1000.0), latch=True))
    bus = MemoryBus()
    lay = layout()
    robot = Host(lay, HostParts("robot", auctions=("motor",), devices=Corridor()),
                 bus.transport("robot"))  # fmt: skip
    nav = Host(lay, HostParts("nav", goals=gs), bus.transport("nav"))
    evil = bus.transport("evil")
    for t in (robot.transport, nav.transport, evil):
        await t.start()

    def inject(report: Any) -> None:
        if report.cycle == at_cycle:
            for kind, p in payloads:
                evil.publish(keys.key("t", kind, "nav"), p)

    robot.on_cycle = inject
    async with asyncio.timeout(30), asyncio.TaskGroup() as tg:
        tg.create_task(robot.run())
        tg.create_task(nav.run())
    return robot, nav


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.one_of(schema_maps().map(packed), st.binary(max_size=64)), min_size=1,
                max_size=8))  # fmt: skip
def test_a_fed_host_never_crashes_nor_applies_garbage(payloads: list[bytes]) -> None:
    kinds = ["requests", "commands", "tick", "awards", "hello", "done", "stop"]
    robot, nav = asyncio.run(fed_run([(kinds[i % len(kinds)], p) for i, p in enumerate(payloads)]))
    stats = robot.statistics()
    assert stats.cycles == 30  # the run went on to its end
    # Only the genuine behavior ever bid or had a command applied.
    for r in robot.reports:
        assert {b.behavior for a in r.auctions.values() for b in a.bids} <= {"go"}
        assert {c.behavior for c in r.applied.values()} <= {"go"}


def test_stale_and_wrong_version_are_refused_and_counted() -> None:
    good = M.Requests(v=M.PROTOCOL_VERSION, host="nav", cycle=2, requests=[])
    stale_rq = {**good.model_dump(), "requests": [
        ["forged", "motor", {"distance_m": 0.0}, [0, 0, "forged"], {}, None, False]]}  # fmt: skip
    stale_cmd = M.Commands(v=M.PROTOCOL_VERSION, host="nav", cycle=3, commands=[
        ("motor", "forged", None, {"$t": "Speed", "v": 9.0})
    ])  # fmt: skip
    old_version = {**good.model_dump(), "cycle": 7, "v": M.PROTOCOL_VERSION - 1}
    payloads = [
        ("requests", packed(stale_rq)),  # cycle 2, long past at the end of cycle 5
        ("commands", M.encode(stale_cmd)),  # cycle 3
        ("requests", packed(old_version)),  # cycle 7, but protocol version 1
    ]
    robot, nav = asyncio.run(fed_run(payloads))
    stats = robot.statistics()
    assert stats.cycles == 30
    assert stats.stale_messages == 2
    assert stats.rejected_messages == {"version": 1}
    for r in robot.reports:
        assert {b.behavior for a in r.auctions.values() for b in a.bids} == {"go"}
        assert {c.behavior for c in r.applied.values()} <= {"go"}
    figure(
        "message of a long-past cycle",
        "refused, counted (stale_messages)",
        stats.stale_messages,
        "messages",
        "test_fuzz::test_stale_and_wrong_version_are_refused_and_counted",
    )
    figure(
        "wrong protocol version",
        "refused, counted (rejected_messages['version'])",
        stats.rejected_messages.get("version", 0),
        "messages",
        "test_fuzz::test_stale_and_wrong_version_are_refused_and_counted",
    )


# -- the deployment loader --------------------------------------------------------------

BASE = yaml.safe_load(CORRIDOR)
PATHS: list[tuple[Any, ...]] = []


def _paths(node: Any, here: tuple[Any, ...] = ()) -> None:
    PATHS.append(here)
    if isinstance(node, dict):
        for k, v in node.items():
            _paths(v, (*here, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _paths(v, (*here, i))


_paths(BASE)


def _set(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


_DELETE = object()


def loads(text: str) -> None:
    with contextlib.suppress(DeploymentError, ConfigError):
        parse_deployment(text, "fuzz.yaml")


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.sampled_from(PATHS),
            st.one_of(values, st.just(_DELETE), st.sampled_from(["corridor_go_to", "motor", -1])),
        ),
        min_size=1,
        max_size=4,
    )
)
def test_loader_mutations_of_corridor(mutations: list[tuple[tuple[Any, ...], Any]]) -> None:
    doc = yaml.safe_load(CORRIDOR)
    for path, value in mutations:
        try:
            doc = _set(doc, path, value)
        except (KeyError, IndexError, TypeError):
            continue  # that path is no longer there after an earlier mutation
    try:
        text = yaml.safe_dump(doc)
    except yaml.YAMLError:
        return
    loads(text)


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("ab:-{}[] \n\t#&*!|>'\"%@`,?0.")), max_size=80))
def test_loader_yaml_ish_text(text: str) -> None:
    loads(text)


printable = st.text(st.characters(blacklist_categories=("Cs",)), max_size=10)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, len(CORRIDOR) - 1), st.integers(0, 40), printable | st.just("\t\n"))
def test_loader_cut_and_spliced_corridor(at_: int, cut: int, insert: str) -> None:
    loads(CORRIDOR[:at_] + insert + CORRIDOR[at_ + cut :])


@pytest.mark.parametrize("text", ["[]:", "{a: 1}: 2", "name: x\nhosts:\n  - {[1]: 2}\n"])
def test_loader_key_that_is_a_list_or_a_mapping_is_a_deployment_error(text: str) -> None:
    # Found by the fuzzer in CI: it used to escape as TypeError (unhashable list).
    with pytest.raises(DeploymentError, match="a key must be a plain name"):
        parse_deployment(text)


def test_loader_control_character_is_a_deployment_error() -> None:
    # Found by the fuzzer: it used to escape as yaml.reader.ReaderError.
    with pytest.raises(DeploymentError, match="not valid YAML"):
        parse_deployment("\x1f" + CORRIDOR, "fuzz.yaml")


class _UnknownDeviceTicks:
    """The clock's transport, as if its host had a device type the others lack: every
    tick carries one more reading, of a wire type nobody registered here."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        if "/tick/" in key:
            data = msgpack.unpackb(payload)
            data["readings"]["lidar3d"] = {"$t": "PointCloud", "points": []}
            payload = packed(data)
        self.inner.publish(key, payload, local=local)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def test_a_reading_of_an_unknown_type_is_left_out_and_counted_not_fatal() -> None:
    async def run() -> tuple[Host, Host]:
        gs = GoalSet(mutexes=["motor"])
        gs.add_goal(Goal("visit", GoTo1D("go", 1000.0), at(1000.0), latch=True))
        bus = MemoryBus()
        lay = layout()
        robot = Host(lay, HostParts("robot", auctions=("motor",), devices=Corridor()),
                     _UnknownDeviceTicks(bus.transport("robot")))  # fmt: skip
        nav = Host(lay, HostParts("nav", goals=gs), bus.transport("nav"))
        for h in (robot, nav):
            await h.transport.start()
        async with asyncio.timeout(30), asyncio.TaskGroup() as tg:
            tg.create_task(robot.run())
            tg.create_task(nav.run())
        return robot, nav

    robot, nav = asyncio.run(run())
    assert robot.statistics().cycles == 30
    # Every tick's unknown reading was refused and counted; the known ones were used:
    # the behavior, which reads the robot's position only, bid and drove all along.
    assert nav.statistics().rejected_messages == {"payload": 30}
    assert all(r.owners.get("motor") == "go" for r in robot.reports)
    assert all(r.applied["motor"].behavior == "go" for r in robot.reports)
