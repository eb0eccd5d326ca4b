"""The checks before filing (who may speak here, on which key, of which kind) and the
book of refusals a host keeps and reports.

``docs/protocol.md``, "What a host refuses": the key must be a distarch key of this
deployment naming one of its hosts (or a listed operator) other than this one; the
payload's ``host`` must be the key's; that host's roles must allow the kind
(:func:`.kinds.may_publish`). What is refused is counted by reason, the first of each
reason logged, and kept per (reason, sender) until the host's next message to the
clock carries it (``refused``). Pure: no I/O, no clock.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from .. import keys
from ..layout import Layout
from ..messages import RefusalItem
from . import kinds as K

__all__ = ["MAX_KEPT", "Refusals", "Senders"]

MAX_KEPT = 64
"""Distinct (reason, sender) entries kept between two reports (a flood of senders is
counted under one entry, ``*``)."""
MAX_KEYS = 4096
"""Keys whose sender is remembered (the key set of a deployment is small)."""


class Senders:
    """Who sent a message, by its key, and whether they may send its kind here."""

    def __init__(self, layout: Layout, me: str, operators: Iterable[str] | None) -> None:
        self.layout = layout
        self.me = me
        self.operators = None if operators is None else frozenset(operators)
        self._by_key: dict[str, str] = {}
        self._may_send: dict[str, set[str]] = {}
        self.passed: dict[str, str] = {}
        """Key -> the kind of the last message that passed :meth:`check` on it, named
        its key's host and was not :meth:`relabeled`: the next such message needs
        neither (the hot path's one look-up)."""

    def passes(self, key: str, kind: str) -> None:
        """A message of ``kind`` passed both checks on ``key`` (see :attr:`passed`)."""
        if key in self.passed or len(self.passed) < MAX_KEYS:
            self.passed[key] = kind

    def of_key(self, key: str) -> tuple[str | None, tuple[str, str, str] | None]:
        """(the host or operator ``key`` names, ``None``) if it may speak here, else
        (``None``, (reason, detail, sender)) to refuse."""
        host = self._by_key.get(key)
        if host is not None:
            return host, None
        try:
            parsed = keys.parse(key)
        except keys.InvalidKeyExprError as e:
            return None, ("key", str(e), "?")
        host = parsed.host
        ok = parsed.deployment == self.layout.deployment
        if ok and host not in self.layout.hosts:
            # A person's session: anyone (security off), or only listed operators.
            ok = self.operators is None or host in self.operators
        if ok and host == self.me:
            ok = False  # this host's own messages never come back from the network
        if not ok:
            return None, ("role", f"{key}: {host!r} may not send here", host)
        if len(self._by_key) < MAX_KEYS:
            self._by_key[key] = host
        return host, None

    def check(self, key: str, host: str, named: str, kind: str) -> tuple[str, str] | None:
        """A decoded message of ``kind`` naming ``named`` came on ``host``'s ``key``:
        (reason, detail) to refuse it, or ``None``."""
        if named != host:
            return "sender", f"{key}: a {kind} message naming {named!r} on {host}'s key"
        allowed = self._may_send.setdefault(host, set())
        if kind not in allowed:
            if not K.may_publish(self.layout, host, kind):
                return "role", f"{key}: {host!r} may not send {kind}"
            allowed.add(kind)
        return None

    @staticmethod
    def relabeled(key: str, kind: str, host: str) -> bool:
        """Whether the message came under another kind's key of its sender: Zenoh 1.10
        was seen to deliver samples with a wrong middle chunk after a link came back;
        the payload's kind is the message's (signed, when signing is on)."""
        return not key.endswith(f"/{kind}/{host}")


class Refusals:
    """Refused messages: counted by reason since the start, and kept per (reason,
    sender) until the next report."""

    def __init__(self) -> None:
        self.counts: Counter[str] = Counter()
        self._kept: dict[tuple[str, str], int] = {}
        self._detail: dict[tuple[str, str], str] = {}

    def refuse(self, reason: str, detail: str, sender: str = "?") -> bool:
        """Count one refusal; True if it is the first of its reason (to log)."""
        self.counts[reason] += 1
        k = (reason, sender)
        if k in self._kept:
            self._kept[k] += 1
        elif len(self._kept) < MAX_KEPT:
            self._kept[k] = 1
            self._detail[k] = detail[:200]
        else:  # a flood of distinct senders: counted under one entry
            k = (reason, "*")
            self._kept[k] = self._kept.get(k, 0) + 1
            self._detail.setdefault(k, "(more senders)")
        return self.counts[reason] == 1

    def take(self) -> list[RefusalItem]:
        """The refusals since the last report, as ``refused`` items (then forgotten)."""
        if not self._kept:
            return []
        out: list[RefusalItem] = [
            {"reason": r, "sender": snd, "count": n, "detail": self._detail[(r, snd)]}
            for (r, snd), n in sorted(self._kept.items())
        ]
        self._kept.clear()
        self._detail.clear()
        return out
