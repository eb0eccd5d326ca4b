"""The settings of one Zenoh session, and the ``zenoh.Config`` built from them.

Everything a session is opened with is explicit here (mode, endpoints, scouting,
lease, congestion control, timeouts): nothing is read from the environment nor left
to Zenoh's defaults for listening and scouting. The session at work (threads,
callbacks, publications) is :mod:`distarch.runtime.zenoh_transport`, which
re-exports these names; they are apart so the choices a deployment makes, and why
each default is what it is, read on their own.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import zenoh

from distarch.runtime import keys

__all__ = ["Mode", "ZenohSettings", "build_config"]

Mode = Literal["peer", "client", "router"]


@dataclass(frozen=True)
class ZenohSettings:
    """Explicit settings of one Zenoh session (nothing is read from the environment).

    Defaults suit hosts on one machine: a peer that listens nowhere and connects
    nowhere (set *listen* / *connect*), no multicast scouting (tests and
    deployments must not find strangers on the LAN), a 1 s lease so that a
    frozen process or a cut link is noticed within about a second (a killed
    process is noticed within milliseconds: its socket closes).
    """

    mode: Mode = "peer"
    """Zenoh mode. Behavior hosts that need not accept connections should be
    ``client`` with no listeners (access control is enforced where one listens)."""
    listen: tuple[str, ...] = ()
    """Endpoints to listen on, e.g. ``("tcp/127.0.0.1:7447",)``. Empty: none (Zenoh's
    own default, ``tcp/[::]:0`` on every interface, is never used)."""
    connect: tuple[str, ...] = ()
    """Endpoints to connect to."""
    multicast_scouting: bool = False
    """UDP multicast discovery of peers and routers."""
    gossip: bool | None = None
    """Gossip scouting: peers tell each other about the peers they know, so that
    peers that all connect to one 'seed' end up fully meshed (peer mode routes
    only over direct links). None keeps Zenoh's default (on)."""
    scouting_delay_ms: int | None = 0
    """``scouting/delay``: how long ``zenoh.open`` (so ``start()``) waits for peers.
    Zenoh's default is 500 ms, and measured here a quarter of peer opens waited the
    full 500 ms although the link to the connect endpoint came up within 3 ms. 0
    returns at once, links come up in the background: readiness is established
    with liveliness tokens anyway (see ``transport.wait_for_tokens``). None keeps
    Zenoh's default."""
    lease_ms: int = 1000
    """``transport/link/tx/lease``: a silent link is closed after this long (the same
    everywhere: a link expires on the other side's; 50 ms flapped under load)."""
    keep_alive: int = 4
    """``transport/link/tx/keep_alive``: keep-alives sent per lease."""
    namespace: str | None = None
    """Prefix added by Zenoh to every key of this session (isolation, not security)."""
    batch: bool = True
    """Merge bursts of samples into one loop wake-up (see :mod:`.zenoh_transport`)."""
    max_batch: int = 1024
    """At most this many samples per loop callback, so a flood cannot starve the loop."""
    connect_retry_ms: tuple[int, int] = (50, 1000)
    """``connect/retry``: first and longest wait (ms) before trying a ``connect``
    endpoint again (Zenoh's default, 1 s, delayed the first cycle of hosts started
    together by a whole second)."""
    open_timeout: float = 10.0
    """Seconds ``start()`` waits for ``zenoh.open``."""
    close_timeout: float = 2.0
    """Seconds ``close()`` waits for ``session.close`` before giving up on it."""
    congestion: Literal["drop", "block"] = "drop"
    """What a publication does when a link's queue is full (a congested, stalled or
    silently cut peer). ``drop`` (the default; rmw_zenoh's choice too) drops it for
    that link only, after Zenoh's short ``wait_before_drop``: no publisher, and no
    event loop, waits on a peer's link; distarch's hosts ask again for what they
    miss (``resend``). ``block`` waits until there is room: nothing is lost, but one
    stalled link stalls every publication of the session (Zenoh closes a link whose
    queue stays full for ``.../block/wait_before_close``, 5 s by default)."""
    receive: Literal["loop", "channels"] = "loop"
    """How samples reach the host. ``loop`` (the default): a callback on Zenoh's
    thread hands each burst of samples to the event loop (``call_soon_threadsafe``),
    so every subscriber works whatever the host awaits. ``channels``: no Python runs
    on Zenoh's threads; each subscription has a Zenoh FIFO channel, and a host
    waiting for a phase blocks its thread on that kind's channel
    (:meth:`ZenohTransport.block`, at most until the timeout its caller gives: a
    realtime phase's deadline), drained otherwise every
    :data:`~distarch.runtime.zenoh_transport.PUMP_EVERY` seconds. Half the CPU of
    Zenoh's receiving threads (bench/README.md)."""
    extra: Mapping[str, Any] = field(default_factory=dict)
    """More configuration, path -> JSON value, inserted last (TLS, access control,
    ``connect/retry`` as a whole object, ...)."""

    def __post_init__(self) -> None:
        if self.mode not in ("peer", "client", "router"):
            raise ValueError(f"mode must be peer, client or router, not {self.mode!r}")
        if self.lease_ms <= 0 or self.keep_alive <= 0:
            raise ValueError("lease_ms and keep_alive must be positive")
        if self.max_batch <= 0:
            raise ValueError("max_batch must be positive")
        if self.receive not in ("loop", "channels"):
            raise ValueError(f"receive must be loop or channels, not {self.receive!r}")
        if not 0 < self.connect_retry_ms[0] <= self.connect_retry_ms[1]:
            raise ValueError("connect_retry_ms must be (first, longest) with 0 < first <= longest")
        if self.namespace is not None:
            keys.validate_keyexpr(self.namespace)
            if "*" in self.namespace:
                raise ValueError(f"namespace {self.namespace!r} must not contain wildcards")


def build_config(settings: ZenohSettings) -> zenoh.Config:
    """The ``zenoh.Config`` for *settings*.

    Every value is inserted explicitly as JSON, so the session never depends on
    ``ZENOH_CONFIG`` or on Zenoh's defaults for listening and scouting.
    """
    conf = zenoh.Config()
    values: dict[str, Any] = {
        "mode": settings.mode,
        "listen/endpoints": list(settings.listen),
        "connect/endpoints": list(settings.connect),
        "scouting/multicast/enabled": settings.multicast_scouting,
        "transport/link/tx/lease": settings.lease_ms,
        "transport/link/tx/keep_alive": settings.keep_alive,
    }
    first, longest = settings.connect_retry_ms
    # The whole object: zenoh refuses a single path inside it (zenoh-notes).
    values["connect/retry"] = {
        "period_init_ms": first,
        "period_max_ms": longest,
        "period_increase_factor": 2,
    }
    if settings.gossip is not None:
        values["scouting/gossip/enabled"] = settings.gossip
    if settings.scouting_delay_ms is not None:
        values["scouting/delay"] = settings.scouting_delay_ms
    if settings.namespace is not None:
        values["namespace"] = settings.namespace
    values.update(settings.extra)
    for path, value in values.items():
        conf.insert_json5(path, json.dumps(value))
    return conf
