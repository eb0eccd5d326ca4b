"""Every Zenoh key expression distarch uses, built in one place.

Layout: ``distarch/<deployment>/<kind>/<host>``. The first chunk is a fixed
prefix, so that one Zenoh network can carry other traffic; the second isolates
deployments from each other; the third names the kind of message (a phase of the
cycle, or a service); the fourth is the host that publishes it. The runtime
batches: one message per host, kind and cycle, so a subscriber takes one kind
from every host with ``distarch/<dep>/<kind>/*``.

Which kinds there are is :class:`Kind`; who publishes each, who receives it and in
which act mode is the one table, :data:`distarch.runtime.protocol.kinds.TABLE`
(rendered by :func:`~distarch.runtime.protocol.kinds.table_markdown` into
``docs/protocol.md``; it is written nowhere else). The one key that is no message is
``host``: a host's liveliness token, watched for membership.

The cycle number is never part of a key: it travels in the payload. Keys stay a
small fixed set (Zenoh can cache routes and declared publishers) and a late
message is recognised by its payload, not its key.

Every name (deployment, host) is a single chunk of ``[A-Za-z0-9_.-]``, so that no
name can inject ``/``, a wildcard, or Zenoh's ``@`` verbatim marker; builders
raise :class:`InvalidNameError` otherwise.

The module also holds :func:`intersects`, a pure re-implementation of Zenoh's
key-expression intersection for ``*`` and ``**`` that the in-memory transport
uses; the tests check it against ``zenoh.KeyExpr.intersects``.
"""

from __future__ import annotations

import enum
import functools
import re
from dataclasses import dataclass

__all__ = [
    "PREFIX",
    "InvalidKeyExprError",
    "InvalidNameError",
    "Kind",
    "ParsedKey",
    "deployment",
    "host_token",
    "host_tokens",
    "intersects",
    "key",
    "of_kind",
    "parse",
    "validate_keyexpr",
    "validate_name",
]

PREFIX = "distarch"
"""First chunk of every distarch key."""

_NAME = re.compile(r"[A-Za-z0-9_.\-]+")
_MAX_NAME = 128


class InvalidNameError(ValueError):
    """A deployment, host, mutex or behavior name that cannot be one key chunk."""


class InvalidKeyExprError(ValueError):
    """A string that is not a canonical key expression this module understands."""


class Kind(enum.StrEnum):
    """The third chunk of a key: what the message is."""

    HELLO = "hello"
    """Start-up: a host's subscribers are declared; the hosts it has heard."""
    TICK = "tick"
    """The clock opens a cycle."""
    SENSE = "sense"
    """A device host's readings of the cycle."""
    REQUESTS = "requests"
    """A behavior host's requests of the cycle."""
    SCORING = "scoring"
    """A mutex host asks for custom activation levels (only when a request needs one)."""
    SCORES = "scores"
    """A behavior host's custom activation levels."""
    AWARDS = "awards"
    """A mutex host's winners."""
    AUCTIONS = "auctions"
    """A mutex host's whole auction results, for the clock's record."""
    COMMANDS = "commands"
    """A behavior host's commands."""
    DONE = "done"
    """A device host applied the cycle's commands."""
    STOP = "stop"
    """The run ends."""
    RESEND = "resend"
    """Ask hosts to send a message of a cycle again (it was lost on the way)."""
    CONTROL = "control"
    """A person's goal change or listing, to the clock."""
    REPLY = "reply"
    """The clock's answer to a control message."""
    OBSERVE = "observe"
    """The clock's report of a cycle, for observers (viewers) outside the deployment."""
    HOST = "host"
    """Liveliness token of a host (declared once its subscribers are ready)."""


def validate_name(name: str, what: str = "name") -> str:
    """Return *name* if it can be one key chunk, else raise :class:`InvalidNameError`.

    *what* names the thing in the error message ("host", "mutex", ...).
    """
    if not isinstance(name, str):
        raise InvalidNameError(f"{what} must be a str, got {type(name).__name__}")
    if len(name) > _MAX_NAME:
        raise InvalidNameError(f"{what} {name[:20]!r}... is longer than {_MAX_NAME} characters")
    if not _NAME.fullmatch(name):
        raise InvalidNameError(
            f"{what} {name!r} must be non-empty and use only letters, digits, '_', '-' and '.'"
        )
    return name


def _kind(kind: Kind | str) -> Kind:
    try:
        return Kind(kind)
    except ValueError:
        raise InvalidNameError(f"unknown message kind {kind!r}") from None


def key(dep: str, kind: Kind | str, host: str) -> str:
    """``distarch/<dep>/<kind>/<host>``: where ``host`` publishes its ``kind`` messages."""
    k = _kind(kind)
    return "/".join(
        (PREFIX, validate_name(dep, "deployment"), k.value, validate_name(host, "host"))
    )


def of_kind(dep: str, kind: Kind | str) -> str:
    """``distarch/<dep>/<kind>/*``: ``kind`` messages from every host."""
    k = _kind(kind)
    return "/".join((PREFIX, validate_name(dep, "deployment"), k.value, "*"))


def host_token(dep: str, host: str) -> str:
    """Liveliness token key of *host*."""
    return key(dep, Kind.HOST, host)


def host_tokens(dep: str) -> str:
    """Liveliness tokens of every host (for ``watch_liveliness``)."""
    return of_kind(dep, Kind.HOST)


def deployment(dep: str) -> str:
    """Every key of deployment *dep* (for recorders and debugging)."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/**"


@dataclass(frozen=True, slots=True)
class ParsedKey:
    """A concrete distarch key taken apart by :func:`parse`."""

    deployment: str
    kind: Kind
    host: str


def parse(k: str) -> ParsedKey:
    """Take a concrete distarch key apart (e.g. a handler's key argument).

    Raises :class:`InvalidKeyExprError` if *k* was not built by this module.
    """
    chunks = k.split("/")
    if len(chunks) != 4 or chunks[0] != PREFIX:
        raise InvalidKeyExprError(f"{k!r} is not a distarch key ({PREFIX}/<dep>/<kind>/<host>)")
    try:
        kind = Kind(chunks[2])
    except ValueError:
        raise InvalidKeyExprError(f"{k!r}: unknown kind {chunks[2]!r}") from None
    try:
        for n in (chunks[1], chunks[3]):
            validate_name(n)
    except InvalidNameError as e:
        raise InvalidKeyExprError(f"{k!r}: {e}") from None
    return ParsedKey(chunks[1], kind, chunks[3])


# --- Zenoh key-expression semantics ------------------------------------------

_FORBIDDEN = frozenset("#?$")


def validate_keyexpr(keyexpr: str) -> tuple[str, ...]:
    """Check that *keyexpr* is a canonical Zenoh key expression; return its chunks.

    Supported: literal chunks, ``*`` (exactly one chunk) and ``**`` (zero or more
    chunks). Zenoh's sub-chunk wildcard ``$*`` is rejected: distarch never builds
    it, and the in-memory transport would otherwise have to mimic it too.
    Canonical means what ``zenoh.KeyExpr`` accepts without ``autocanonize``: no
    empty chunk, no ``**/**`` and no ``**/*`` (Zenoh wants ``*/**``).
    """
    if not keyexpr:
        raise InvalidKeyExprError("empty key expression")
    chunks = tuple(keyexpr.split("/"))
    prev = ""
    for c in chunks:
        if not c:
            raise InvalidKeyExprError(f"{keyexpr!r}: empty chunk")
        if _FORBIDDEN.intersection(c):
            raise InvalidKeyExprError(f"{keyexpr!r}: '#', '?' and '$' are not supported")
        if "*" in c and c not in ("*", "**"):
            raise InvalidKeyExprError(f"{keyexpr!r}: '*' must be a whole chunk")
        if prev == "**" and c in ("*", "**"):
            raise InvalidKeyExprError(f"{keyexpr!r}: not canonical ('**/{c}')")
        prev = c
    return chunks


def _verbatim(chunk: str) -> bool:
    # Zenoh 1.x: a chunk starting with '@' is verbatim: wildcards never match it.
    return chunk.startswith("@")


@functools.lru_cache(maxsize=8192)
def intersects(a: str, b: str) -> bool:
    """True if some key matches both key expressions *a* and *b* (Zenoh semantics).

    This is what Zenoh uses to route a publication on *a* to a subscriber on *b*.
    Cached: distarch uses a small, fixed set of keys.
    """
    ca, cb = validate_keyexpr(a), validate_keyexpr(b)

    @functools.cache
    def go(i: int, j: int) -> bool:
        if i == len(ca):
            return all(c == "**" for c in cb[j:])
        if j == len(cb):
            return all(c == "**" for c in ca[i:])
        x, y = ca[i], cb[j]
        if x == "**":
            # '**' matches nothing more, or swallows y (unless y is verbatim).
            return go(i + 1, j) or (not _verbatim(y) and go(i, j + 1))
        if y == "**":
            return go(i, j + 1) or (not _verbatim(x) and go(i + 1, j))
        if x == "*":
            ok = not _verbatim(y)
        elif y == "*":
            ok = not _verbatim(x)
        else:
            ok = x == y
        return ok and go(i + 1, j + 1)

    return go(0, 0)
