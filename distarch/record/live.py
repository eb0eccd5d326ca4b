"""A cycle's record on the wire, for viewers: what the ``observe`` kind carries.

The clock host publishes, while a viewer subscribes (see
:class:`~distarch.runtime.observe.ObservePublisher`), each cycle's messages exactly as
the run record gets them (:class:`~distarch.record.channels.RecordChannels`: the same
topics, log times and JSON bytes). The payload is a msgpack map::

    {"kind": "observe", "v": 1, "host": <clock>, "cycle": n, "t": t,
     "messages": [[topic, log time ns, JSON bytes], ...]}

With signing on, the signature follows it like any message's
(:mod:`distarch.runtime.signing`). :func:`decode_observed` checks everything a viewer
relies on and raises :class:`ObservedError` otherwise: a viewer shows junk as nothing.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgpack

from .channels import CHANNELS, Message

__all__ = [
    "LIVE_VERSION",
    "MAX_OBSERVED_BYTES",
    "Observed",
    "ObservedError",
    "decode_observed",
    "encode_observed",
    "observed_in_record",
]

LIVE_VERSION = 1
"""Bumped when the payload changes shape."""
MAX_OBSERVED_BYTES = 4 << 20
"""The largest payload a viewer takes (the protocol's limit for any message)."""
_TOPICS = frozenset(CHANNELS)


class ObservedError(ValueError):
    """A payload that is not a cycle's record from this distarch."""


@dataclass(frozen=True)
class Observed:
    """One cycle's record, as a viewer receives it."""

    host: str
    """The clock host that sent it."""
    cycle: int
    t: float
    messages: tuple[Message, ...]


def encode_observed(host: str, cycle: int, t: float, messages: Iterable[Message]) -> bytes:
    """The payload of cycle ``cycle``'s messages (as the record got them)."""
    body = {
        "kind": "observe",
        "v": LIVE_VERSION,
        "host": host,
        "cycle": cycle,
        "t": t,
        "messages": [[topic, ns, data] for topic, ns, data in messages],
    }
    out: bytes = msgpack.packb(body, use_bin_type=True)
    return out


def decode_observed(payload: bytes) -> Observed:
    """The cycle a payload carries; :class:`ObservedError` if it is not one."""
    if len(payload) > MAX_OBSERVED_BYTES:
        raise ObservedError(f"payload of {len(payload)} bytes, over {MAX_OBSERVED_BYTES}")
    try:
        body: Any = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as e:  # msgpack's errors have no common base worth naming
        raise ObservedError(f"not msgpack ({type(e).__name__})") from None
    if not isinstance(body, dict) or body.get("kind") != "observe":
        raise ObservedError("not an observe message")
    if body.get("v") != LIVE_VERSION:
        raise ObservedError(f"version {body.get('v')!r}, not {LIVE_VERSION}")
    host, cycle, t, items = body.get("host"), body.get("cycle"), body.get("t"), body.get("messages")
    if not isinstance(host, str) or not host:
        raise ObservedError("no host")
    if not isinstance(cycle, int) or isinstance(cycle, bool) or cycle < 0:
        raise ObservedError(f"bad cycle {cycle!r}")
    if not isinstance(t, int | float) or isinstance(t, bool) or not math.isfinite(t):
        raise ObservedError(f"bad time {t!r}")
    if not isinstance(items, list):
        raise ObservedError("no messages")
    messages: list[Message] = []
    for item in items:
        if not (isinstance(item, list) and len(item) == 3):
            raise ObservedError("a message is not [topic, log time, data]")
        topic, ns, data = item
        if not isinstance(topic, str) or topic not in _TOPICS:
            raise ObservedError(f"unknown channel {topic!r}")
        if not isinstance(ns, int) or isinstance(ns, bool) or ns < 0:
            raise ObservedError(f"bad log time {ns!r} on {topic}")
        if not isinstance(data, bytes):
            raise ObservedError(f"{topic}: data is not bytes")
        messages.append((topic, ns, data))
    return Observed(host, cycle, float(t), tuple(messages))


def observed_in_record(path: str | Path, host: str) -> list[Observed]:
    """A record's cycles as a viewer would have received them (each cycle's messages,
    from the one after the previous ``/cycle`` marker to its own), for a viewer that
    fills in, from the finished record, the cycles it missed live. Raises
    :class:`ObservedError` for a file that is not a readable record."""
    from mcap.reader import make_reader

    opening = {"/meta", "/end", "/scene/world"}
    out: list[Observed] = []
    batch: list[Message] = []
    try:
        with Path(path).open("rb") as f:
            for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
                topic = channel.topic
                if topic in opening or topic not in _TOPICS:
                    continue
                batch.append((topic, message.log_time, bytes(message.data)))
                if topic == "/cycle":
                    marker = json.loads(message.data)
                    out.append(Observed(host, int(marker["cycle"]), float(marker["t"]),
                                        tuple(batch)))  # fmt: skip
                    batch = []
    except Exception as e:  # mcap's and json's errors, a missing file: one kind here
        raise ObservedError(f"{path}: not a readable record ({type(e).__name__}: {e})") from None
    return out
