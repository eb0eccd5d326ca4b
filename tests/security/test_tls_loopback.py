"""Real Zenoh sessions over TLS on loopback (free ports, multicast scouting off),
configured by :mod:`distarch.runtime.security`: strangers stay out, members cannot
forge each other's keys, members' own traffic flows.

"Never arrives" is checked without sleeping: the sender publishes the forbidden
message first and then an allowed marker on the same session and path; once the
marker is in, the forbidden message would have been in before it. Where no marker
can pass (a stranger receives nothing at all), the test waits for a member on the
same listener to get the message, then awaits the stranger's event briefly.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import pytest_asyncio

from distarch.runtime import keys
from distarch.runtime import security as S
from distarch.runtime.layout import Layout
from distarch.runtime.ports import free_tcp_port
from distarch.runtime.transport import TransportError, wait_for_tokens
from distarch.runtime.zenoh_transport import ZenohSettings, ZenohTransport

T = 5.0  # timeout for what must arrive; normally milliseconds
QUIET = 0.3  # how long a stranger's inbox is watched after a member got the message

LAYOUT = Layout(
    deployment="sec",
    hosts=("robot", "arm", "nav", "nav2"),
    behavior_hosts=("nav", "nav2"),
    mutex_hosts={"robot": ("motor",), "arm": ("camera",)},
    device_hosts={"robot": ("motor", "camera")},
    clock="robot",
)
MODES: dict[str, S.Mode] = {"robot": "peer", "arm": "peer", "nav": "client", "nav2": "client"}


def k(kind: str, host: str) -> str:
    return keys.key("sec", kind, host)


@dataclass
class Inbox:
    """Keys a transport received, and a way to await one."""

    got: list[str] = field(default_factory=list)
    changed: asyncio.Event = field(default_factory=asyncio.Event)

    def __call__(self, key: str, payload: bytes) -> None:
        self.got.append(key)
        self.changed.set()

    async def wait_for(self, key: str, timeout: float = T) -> None:
        async with asyncio.timeout(timeout):
            while key not in self.got:
                self.changed.clear()
                await self.changed.wait()


def settings(
    certs: Path,
    name: str,
    *,
    listen: tuple[str, ...] = (),
    connect: tuple[str, ...] = (),
    mode: S.Mode | None = None,
    ca: str = "ca",
    password: bool = False,
    wrong_password: bool = False,
) -> ZenohSettings:
    """A secured session of ``name`` (its certificate, the given CA)."""
    m: S.Mode = mode or MODES.get(name, "client")
    pw = None
    if password:
        pw = "wrong" if wrong_password else (certs / f"{name}.password").read_text()
    creds = S.Credentials(
        str(certs / f"{ca}.pem"),
        str(certs / f"{name}.pem"),
        str(certs / f"{name}.key"),
        password=pw,
        dictionary_file=str(certs / "users.txt") if password and m != "client" else None,
    )
    extra = S.security_extra(LAYOUT, name, creds, {**MODES, name: m}, connect_timeout_ms=1000)
    return ZenohSettings(mode=m, listen=listen, connect=connect, extra=extra, open_timeout=5.0)


def tls_ep() -> str:
    return f"tls/127.0.0.1:{free_tcp_port()}"


Opener = Callable[[ZenohSettings, str], Awaitable[ZenohTransport]]


@pytest_asyncio.fixture
async def opener() -> AsyncIterator[Opener]:
    """Opens transports and closes them all at the end."""
    opened: list[ZenohTransport] = []

    async def open_(s: ZenohSettings, name: str) -> ZenohTransport:
        t = ZenohTransport(s, name=name)
        await t.start()
        opened.append(t)
        return t

    yield open_
    for t in reversed(opened):
        await t.close()


async def _deployment(
    certs: Path, opener: Opener, password: bool = False
) -> tuple[dict[str, ZenohTransport], dict[str, Inbox], str]:
    """robot and arm (peers, listening, with the policy), nav a client of robot and nav2
    of arm; each subscribes to the whole deployment; all tokens seen by all peers."""
    e1, e2 = tls_ep(), tls_ep()
    spec = {
        "robot": settings(certs, "robot", listen=(e1,), password=password),
        "arm": settings(certs, "arm", listen=(e2,), connect=(e1,), password=password),
        "nav": settings(certs, "nav", connect=(e1,), password=password),
        "nav2": settings(certs, "nav2", connect=(e2,), password=password),
    }
    ts = {h: await opener(s, h) for h, s in spec.items()}
    boxes = {h: Inbox() for h in ts}
    for h, t in ts.items():
        t.subscribe(keys.deployment("sec"), boxes[h])
    for h, t in ts.items():
        t.declare_token(keys.host_token("sec", h))
    every = [keys.host_token("sec", h) for h in ts]
    for h in ts:
        await wait_for_tokens(ts[h], keys.host_tokens("sec"), every, T)
    return ts, boxes, e1


@pytest.mark.asyncio
async def test_strangers_cannot_join(certs: Path, opener: Opener) -> None:
    ep = tls_ep()
    robot = await opener(settings(certs, "robot", listen=(ep,)), "robot")
    nav = await opener(settings(certs, "nav", connect=(ep,)), "nav")
    # A client with a certificate from another CA, one with no certificate at all,
    # and a plain tcp client: no session.
    for s in (
        settings(certs, "evil", connect=(ep,), ca="evil-ca"),
        settings(certs, "evil", connect=(ep,), ca="ca"),  # trusts us; we do not trust it
        ZenohSettings(mode="client", connect=(ep,), extra={"connect/timeout_ms": 500}),
        ZenohSettings(mode="client", connect=("tcp/" + ep[4:],)),
    ):
        with pytest.raises(TransportError, match="cannot open"):
            await opener(s, "stranger")
    # A stranger peer opens (peers keep retrying) but never gets in: nothing it sends
    # arrives, nothing sent reaches it.
    evil = await opener(settings(certs, "evil", connect=(ep,), mode="peer", ca="evil-ca"), "evil")
    box_robot, box_nav, box_evil = Inbox(), Inbox(), Inbox()
    robot.subscribe(keys.deployment("sec"), box_robot)
    nav.subscribe(keys.deployment("sec"), box_nav)
    evil.subscribe("**", box_evil)
    await wait_for_tokens(robot, keys.host_tokens("sec"), [], T)
    nav.declare_token(keys.host_token("sec", "nav"))
    await wait_for_tokens(robot, keys.host_tokens("sec"), [keys.host_token("sec", "nav")], T)
    evil.publish(k("tick", "robot"), b"forged", local=False)
    robot.publish(k("tick", "robot"), b"t")
    await box_nav.wait_for(k("tick", "robot"))
    with pytest.raises(TimeoutError):
        await box_evil.wait_for(k("tick", "robot"), QUIET)
    assert box_robot.got == [k("tick", "robot")]  # its own only
    assert box_nav.got == [k("tick", "robot")]


@pytest.mark.asyncio
async def test_a_signed_certificate_of_no_member_gets_nothing(certs: Path, opener: Opener) -> None:
    """``intruder`` has a certificate of the deployment's CA but is not in the layout:
    it connects, and the policy denies it everything."""
    ep = tls_ep()
    robot = await opener(settings(certs, "robot", listen=(ep,)), "robot")
    nav = await opener(settings(certs, "nav", connect=(ep,)), "nav")
    intruder = await opener(settings(certs, "intruder", connect=(ep,)), "intruder")
    box_robot, box_nav, box_intr = Inbox(), Inbox(), Inbox()
    robot.subscribe(keys.deployment("sec"), box_robot)
    nav.subscribe(keys.deployment("sec"), box_nav)
    intruder.subscribe("**", box_intr)
    seen_by_intruder: list[str] = []
    intruder.watch_liveliness("**", lambda key, alive: seen_by_intruder.append(key))
    intruder.declare_token(keys.host_token("sec", "intruder"))
    nav.declare_token(keys.host_token("sec", "nav"))
    await wait_for_tokens(robot, keys.host_tokens("sec"), [keys.host_token("sec", "nav")], T)
    intruder.publish(k("awards", "robot"), b"forged", local=False)
    intruder.publish(k("hello", "intruder"), b"hi", local=False)
    robot.publish(k("awards", "robot"), b"winners")
    await box_nav.wait_for(k("awards", "robot"))
    with pytest.raises(TimeoutError):
        await box_intr.wait_for(k("awards", "robot"), QUIET)
    assert box_robot.got == [k("awards", "robot")]  # its own; neither of the intruder's
    assert box_nav.got == [k("awards", "robot")]
    assert seen_by_intruder == [keys.host_token("sec", "intruder")]  # its own token only
    robot_tokens: list[str] = []
    robot.watch_liveliness(keys.host_tokens("sec"), lambda key, alive: robot_tokens.append(key))
    await wait_for_tokens(robot, keys.host_tokens("sec"), [keys.host_token("sec", "nav")], T)
    assert keys.host_token("sec", "intruder") not in robot_tokens


@pytest.mark.asyncio
async def test_members_cannot_forge_each_others_keys(certs: Path, opener: Opener) -> None:
    ts, boxes, _ = await _deployment(certs, opener)
    # nav (a client of robot) forges robot's and arm's awards and nav2's requests,
    # then sends its own requests: robot and arm (through robot) get only its own.
    for forged in (k("awards", "robot"), k("awards", "arm"), k("requests", "nav2")):
        ts["nav"].publish(forged, b"forged", local=False)
    ts["nav"].publish(k("requests", "nav"), b"own", local=False)
    # arm (a listening mutex host) forges robot's awards and a tick, then sends its own.
    ts["arm"].publish(k("awards", "robot"), b"forged", local=False)
    ts["arm"].publish(k("tick", "robot"), b"forged", local=False)
    ts["arm"].publish(k("awards", "arm"), b"own", local=False)
    for h in ("robot", "arm", "nav2"):
        await boxes[h].wait_for(k("requests", "nav"))
    for h in ("robot", "nav"):
        await boxes[h].wait_for(k("awards", "arm"))
    assert boxes["robot"].got.count(k("awards", "robot")) == 0
    assert k("tick", "robot") not in boxes["robot"].got
    assert k("awards", "robot") not in boxes["nav"].got
    assert k("tick", "robot") not in boxes["nav"].got
    assert k("requests", "nav2") not in boxes["robot"].got + boxes["arm"].got
    assert boxes["arm"].got.count(k("awards", "arm")) == 0  # nav's forgery; arm's own is remote
    # robot's own awards reach everyone: through arm, to nav2 as well.
    ts["robot"].publish(k("awards", "robot"), b"own", local=False)
    ts["robot"].publish(k("hello", "robot"), b"own", local=False)  # the marker
    for h in ("arm", "nav", "nav2"):
        await boxes[h].wait_for(k("hello", "robot"))
    assert boxes["arm"].got.count(k("awards", "robot")) == 1
    assert boxes["nav"].got.count(k("awards", "robot")) == 1
    # The limit of hop-by-hop control: a client trusts the listener it attaches to.
    # arm relays for nav2, and its forgeries reached nav2 (and only nav2).
    assert boxes["nav2"].got.count(k("awards", "robot")) == 2
    # A forged liveliness token (nav declaring robot's) is not seen by the others.
    ts["nav"].declare_token(keys.host_token("sec", "robot2"))
    ts["nav"].declare_token(keys.host_token("sec", "nav-b"))
    ts["nav2"].declare_token(keys.host_token("sec", "nav2-b"))
    seen: list[str] = []
    ts["arm"].watch_liveliness(keys.host_tokens("sec"), lambda key, alive: seen.append(key))
    await wait_for_tokens(ts["arm"], keys.host_tokens("sec"), [keys.host_token("sec", "nav")], T)
    assert not {keys.host_token("sec", h) for h in ("robot2", "nav-b", "nav2-b")} & set(seen)


@pytest.mark.asyncio
async def test_user_and_password_on_top_of_tls(certs: Path, opener: Opener) -> None:
    ts, boxes, ep = await _deployment(certs, opener, password=True)
    ts["nav"].publish(k("requests", "nav"), b"own", local=False)
    await boxes["arm"].wait_for(k("requests", "nav"))
    # nav2's certificate and key, the right CA, a wrong password: no session.
    with pytest.raises(TransportError, match="cannot open"):
        await opener(
            settings(certs, "nav2", connect=(ep,), password=True, wrong_password=True), "x"
        )
    # No password at all, while the listener demands one: no session either.
    with pytest.raises(TransportError, match="cannot open"):
        await opener(settings(certs, "nav2", connect=(ep,)), "x")


@pytest.mark.asyncio
@pytest.mark.parametrize("name", ["robot", "nav"])
async def test_a_block_ends_under_the_access_policy(certs: Path, opener: Opener, name: str) -> None:
    """``receive: channels``: a block ends by the waker's put on the channel's own
    ``~wake`` key, to this session only. The access policy denies every key it does not
    name, so that put must not be one it filters (else a host blocked on a phase would
    never see a deadline, nor a host's death). Run off the loop thread, bounded, so a
    block that never ends fails the test instead of hanging it."""
    ep = tls_ep()
    robot_s = dataclasses.replace(settings(certs, "robot", listen=(ep,)), receive="channels")
    robot = await opener(robot_s, "robot")
    nav_s = dataclasses.replace(settings(certs, "nav", connect=(ep,)), receive="channels")
    nav = await opener(nav_s, "nav")
    me = {"robot": robot, "nav": nav}[name]
    # What each takes: the robot the behavior hosts' requests, nav the clock's ticks.
    kind = "requests" if name == "robot" else "tick"
    got: list[str] = []
    me.subscribe(keys.of_kind("sec", kind), lambda key, p: got.append(key))
    for _ in range(3):
        took = await asyncio.wait_for(
            asyncio.to_thread(me.block, keys.of_kind("sec", kind), 0.05), T
        )
        assert took is False  # the wake-ups are no messages
    assert got == []
