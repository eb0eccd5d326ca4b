"""The observe kind: who sends it to whom (the table), what it carries (the codec),
and what a viewer refuses."""

from __future__ import annotations

import msgpack
import pytest

from distarch.engine import ActMode
from distarch.record.live import (
    MAX_OBSERVED_BYTES,
    ObservedError,
    decode_observed,
    encode_observed,
)
from distarch.runtime import keys
from distarch.runtime import security as S
from distarch.runtime.keys import Kind
from distarch.runtime.layout import CycleSettings, Layout
from distarch.runtime.protocol import kinds as K
from distarch.runtime.signing import (
    SignatureError,
    Signer,
    Verifier,
    generate_key,
    load_private_key,
    load_public_key,
)
from distarch.view.observer import Observer


def layout(act: ActMode = ActMode.AFTER_AWARD) -> Layout:
    return Layout(
        deployment="d",
        hosts=("robot", "nav"),
        behavior_hosts=("nav",),
        mutex_hosts={"robot": ("motor",)},
        device_hosts={"robot": ("motor",)},
        clock="robot",
        cycle=CycleSettings(act=act),
    )


@pytest.mark.parametrize("act", list(ActMode))
def test_only_the_clock_publishes_observe_and_no_host_receives_it(act: ActMode) -> None:
    lay = layout(act)
    assert K.publishers(lay, Kind.OBSERVE) == ("robot",)
    for h in lay.hosts:
        assert Kind.OBSERVE not in K.subscriptions(lay, h)
        assert "observe" not in {k.value for k in K.subscriptions(lay, h)}
    # Nobody waits for a viewer: it is in no host's audience, and no name publishes it.
    assert all(lay.audience(h) <= set(lay.hosts) for h in lay.hosts)
    assert not K.may_publish(lay, "viewer", Kind.OBSERVE)
    assert not K.may_publish(lay, "nav", Kind.OBSERVE)
    # The clock may put its observe key where the policy is enforced.
    acl = S.access_control(lay, {h: "peer" for h in lay.hosts})
    (rule,) = [r for r in acl["rules"] if r["id"] == "put:robot"]
    assert keys.key("d", Kind.OBSERVE, "robot") in rule["key_exprs"]


def test_a_cycle_goes_and_comes_back_byte_for_byte() -> None:
    msgs = [("/auction", 100, b'{"a":1}'), ("/cycle", 100, b'{"cycle":3}')]
    got = decode_observed(encode_observed("robot", 3, 0.1, msgs))
    assert (got.host, got.cycle, got.t) == ("robot", 3, 0.1)
    assert got.messages == tuple(msgs)


def _pack(**body: object) -> bytes:
    base: dict[str, object] = {
        "kind": "observe", "v": 1, "host": "robot", "cycle": 0, "t": 0.0, "messages": [],
    }  # fmt: skip
    base.update(body)
    return msgpack.packb(base, use_bin_type=True)


@pytest.mark.parametrize(
    ("payload", "why"),
    [
        (b"\xc1", "msgpack"),
        (msgpack.packb([1, 2]), "not an observe"),
        (_pack(kind="tick"), "not an observe"),
        (_pack(v=2), "version"),
        (_pack(host=""), "no host"),
        (_pack(cycle=-1), "bad cycle"),
        (_pack(cycle=True), "bad cycle"),
        (_pack(t=float("nan")), "bad time"),
        (_pack(messages={"a": 1}), "no messages"),
        (_pack(messages=[["/cycle", 0]]), "not \\[topic"),
        (_pack(messages=[["/nope", 0, b"{}"]]), "unknown channel"),
        (_pack(messages=[[["/cycle"], 0, b"{}"]]), "unknown channel"),
        (_pack(messages=[["/cycle", -5, b"{}"]]), "bad log time"),
        (_pack(messages=[["/cycle", 0, "text"]]), "not bytes"),
        (b"\x00" * (MAX_OBSERVED_BYTES + 1), "over"),
    ],
)
def test_a_viewer_refuses_what_is_not_a_cycles_record(payload: bytes, why: str) -> None:
    with pytest.raises(ObservedError, match=why):
        decode_observed(payload)


class _Bus:
    """A transport that only hands the observer's handler over."""

    def __init__(self) -> None:
        self.handler: object = None
        self.keyexpr = ""

    def subscribe(self, keyexpr: str, handler: object) -> _Bus:
        self.keyexpr, self.handler = keyexpr, handler
        return self

    def close(self) -> None:
        pass


def test_the_observer_takes_the_clocks_signed_cycles_only(tmp_path) -> None:  # type: ignore[no-untyped-def]
    generate_key(tmp_path / "robot.key", tmp_path / "robot.pub")
    generate_key(tmp_path / "nav.key", tmp_path / "nav.pub")
    verifier = Verifier({"robot": load_public_key(tmp_path / "robot.pub", "robot")})
    robot = Signer(load_private_key(tmp_path / "robot.key"))
    nav = Signer(load_private_key(tmp_path / "nav.key"))
    bus = _Bus()
    got: list[int] = []
    runs: list[int] = []
    obs = Observer(bus, "d", "robot", lambda o: got.append(o.cycle), verifier=verifier,  # type: ignore[arg-type]
                   on_new_run=lambda: runs.append(len(got)))  # fmt: skip
    key = keys.key("d", Kind.OBSERVE, "robot")
    assert bus.keyexpr == key
    handler = bus.handler
    assert callable(handler)

    def send(signer: Signer, cycle: int, host: str = "robot") -> None:
        handler(key, signer.sign(key, encode_observed(host, cycle, cycle * 0.1, [])))

    send(robot, 0)
    send(robot, 1)
    send(nav, 2)  # another host's signature
    handler(key, encode_observed("robot", 2, 0.2, []))  # unsigned
    send(robot, 4)  # 2 and 3 never came
    send(robot, 0)  # the clock started again
    with pytest.raises(SignatureError):
        verifier.open("robot", key, nav.sign(key, b"x"))
    assert got == [0, 1, 4, 0]
    assert runs == [3]
    st = obs.statistics
    assert (st.cycles, st.refused, st.missed, st.runs, st.last) == (4, 2, 2, 2, 0)


def test_an_observer_may_subscribe_to_the_clocks_observe_key_and_nothing_else() -> None:
    lay = layout()
    modes: dict[str, S.Mode] = {"robot": "peer", "nav": "client"}
    acl = S.access_control(lay, modes, operators=["ops"], observers=["viewer"])
    (policy,) = [p for p in acl["policies"] if p["subjects"] == ["observer:viewer"]]
    rules = {r["id"]: r for r in acl["rules"] if r["id"] in policy["rules"]}
    observe = keys.key("d", Kind.OBSERVE, "robot")
    assert {(tuple(r["messages"]), tuple(r["flows"]), tuple(r["key_exprs"]))
            for r in rules.values()} == {
        (("declare_subscriber",), ("ingress",), (observe,)),
        (("put",), ("egress",), (observe,)),
    }  # fmt: skip
    (subject,) = [s for s in acl["subjects"] if s["id"] == "observer:viewer"]
    assert subject["cert_common_names"] == ["viewer"]
    # Members keep their own rules; an observer is no member.
    assert not any("viewer" in p["id"] and p["id"].startswith("policy:viewer") for p in
                   acl["policies"])  # fmt: skip
    with pytest.raises(ValueError, match="name of a host or an operator"):
        S.access_control(lay, modes, operators=["ops"], observers=["ops"])
    with pytest.raises(ValueError, match="name of a host"):
        S.access_control(lay, modes, observers=["nav"])
    # Without observers, the policy is what it was.
    plain = S.access_control(lay, modes)
    assert not any(r["id"].startswith("observe:") for r in plain["rules"])
