"""Membership: who takes part in a cycle, who is gone, who joins, who must rejoin anew.

Every host keeps one :class:`Membership`; only the clock's decides (it lists each
cycle's members and their epochs in the tick, the others take that list). What it
knows comes in as calls: a liveliness token came or went, a hello was heard, any
message of a host came, a cycle ended with these misses. It reads no clock and waits
for nothing: every call that depends on time is given ``now`` (a number of seconds,
``time.monotonic()`` in the runtime, a plain number in tests).

The rules (``docs/protocol.md``, "Start-up and membership"; ``docs/faults.md``):

* a host whose token goes is *dead* here at once; the clock declares a dead member, or
  one that missed a phase (lockstep) or ``max_missed`` phases in a row (realtime),
  *gone* at the end of the cycle, and keeps the epoch it had;
* any message of a live epoch is proof of life, except a message of the epoch
  declared gone and anything within :data:`LAST_WORDS` of the token going (what a
  dying process said may still be on its way);
* a host that says hello under its gone epoch is told to rejoin *anew* (it may never
  have seen the tick that left it out); a host that says hello under a new epoch
  joins at the next cycle boundary once it hears its audience among the members;
* a non-clock host gives up once the clock has been dead for a phase timeout (not at
  once: a host that was itself frozen sees every token go, and they come back).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Set
from dataclasses import dataclass, field

from ..layout import CycleMode, Layout

__all__ = ["LAST_WORDS", "Changes", "Membership", "admitted", "told_anew"]

LAST_WORDS = 0.1
"""Seconds after a token went in which a message of that host is not proof of life."""


@dataclass(frozen=True)
class Changes:
    """The clock's decision at the end of a cycle, for the next tick."""

    joined: list[str] = field(default_factory=list)
    """Hosts admitted from the next cycle on (restarted, or back)."""
    gone: list[str] = field(default_factory=list)
    """Members declared gone (their token went, or they missed too many phases)."""
    anew: dict[str, int] = field(default_factory=dict)
    """Host -> the gone epoch it still says hello under: it must draw a new one."""


def admitted(ticks: Iterable[tuple[int, Mapping[str, int]]], me: str, epoch: int) -> int | None:
    """A joining host: the first cycle whose tick (``(cycle, its members)``, in cycle
    order) lists it under this epoch, if any: it takes part from there."""
    for cycle, members in ticks:
        if members.get(me) == epoch:
            return cycle
    return None


def told_anew(anew: Mapping[str, int] | None, me: str, epoch: int) -> bool:
    """Whether the newest tick's ``anew`` tells this host (this epoch) that it was
    declared gone: it must draw a new epoch and say hello again."""
    return anew is not None and anew.get(me) == epoch


class Membership:
    """One host's view of the deployment's members (the clock's is the deciding one)."""

    def __init__(self, layout: Layout, me: str) -> None:
        self.layout = layout
        self.me = me
        self.is_clock = layout.clock == me
        self.dead: set[str] = set()
        """Hosts whose token went and that have not spoken since."""
        self.dead_since: dict[str, float] = {}
        self.members: dict[str, int] = {}
        """The members of the cycle under way and their epochs (from its tick; the
        clock's own decision)."""
        self.heard: dict[str, set[str]] = {}
        """Host -> the hosts its last hello said it hears."""
        self.hello_epoch: dict[str, int] = {}
        """Host -> the epoch of its last hello."""
        self.gone_epoch: dict[str, int] = {}
        """Host -> the epoch it had when the clock declared it gone."""
        self.miss_run: Counter[str] = Counter()
        """The clock: phases each member missed in a row."""

    # -- what comes in ---------------------------------------------------------------
    def token_went(self, host: str, now: float) -> bool:
        """A host's liveliness token went; True if it is a host of the deployment
        other than this one (then it is dead here)."""
        if host not in self.layout.hosts or host == self.me:
            return False
        self.dead.add(host)
        self.dead_since.setdefault(host, now)
        return True

    def token_came(self, host: str) -> bool:
        """A host's token appeared; True if that host was dead here (it is back)."""
        if host not in self.layout.hosts or host == self.me:
            return False
        back = host in self.dead
        self.dead.discard(host)
        self.dead_since.pop(host, None)
        return back

    def spoke(self, host: str, epoch: int, now: float) -> bool:
        """A message of ``host`` under ``epoch`` came: True if that brings a dead host
        back (proof of life), False if it was not dead or these are its last words."""
        if host not in self.dead or epoch == self.gone_epoch.get(host):
            return False
        since = self.dead_since.get(host)
        if since is not None and now - since < LAST_WORDS:
            return False
        self.dead.discard(host)
        self.dead_since.pop(host, None)
        return True

    def hello(self, host: str, epoch: int, heard: Iterable[str]) -> None:
        """A hello of ``host``: its epoch and the hosts it hears."""
        hosts = self.layout.hosts
        self.heard[host] = {h for h in heard if h in hosts}
        self.hello_epoch[host] = epoch

    def take_members(self, members: dict[str, int]) -> None:
        """A non-clock host: the members of the cycle under way, from its tick."""
        self.members = members

    # -- what it decides ---------------------------------------------------------------
    def heard_by_me(self) -> list[str]:
        """The hosts this host has heard (for its own hello)."""
        return sorted(h for h in self.heard if h in self.layout.hosts)

    def everyone_hears_their_audience(self) -> bool:
        """The clock, at start-up: every host has said it hears its whole audience."""
        lay = self.layout
        return all(lay.audience(h) <= self.heard.get(h, set()) for h in lay.hosts)

    def first_members(self, my_epoch: int) -> dict[str, int]:
        """The clock, once :meth:`everyone_hears_their_audience`: cycle 0's members."""
        self.members = {h: self.hello_epoch[h] for h in self.layout.hosts}
        self.members[self.me] = my_epoch
        return self.members

    def startup_problem(self) -> str:
        """Who was not heard and who does not hear its audience (a start-up failure)."""
        lay = self.layout
        silent = sorted(set(lay.hosts) - self.heard.keys())
        deaf = sorted(
            f"{h} (not {', '.join(sorted(lay.audience(h) - self.heard[h]))})"
            for h in self.heard
            if not lay.audience(h) <= self.heard[h]
        )
        return (
            f"not heard from: {', '.join(silent) or 'none'}; hosts that do not hear their"
            f" audience: {', '.join(deaf) or 'none'}"
        )

    def clock_lost(self, now: float) -> bool:
        """A non-clock host: the clock has been dead for longer than a phase timeout."""
        since = self.dead_since.get(self.layout.clock)
        if self.is_clock or since is None:
            return False
        return now - since > self.layout.cycle.phase_timeout

    def clock_dead(self) -> bool:
        """Whether the clock's token went and it has not spoken since."""
        return self.layout.clock in self.dead

    def all_others_gone(self) -> bool:
        """Every other host is dead here (the clock may close after its stop)."""
        return self.dead >= set(self.layout.hosts) - {self.me}

    def end_of_cycle(self, missed: Set[str]) -> Changes:
        """The clock, at the end of a cycle in which ``missed`` missed a phase: who is
        gone and who joins for the next cycle, and who must rejoin anew."""
        lay = self.layout
        limit = 1 if lay.cycle.mode is CycleMode.LOCKSTEP else lay.cycle.max_missed
        members, run = self.members, self.miss_run
        for h in members:
            run[h] = run[h] + 1 if h in missed else 0
        gone = sorted(h for h in members if h != self.me and (h in self.dead or run[h] >= limit))
        for h in gone:
            self.gone_epoch[h] = members.pop(h)
            run[h] = 0
        joined: list[str] = []
        anew: dict[str, int] = {}
        for h in lay.hosts:
            epoch = self.hello_epoch.get(h)
            if h in members or epoch is None:
                continue
            if epoch == self.gone_epoch.get(h):
                # Still the process that was declared gone (it may never have seen the
                # tick that said so): the ticks tell it to rejoin under a new epoch.
                anew[h] = epoch
                continue
            if h in self.dead:
                continue
            if lay.audience(h) & (set(members) | {h}) <= self.heard.get(h, set()):
                members[h] = epoch
                joined.append(h)
        return Changes(joined, gone, anew)
