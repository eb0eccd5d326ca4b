"""The clock's book of goals: people's goal changes, each goal's state, what each
behavior host has taken (to restore a restarted one).

A person's ``distarch goal`` sends a ``control`` message; the clock checks it,
schedules the change at a cycle boundary and answers with a ``reply`` (an operator
that heard no answer sends the same request again and gets the same reply: the change
is made once). The ticks carry the changes due; a behavior host that joins again is
told, in its first tick's ``restore``, which of its goals were met and which changes it
had taken. Behavior hosts report their goals' states with their requests.

Pure: it takes the messages, and returns the replies and the tick's fields to send.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from distarch.errors import DistarchError
from distarch.goals import GoalEventKind

from .. import messages as M

__all__ = ["ADDED_POSITION_BASE", "MAX_PENDING_CHANGES", "GoalBook"]

#: Goals added while running are ranked after every goal of the file.
ADDED_POSITION_BASE = 1_000_000
#: Goal changes that may wait for their cycle at once (more are refused).
MAX_PENDING_CHANGES = 1000
#: Replies kept to answer a request sent again.
KEPT_REPLIES = 256


def _names_of(goal: object) -> list[tuple[str, str]]:
    """``(kind, name)`` of every goal and behavior in a built goal's tree
    (:meth:`distarch.goal.Goal.names`; nothing for what a builder made that is none)."""
    names = getattr(goal, "names", None)
    return [(kind, name) for kind, name, _ in names()] if names is not None else []


class GoalBook:
    """The clock's goals: changes waiting for their cycle, states, replies given.

    ``goal_builder`` (a deployment's) checks an added goal's spec before the change is
    scheduled: a spec that cannot be built is refused in the reply.
    """

    def __init__(
        self,
        behavior_hosts: Sequence[str],
        goal_builder: Callable[[Mapping[str, Any]], object] | None = None,
        goal_names: Mapping[str, str] | None = None,
    ) -> None:
        self.behavior_hosts = tuple(behavior_hosts)
        self.goal_builder = goal_builder
        self.names: dict[str, str] = dict(goal_names or {})
        """Every goal and behavior name in use (``goal:<name>``, ``behavior:<name>``)
        -> the user goal whose tree holds it (the file's, then those added). A name
        stays taken after its goal is removed: the behavior host keeps it registered."""
        self.changes: list[M.GoalChange] = []
        """Changes waiting for their cycle."""
        self.states: dict[str, M.GoalState] = {}
        """Each user goal's state as the clock knows it."""
        self.next_cycle = 0
        """The first cycle a change may still be scheduled at (the next tick's)."""
        self.host_changes: dict[str, list[M.GoalChange]] = {}
        """Behavior host -> the changes it has taken (sent in its ticks)."""
        self.replies: dict[str, M.Reply] = {}
        self.last_unmet: dict[str, list[str]] = {}
        self._added = 0

    # -- a person's request --------------------------------------------------------
    def on_control(self, ctl: M.Control, head: Mapping[str, Any]) -> M.Reply:
        """The reply to ``ctl`` (``head``: the clock's version, name and epoch); a change
        it accepts is scheduled for its cycle (or the next one to start)."""
        done = self.replies.get(f"{ctl.host}/{ctl.request}")
        if done is not None:
            return done
        ok, detail, cycle = self._decide(ctl)
        goals = sorted(self.states.values(), key=lambda g: g.goal) if ctl.op == "list" else []
        reply = M.Reply(**head, request=ctl.request, ok=ok, detail=detail, cycle=cycle, goals=goals)
        if ctl.op != "list":
            self.replies[f"{ctl.host}/{ctl.request}"] = reply
            while len(self.replies) > KEPT_REPLIES:
                del self.replies[next(iter(self.replies))]
        return reply

    def _decide(self, ctl: M.Control) -> tuple[bool, str, int | None]:
        if ctl.op != "list" and len(self.changes) >= MAX_PENDING_CHANGES:
            return False, f"{len(self.changes)} goal changes wait already", None
        if ctl.op == "list":
            return True, f"{len(self.states)} goals", self.next_cycle
        change = ctl.change
        if change is None or change.op != ctl.op:
            return False, f"{ctl.op} needs a matching change", None
        host = change.host or (self.behavior_hosts[0] if self.behavior_hosts else None)
        if host is None or host not in self.behavior_hosts:
            return False, f"host {host!r} is not a behavior host of this deployment", None
        cycle = max(change.cycle if change.cycle is not None else 0, self.next_cycle)
        if change.cycle is not None and change.cycle < self.next_cycle:
            return False, f"cycle {change.cycle} has already started", None
        if ctl.op == "add":
            if change.spec is None:
                return False, "add needs a goal spec", None
            known = self.states.get(change.goal)
            if known is not None and known.state not in ("removed", "removing"):
                return False, f"goal {change.goal!r} exists already", None
            if self.goal_builder is not None:
                try:
                    goal = self.goal_builder(change.spec)
                except (DistarchError, TypeError, ValueError) as e:
                    return False, f"bad goal: {e}", None
                names = _names_of(goal)
                for kind, name in names:
                    holder = self.names.get(f"{kind}:{name}")
                    if holder is not None:
                        # Accepted, it would be refused on its host (two different
                        # goals or behaviors of one name) after an "ok" here.
                        why = f"{kind} name {name!r} is taken by goal {holder!r}"
                        if holder == change.goal:
                            why += " (a removed goal's names stay taken: add it anew"
                            why += " under another name)"
                        return False, f"bad goal: {why}", None
                for kind, name in names:
                    self.names[f"{kind}:{name}"] = change.goal
            self._added += 1
            change = change.model_copy(
                update={"host": host, "cycle": cycle, "position": ADDED_POSITION_BASE + self._added}
            )
        else:
            state = self.states.get(change.goal)
            if state is None or state.state in ("removed", "removing"):
                return False, f"no goal {change.goal!r}", None
            change = change.model_copy(update={"host": state.host, "cycle": cycle})
        self.changes.append(change)
        self.states[change.goal] = M.GoalState(
            goal=change.goal,
            host=change.host,
            state="scheduled" if ctl.op == "add" else "removing",
            cycle=cycle,
        )
        return True, f"{ctl.op} {change.goal} at cycle {cycle}", cycle

    # -- the tick ------------------------------------------------------------------
    def due(self, n: int) -> list[M.GoalChange]:
        """The changes of cycle ``n`` (taken out of the book; the tick carries them)."""
        due = [c for c in self.changes if c.cycle == n]
        self.changes = [c for c in self.changes if c.cycle != n]
        self.next_cycle = n + 1
        return due

    def restore(self, joined: Iterable[str]) -> dict[str, M.RestoreMsg]:
        """What the behavior hosts among ``joined`` must take on: their goals met and
        the changes they had taken (a new process knows only its file)."""
        states = self.states.items()
        return {
            h: M.RestoreMsg(
                met=sorted(g for g, st in states if st.host == h and st.state == "met"),
                changes=list(self.host_changes.get(h, ())),
            )
            for h in joined
            if h in self.behavior_hosts
        }

    def taken(self, changes: Iterable[M.GoalChange]) -> None:
        """The changes a tick carried: each behavior host has taken its own."""
        for ch in changes:
            if ch.host is not None:
                self.host_changes.setdefault(ch.host, []).append(ch)

    def adds_pending(self) -> bool:
        """Whether an added goal waits for its cycle (the run is not over before)."""
        return any(c.op == "add" for c in self.changes)

    # -- the behavior hosts' reports -------------------------------------------------
    def reported(self, cycle: int, requests: Mapping[str, M.Requests]) -> list[str]:
        """A cycle's requests (host -> its message, those that came): take the goals'
        states; returns the user goals still unmet, in the deployment's host order.

        A host that missed the cycle, or is gone, keeps its goals open: a run does not
        end because the host holding the last goal died.
        """
        unmet: list[str] = []
        for h in self.behavior_hosts:
            rm = requests.get(h)
            if rm is None:
                unmet.extend(self.last_unmet.get(h, [f"(the goals of {h})"]))
                continue
            self.last_unmet[h] = rm.unmet
            unmet.extend(rm.unmet)
            for g, state in rm.goals.items():
                known = self.states.get(g)
                if known is None or known.state != state:
                    self.states[g] = M.GoalState(goal=g, host=h, state=state, cycle=cycle)
            for e in rm.events:
                if e.event is GoalEventKind.REMOVED:
                    self.states[e.goal] = M.GoalState(
                        goal=e.goal, host=h, state="removed", cycle=cycle
                    )
        return unmet
