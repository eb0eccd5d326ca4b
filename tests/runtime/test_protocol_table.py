"""The one table of message kinds, and what is derived from it, agree with each other:
the keys' documentation, each host's subscriptions, the access-control policy, the
start-up audience, and what a host accepts from whom."""

from __future__ import annotations

import asyncio
import contextlib
import re

import pytest

from distarch.engine import ActMode
from distarch.runtime import keys
from distarch.runtime import security as S
from distarch.runtime.keys import Kind
from distarch.runtime.layout import CycleSettings, Layout
from distarch.runtime.protocol import kinds as K


def layout(act: ActMode = ActMode.AFTER_AWARD) -> Layout:
    return Layout(
        deployment="d",
        hosts=("robot", "arm", "cam", "nav", "nav2"),
        behavior_hosts=("nav", "nav2"),
        mutex_hosts={"robot": ("motor",), "arm": ("gripper",)},
        device_hosts={"robot": ("motor",), "cam": ("gripper",)},
        clock="robot",
        cycle=CycleSettings(act=act),
    )


def test_every_kind_but_the_token_has_a_row() -> None:
    assert {r.kind for r in K.TABLE} | {Kind.HOST} == set(Kind)
    assert len(K.TABLE) == len(Kind) - 1


def test_the_keys_doc_points_to_the_table_and_copies_none_of_it() -> None:
    # Who publishes what to whom is written once, in the table: the keys' docstring
    # refers to it, and no line of it pairs a kind with its publishers again.
    doc = keys.__doc__ or ""
    assert "protocol.kinds.TABLE" in doc
    kinds = "|".join(k.value for k in Kind if k is not Kind.HOST)
    copied = re.findall(rf"^\s*`*({kinds})`*\s{{2,}}\S.*$", doc, flags=re.M)
    assert not copied, copied
    assert "the clock" not in doc and "behavior hosts" not in doc


@pytest.mark.parametrize("act", list(ActMode))
def test_subscriptions_are_the_kinds_each_role_receives(act: ActMode) -> None:
    lay = layout(act)
    subs = {h: {k.value for k in K.subscriptions(lay, h)} for h in lay.hosts}
    common = {"hello", "tick", "stop", "resend"}
    offered = act is ActMode.WITH_REQUESTS
    assert subs["nav"] == common | {"sense", "scoring"} | (set() if offered else {"awards"})
    assert subs["arm"] == common | {"requests", "scores"}  # a mutex host only
    assert subs["cam"] == common | ({"awards", "requests"} if offered else {"awards", "commands"})
    clock = common | {"requests", "scores", "auctions", "done", "control", "awards"}
    assert subs["robot"] == clock | ({"requests"} if offered else {"commands"})


def test_the_policy_allows_exactly_the_kinds_a_host_may_publish() -> None:
    lay = layout()
    acl = S.access_control(lay, {h: "peer" for h in lay.hosts})
    for h in lay.hosts:
        (rule,) = [r for r in acl["rules"] if r["id"] == f"put:{h}"]
        own = {k for k in rule["key_exprs"] if k.endswith(f"/{h}")}
        assert own == {keys.key("d", k, h) for k in K.published_kinds(lay, h)}
        for kind in Kind:
            if kind is Kind.HOST:
                continue
            allowed = keys.key("d", kind, h) in own
            assert allowed == K.may_publish(lay, h, kind), (h, kind)


def test_only_operators_send_control_and_only_the_clock_ticks() -> None:
    lay = layout()
    assert K.may_publish(lay, "alice", Kind.CONTROL)
    assert not K.may_publish(lay, "alice", Kind.CONTROL, operators=False)
    assert not K.may_publish(lay, "alice", Kind.REQUESTS)
    assert not K.may_publish(lay, "nav", Kind.CONTROL)
    assert [h for h in lay.hosts if K.may_publish(lay, h, Kind.TICK)] == ["robot"]
    assert [h for h in lay.hosts if K.may_publish(lay, h, Kind.AUCTIONS)] == ["arm"]
    assert [h for h in lay.hosts if K.may_publish(lay, h, Kind.SENSE)] == ["cam"]
    assert all(K.may_publish(lay, h, Kind.RESEND) for h in lay.hosts)


def test_the_audience_is_who_receives_what_a_host_publishes() -> None:
    lay = layout()
    everyone = set(lay.hosts)
    assert lay.audience("robot") == everyone - {"robot"}  # its ticks
    assert lay.audience("nav") == {"robot", "arm", "cam"}  # not the other behavior host
    assert lay.audience("arm") == {"robot", "cam", "nav", "nav2"}
    assert lay.audience("cam") == {"robot", "nav", "nav2"}  # sense, done


def test_the_protocol_doc_carries_the_table_as_the_code_renders_it() -> None:
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "protocol.md").read_text()
    assert K.table_markdown() in doc


class _Recording:
    """A transport that only records what a host declares (it never delivers)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.subscribed: list[str] = []
        self.declared = asyncio.Event()

    def publish(self, key: str, payload: bytes, *, local: bool = True) -> None:
        pass

    def subscribe(self, keyexpr: str, handler: object) -> _Closing:
        self.subscribed.append(keyexpr)
        return _Closing()

    def watch_liveliness(self, keyexpr: str, handler: object) -> _Closing:
        return _Closing()

    def declare_token(self, key: str) -> _Closing:
        self.declared.set()  # run() declares its token after every subscriber
        return _Closing()


class _Closing:
    def close(self) -> None:
        pass

    def undeclare(self) -> None:
        pass


@pytest.mark.asyncio
@pytest.mark.parametrize("act", list(ActMode))
async def test_each_host_subscribes_to_its_roles_kinds_and_waits_for_their_publishers(
    act: ActMode,
) -> None:
    from distarch.runtime.host import Host, HostParts

    lay = layout(act)
    for h in lay.hosts:
        tr = _Recording(h)
        host = Host(lay, HostParts(h, auctions=lay.mutex_hosts.get(h, ())), tr)  # type: ignore[arg-type]
        task = asyncio.create_task(host.run())
        await tr.declared.wait()
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        wanted = sorted(keys.of_kind("d", k) for k in K.subscriptions(lay, h))
        assert sorted(tr.subscribed) == wanted
        # Whom it waits for, per kind, is who the table says publishes it.
        for kind, senders in host.endpoint.senders_of.items():
            assert senders == K.publishers(lay, kind)
            assert all(K.may_publish(lay, s, kind) for s in senders)


def test_publishers_are_the_roles_of_the_table() -> None:
    lay = layout()
    assert K.publishers(lay, Kind.REQUESTS) == ("nav", "nav2")
    assert K.publishers(lay, Kind.AWARDS) == ("robot", "arm")
    assert K.publishers(lay, Kind.SENSE) == K.publishers(lay, Kind.DONE) == ("cam",)
    assert K.publishers(lay, Kind.AUCTIONS) == ("arm",)
    assert K.publishers(lay, Kind.TICK) == ("robot",)
    assert K.publishers(lay, Kind.CONTROL) == ()  # operators are no hosts


def test_the_acl_puts_are_the_tables_publishers() -> None:
    lay = layout()
    for h in lay.hosts:
        assert S.allowed_kinds(lay, h) == K.published_kinds(lay, h)
        for kind in K.published_kinds(lay, h):
            assert h in K.publishers(lay, kind)


def test_the_protocol_doc_lists_every_protocol_module() -> None:
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    doc = (root / "docs" / "protocol.md").read_text()
    modules = sorted(p.name for p in (root / "distarch/runtime/protocol").glob("*.py"))
    missing = [m for m in modules if m != "__init__.py" and f"| `{m}` |" not in doc]
    assert not missing, missing
