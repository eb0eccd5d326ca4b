"""The checks before filing and the book of refusals (``docs/protocol.md``, "What a
host refuses": key, role, sender), driven with scripted keys: no transport."""

from __future__ import annotations

from distarch.runtime.layout import Layout
from distarch.runtime.protocol.refusals import MAX_KEPT, Refusals, Senders

LAYOUT = Layout(
    deployment="d",
    hosts=("robot", "nav"),
    behavior_hosts=("nav",),
    mutex_hosts={"robot": ("motor",)},
    device_hosts={"robot": ("motor",)},
    clock="robot",
)


def test_a_key_must_name_another_host_of_this_deployment_or_an_operator() -> None:
    s = Senders(LAYOUT, "robot", operators=["alice"])
    assert s.of_key("distarch/d/requests/nav") == ("nav", None)
    assert s.of_key("distarch/d/control/alice") == ("alice", None)
    assert s.of_key("distarch/d/control/mallory")[1] == (
        "role", "distarch/d/control/mallory: 'mallory' may not send here", "mallory")  # fmt: skip
    assert s.of_key("distarch/other/requests/nav")[1][0] == "role"  # type: ignore[index]
    assert s.of_key("distarch/d/tick/robot")[1][0] == "role"  # type: ignore[index]
    assert s.of_key("not a key")[1][0] == "key"  # type: ignore[index]
    anyone = Senders(LAYOUT, "robot", operators=None)  # security off
    assert anyone.of_key("distarch/d/control/mallory") == ("mallory", None)


def test_the_payload_names_the_keys_host_and_its_roles_allow_the_kind() -> None:
    s = Senders(LAYOUT, "robot", operators=None)
    key = "distarch/d/requests/nav"
    assert s.check(key, "nav", "nav", "requests") is None
    assert s.check(key, "nav", "robot", "requests") == (
        "sender", f"{key}: a requests message naming 'robot' on nav's key")  # fmt: skip
    assert s.check(key, "nav", "nav", "tick") == ("role", f"{key}: 'nav' may not send tick")
    assert s.relabeled("distarch/d/hello/nav", "requests", "nav")
    assert not s.relabeled(key, "requests", "nav")


def test_refusals_are_counted_kept_per_sender_and_reported_once() -> None:
    r = Refusals()
    assert r.refuse("stale", "requests of cycle 1", "nav")  # the first: logged
    assert not r.refuse("stale", "requests of cycle 2", "nav")
    assert r.refuse("epoch", "old", "nav")
    assert r.take() == [
        {"reason": "epoch", "sender": "nav", "count": 1, "detail": "old"},
        {"reason": "stale", "sender": "nav", "count": 2, "detail": "requests of cycle 1"},
    ]
    assert r.take() == [] and r.counts == {"stale": 2, "epoch": 1}


def test_a_flood_of_senders_is_kept_under_one_entry() -> None:
    r = Refusals()
    for i in range(MAX_KEPT + 10):
        r.refuse("role", "x" * 500, f"s{i}")
    items = r.take()
    assert len(items) == MAX_KEPT + 1
    (flood,) = [i for i in items if i["sender"] == "*"]
    assert flood == {"reason": "role", "sender": "*", "count": 10, "detail": "(more senders)"}
    assert all(len(str(i["detail"])) <= 200 for i in items)
