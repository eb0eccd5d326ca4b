"""Every Zenoh key expression distarch uses, built in one place.

Layout: ``distarch/<deployment>/<phase>/<...>``. The first chunk is a fixed
prefix, so that one Zenoh network can carry other traffic; the second isolates
deployments from each other; the third names the phase of the control cycle (or
the service) and tells every subscriber at a glance what a message is.

=========  ==========================================  ===============================
phase      key                                         published by -> to
=========  ==========================================  ===============================
tick       ``distarch/<dep>/tick``                     clock -> every host
request    ``distarch/<dep>/request/<mutex>/<beh>``    behavior host -> mutex host
maxima     ``distarch/<dep>/maxima/<mutex_host>``      mutex host -> other mutex hosts
award      ``distarch/<dep>/award/<mutex>``            mutex host -> behavior hosts
command    ``distarch/<dep>/command/<mutex>/<beh>``    behavior host -> actuator
ack        ``distarch/<dep>/ack/<host>``               every host -> clock
control    ``distarch/<dep>/control``                  operator -> every host (goals)
host       ``distarch/<dep>/host/<host>``              liveliness token of a host
=========  ==========================================  ===============================

The cycle number is never part of a key: it travels in the payload. Keys in the
key space stay a small fixed set (Zenoh can then cache routes and declared
publishers) and a late message is recognised by its payload, not its key.

Every name (deployment, host, mutex, behavior) is a single chunk of
``[A-Za-z0-9_.-]``, so that no name can inject ``/``, a wildcard, or Zenoh's
``@`` verbatim marker; builders raise :class:`InvalidNameError` otherwise.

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
    "ParsedKey",
    "Phase",
    "ack",
    "acks",
    "award",
    "awards",
    "command",
    "commands",
    "control",
    "deployment",
    "host_token",
    "host_tokens",
    "intersects",
    "maxima",
    "maxima_all",
    "parse",
    "request",
    "requests",
    "tick",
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


class Phase(enum.StrEnum):
    """The third chunk of a key: what the message is."""

    TICK = "tick"
    """Start of a cycle; payload carries the cycle number."""
    REQUEST = "request"
    """A behavior's activation request for a mutex."""
    MAXIMA = "maxima"
    """A mutex host's local maxima, shared with the other mutex hosts."""
    AWARD = "award"
    """The winner of a mutex for a cycle."""
    COMMAND = "command"
    """The winning behavior's command for the actuator behind a mutex."""
    ACK = "ack"
    """A host's end-of-cycle acknowledgement."""
    CONTROL = "control"
    """Operator messages: goals added or removed."""
    HOST = "host"
    """Liveliness token of a host (declared once its subscribers are ready)."""


# How many name chunks follow the phase chunk, for parse().
_ARITY: dict[Phase, int] = {
    Phase.TICK: 0,
    Phase.REQUEST: 2,
    Phase.MAXIMA: 1,
    Phase.AWARD: 1,
    Phase.COMMAND: 2,
    Phase.ACK: 1,
    Phase.CONTROL: 0,
    Phase.HOST: 1,
}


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


def _key(dep: str, phase: Phase, *names: tuple[str, str]) -> str:
    chunks = [PREFIX, validate_name(dep, "deployment"), phase.value]
    chunks.extend(validate_name(value, what) for what, value in names)
    return "/".join(chunks)


# --- concrete keys (publish / declare_token) ---------------------------------


def tick(dep: str) -> str:
    """Key of the cycle tick of deployment *dep*."""
    return _key(dep, Phase.TICK)


def request(dep: str, mutex: str, behavior: str) -> str:
    """Key on which *behavior* sends its activation request for *mutex*."""
    return _key(dep, Phase.REQUEST, ("mutex", mutex), ("behavior", behavior))


def maxima(dep: str, mutex_host: str) -> str:
    """Key on which mutex host *mutex_host* shares its local maxima."""
    return _key(dep, Phase.MAXIMA, ("host", mutex_host))


def award(dep: str, mutex: str) -> str:
    """Key on which the award (winner) of *mutex* is announced."""
    return _key(dep, Phase.AWARD, ("mutex", mutex))


def command(dep: str, mutex: str, behavior: str) -> str:
    """Key on which *behavior*, having won *mutex*, sends its command."""
    return _key(dep, Phase.COMMAND, ("mutex", mutex), ("behavior", behavior))


def ack(dep: str, host: str) -> str:
    """Key on which *host* acknowledges the end of its part of a cycle."""
    return _key(dep, Phase.ACK, ("host", host))


def control(dep: str) -> str:
    """Key of operator control messages (goal add/remove) of *dep*."""
    return _key(dep, Phase.CONTROL)


def host_token(dep: str, host: str) -> str:
    """Liveliness token key of *host*."""
    return _key(dep, Phase.HOST, ("host", host))


# --- wildcard forms (subscribe / watch_liveliness) ---------------------------


def deployment(dep: str) -> str:
    """Every key of deployment *dep* (for recorders and debugging)."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/**"


def requests(dep: str, mutex: str | None = None) -> str:
    """Requests for *mutex* from any behavior, or for any mutex if *mutex* is None."""
    m = "*" if mutex is None else validate_name(mutex, "mutex")
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.REQUEST.value}/{m}/*"


def maxima_all(dep: str) -> str:
    """Maxima from every mutex host."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.MAXIMA.value}/*"


def awards(dep: str) -> str:
    """Awards of every mutex."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.AWARD.value}/*"


def commands(dep: str, mutex: str | None = None) -> str:
    """Commands for *mutex* from any behavior, or for any mutex if *mutex* is None."""
    m = "*" if mutex is None else validate_name(mutex, "mutex")
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.COMMAND.value}/{m}/*"


def acks(dep: str) -> str:
    """Acks of every host."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.ACK.value}/*"


def host_tokens(dep: str) -> str:
    """Liveliness tokens of every host (for ``watch_liveliness``)."""
    return f"{PREFIX}/{validate_name(dep, 'deployment')}/{Phase.HOST.value}/*"


# --- parsing -----------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ParsedKey:
    """A concrete distarch key taken apart by :func:`parse`."""

    deployment: str
    phase: Phase
    names: tuple[str, ...]
    """The name chunks after the phase, e.g. ``(mutex, behavior)`` for a request."""


def parse(key: str) -> ParsedKey:
    """Take a concrete distarch key apart (e.g. a handler's key argument).

    Raises :class:`InvalidKeyExprError` if *key* was not built by this module.
    """
    chunks = key.split("/")
    if len(chunks) < 3 or chunks[0] != PREFIX:
        raise InvalidKeyExprError(f"{key!r} is not a distarch key ({PREFIX}/<dep>/<phase>/...)")
    try:
        phase = Phase(chunks[2])
    except ValueError:
        raise InvalidKeyExprError(f"{key!r}: unknown phase {chunks[2]!r}") from None
    names = tuple(chunks[3:])
    if len(names) != _ARITY[phase]:
        raise InvalidKeyExprError(
            f"{key!r}: phase {phase.value!r} takes {_ARITY[phase]} name(s), got {len(names)}"
        )
    try:
        for n in (chunks[1], *names):
            validate_name(n)
    except InvalidNameError as e:
        raise InvalidKeyExprError(f"{key!r}: {e}") from None
    return ParsedKey(chunks[1], phase, names)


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


# --- the runtime's per-host cycle messages ------------------------------------
#
# The runtime batches: one message per host, phase and cycle, on
# ``distarch/<dep>/<kind>/<host>``. A subscriber takes one kind from every host.

CYCLE_KINDS: frozenset[str] = frozenset(
    {
        "hello",
        "tick",
        "sense",
        "requests",
        "maxima",
        "awards",
        "commands",
        "done",
        "stop",
        "control",
    }
)
"""The message kinds of :mod:`distarch.runtime.messages`, each its own third chunk."""


def cycle_key(dep: str, kind: str, host: str) -> str:
    """``distarch/<dep>/<kind>/<host>``: where ``host`` publishes its ``kind`` messages."""
    if kind not in CYCLE_KINDS:
        raise InvalidNameError(f"unknown message kind {kind!r}")
    return "/".join((PREFIX, validate_name(dep, "deployment"), kind, validate_name(host, "host")))


def cycle_keys(dep: str, kind: str) -> str:
    """``distarch/<dep>/<kind>/*``: ``kind`` messages from every host."""
    if kind not in CYCLE_KINDS:
        raise InvalidNameError(f"unknown message kind {kind!r}")
    return "/".join((PREFIX, validate_name(dep, "deployment"), kind, "*"))
