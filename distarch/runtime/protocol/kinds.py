"""The one table of message kinds: who publishes each, who receives it, in which act mode.

Every kind travels on ``distarch/<deployment>/<kind>/<publisher>`` (see
:mod:`distarch.runtime.keys`). Everything else that depends on who sends what to
whom is derived from :data:`TABLE`:

* the kinds a host subscribes to (:func:`subscriptions`);
* the kinds a host may publish, which a receiver checks against the key a message
  came on (:func:`may_publish`) and the access-control policy allows
  (:func:`published_kinds`, used by :mod:`distarch.runtime.security`);
* whom a host waits for in each phase (:func:`publishers`);
* whom a host publishes its cycle messages to, which start-up waits for
  (:func:`audience`).

``tests/runtime/test_protocol_table.py`` checks that the keys' documentation, the
hosts' subscriptions and the policy agree with the table.

Roles (a host may have several):

==================  ===============================================================
role                who
==================  ===============================================================
``any``             every host of the deployment
``clock``           the host that opens each cycle
``device``          a host that drives actuators (its ``guards``)
``device-other``    a device host that is not the clock
``mutex``           a host that runs auctions
``mutex-other``     a mutex host that is not the clock
``behavior``        a host with goals or discovery rules
``operator``        a person's ``distarch goal`` session (not a host)
``observer``        a viewer (``distarch view``): it only subscribes; not a host
==================  ===============================================================
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from dataclasses import dataclass

from distarch.engine import ActMode

from ..keys import Kind
from ..layout import Layout

__all__ = [
    "TABLE",
    "KindRule",
    "Role",
    "audience",
    "may_publish",
    "published_kinds",
    "publishers",
    "roles_of",
    "rule",
    "subscriptions",
    "table_markdown",
]


class Role(enum.StrEnum):
    """What a party of a deployment is (see the module's table)."""

    ANY = "any"
    CLOCK = "clock"
    DEVICE = "device"
    DEVICE_OTHER = "device-other"
    MUTEX = "mutex"
    MUTEX_OTHER = "mutex-other"
    BEHAVIOR = "behavior"
    OPERATOR = "operator"
    OBSERVER = "observer"


R = Role
_BOTH = frozenset(ActMode)
_AFTER = frozenset({ActMode.AFTER_AWARD})
_OFFERED = frozenset({ActMode.WITH_REQUESTS})


@dataclass(frozen=True)
class KindRule:
    """One row of the table."""

    kind: Kind
    publishers: frozenset[Role]
    """Who may put this kind (under its own name)."""
    receivers: tuple[tuple[frozenset[Role], frozenset[ActMode]], ...]
    """Who subscribes to it, and in which act modes."""
    cycle: bool
    """A per-cycle message (it carries a cycle number and counts for the audience)."""
    text: str
    """What it says, for the docs."""

    def receivers_in(self, act: ActMode) -> frozenset[Role]:
        """The roles that subscribe to this kind in act mode ``act``."""
        out: set[Role] = set()
        for roles, modes in self.receivers:
            if act in modes:
                out |= roles
        return frozenset(out)


def _row(
    kind: Kind,
    publishers: Iterable[Role],
    text: str,
    *receivers: tuple[Iterable[Role], frozenset[ActMode]],
    cycle: bool = True,
) -> KindRule:
    return KindRule(
        kind,
        frozenset(publishers),
        tuple((frozenset(r), m) for r, m in receivers),
        cycle,
        text,
    )


TABLE: tuple[KindRule, ...] = (
    _row(Kind.HELLO, [R.ANY], "start-up: my subscribers are declared; the hosts I have heard",
         ([R.ANY], _BOTH), cycle=False),
    _row(Kind.TICK, [R.CLOCK], "the clock opens a cycle: its time, readings, members, changes",
         ([R.ANY], _BOTH)),
    _row(Kind.SENSE, [R.DEVICE_OTHER], "another device host's readings of the cycle",
         ([R.BEHAVIOR], _BOTH)),
    _row(Kind.REQUESTS, [R.BEHAVIOR], "a behavior host's requests (and offered commands)",
         ([R.MUTEX, R.CLOCK], _BOTH), ([R.DEVICE], _OFFERED)),
    _row(Kind.SCORING, [R.MUTEX], "a mutex host asks for custom activation levels",
         ([R.BEHAVIOR], _BOTH)),
    _row(Kind.SCORES, [R.BEHAVIOR], "a behavior host's custom activation levels",
         ([R.MUTEX], _BOTH)),
    _row(Kind.AWARDS, [R.MUTEX], "a mutex host's winners",
         ([R.BEHAVIOR, R.DEVICE, R.CLOCK], _AFTER), ([R.DEVICE], _OFFERED)),
    _row(Kind.AUCTIONS, [R.MUTEX_OTHER], "a mutex host's whole auctions, for the record",
         ([R.CLOCK], _BOTH)),
    _row(Kind.COMMANDS, [R.BEHAVIOR],
         "a behavior host's commands, stamped with the award, and its faults",
         ([R.DEVICE, R.CLOCK], _AFTER)),
    _row(Kind.DONE, [R.DEVICE_OTHER], "a device host applied the cycle's commands",
         ([R.CLOCK], _BOTH)),
    _row(Kind.STOP, [R.CLOCK], "the run ends", ([R.ANY], _BOTH), cycle=False),
    _row(Kind.RESEND, [R.ANY], "ask hosts to send a message of a cycle again (it was lost)",
         ([R.ANY], _BOTH), cycle=False),
    _row(Kind.CONTROL, [R.OPERATOR], "a person's goal change or listing",
         ([R.CLOCK], _BOTH), cycle=False),
    _row(Kind.REPLY, [R.CLOCK], "the clock's answer to a control message",
         ([R.OPERATOR], _BOTH), cycle=False),
    _row(Kind.OBSERVE, [R.CLOCK], "the cycle's record (what the run record gets), for viewers;"
         " put only while one subscribes, never waited for", ([R.OBSERVER], _BOTH)),
)  # fmt: skip
"""Every message kind, in the order of a cycle."""

_BY_KIND = {r.kind: r for r in TABLE}


def rule(kind: Kind | str) -> KindRule | None:
    """The row of ``kind`` (``None`` for a kind that is no message, such as ``host``)."""
    try:
        return _BY_KIND.get(Kind(kind))
    except ValueError:
        return None


def roles_of(layout: Layout, host: str) -> frozenset[Role]:
    """The roles of ``host`` in ``layout`` (empty for a name that is no host)."""
    if host not in layout.hosts:
        return frozenset()
    out = {Role.ANY}
    if host == layout.clock:
        out.add(Role.CLOCK)
    if host in layout.device_hosts:
        out.add(Role.DEVICE)
        if host != layout.clock:
            out.add(Role.DEVICE_OTHER)
    if layout.mutex_hosts.get(host):
        out.add(Role.MUTEX)
        if host != layout.clock:
            out.add(Role.MUTEX_OTHER)
    if host in layout.behavior_hosts:
        out.add(Role.BEHAVIOR)
    return frozenset(out)


def subscriptions(layout: Layout, host: str) -> tuple[Kind, ...]:
    """The kinds ``host`` subscribes to (those its roles receive in the act mode)."""
    roles = roles_of(layout, host)
    act = layout.cycle.act
    return tuple(r.kind for r in TABLE if r.receivers_in(act) & roles)


def published_kinds(layout: Layout, host: str) -> tuple[Kind, ...]:
    """The kinds ``host`` may publish under its own name (any act mode)."""
    roles = roles_of(layout, host)
    return tuple(r.kind for r in TABLE if r.publishers & roles)


def publishers(layout: Layout, kind: Kind | str) -> tuple[str, ...]:
    """The hosts that publish ``kind`` (in the layout's order): whom a host waits for
    when it collects that kind in a cycle."""
    r = rule(kind)
    if r is None:
        return ()
    return tuple(h for h in layout.hosts if r.publishers & roles_of(layout, h))


def may_publish(layout: Layout, sender: str, kind: Kind | str, operators: bool = True) -> bool:
    """Whether ``sender`` (the host named by a key) may publish ``kind``.

    A host may publish the kinds of its roles; a name that is no host is an
    operator, which may publish ``control`` only, and only if ``operators`` (the
    caller checks who the operators are).
    """
    r = rule(kind)
    if r is None:
        return False
    if sender not in layout.hosts:
        return operators and Role.OPERATOR in r.publishers
    return bool(r.publishers & roles_of(layout, sender))


def audience(layout: Layout, host: str) -> frozenset[str]:
    """The hosts ``host`` publishes cycle messages to: the receivers, in either act
    mode, of the per-cycle kinds it publishes (start-up waits until each host has
    heard its whole audience)."""
    mine = roles_of(layout, host)
    wanted: set[Role] = set()
    for r in TABLE:
        if r.cycle and r.publishers & mine:
            for roles, _ in r.receivers:
                wanted |= roles
    out = {h for h in layout.hosts if roles_of(layout, h) & wanted}
    out.discard(host)
    return frozenset(out)


def table_markdown() -> str:
    """The table as Markdown (``docs/protocol.md`` carries it; a test checks they agree)."""

    def roles(rs: Iterable[Role]) -> str:
        return ", ".join(r.value for r in Role if r in set(rs)) or "-"

    lines = [
        "| kind | published by | received by (after_award) | received by (with_requests) |"
        " carries | what |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in TABLE:
        after = roles(r.receivers_in(ActMode.AFTER_AWARD))
        offered = roles(r.receivers_in(ActMode.WITH_REQUESTS))
        per = "a cycle" if r.cycle else "-"
        lines.append(
            f"| `{r.kind.value}` | {roles(r.publishers)} | {after} | {offered} | {per} | {r.text} |"
        )
    return "\n".join(lines)
