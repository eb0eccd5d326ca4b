"""What a run shows, in numbers (design/scenarios.md, "What each run shows"): the
order the goals were met in with their times, motor ownership switches, path
length, completion time. Pure: it reads a :class:`~distarch.record.reader.Record`."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from distarch.goals import GoalEventKind

from .reader import Record

__all__ = ["MetGoal", "Summary", "format_summary", "summarize", "switches", "user_goals"]


@dataclass(frozen=True)
class MetGoal:
    """A user goal's first time met."""

    goal: str
    cycle: int
    t: float


@dataclass(frozen=True)
class Summary:
    """The numbers of a run."""

    deployment: str
    cycles: int
    duration: float
    """Time of the last recorded cycle, s."""
    complete: bool
    """The recorder was closed normally (a record cut short is ``False``)."""
    met: tuple[MetGoal, ...]
    """User goals in the order they were first met."""
    never_met: tuple[str, ...]
    """User goals never met (standing goals, with no condition, never are)."""
    discovered: tuple[str, ...]
    """User goals added during the run (by discovery or a person)."""
    switches: dict[str, int] = field(default_factory=dict)
    """Mutex -> how often its award changed hands between two winners."""
    path_length: float | None = None
    """Metres along the recorded poses (``None``: no poses)."""
    completion_time: float | None = None
    """When the last user goal met was first met, s (``None``: none was)."""
    faults: int = 0
    rejected: int = 0
    missed: int = 0
    refused: dict[str, int] = field(default_factory=dict)
    """Messages the hosts refused, by reason (``signature``, ``sender``, ...)."""
    end_reason: str | None = None
    """Why the run ended (``/end``), if the record says."""

    @property
    def order(self) -> list[str]:
        """Names of :attr:`met`."""
        return [m.goal for m in self.met]


def user_goals(record: Record) -> list[str]:
    """The user goals: those that joined with an ``added`` event (sub-goals do not)."""
    out: dict[str, None] = {}
    for e in record.events:
        if e.event is GoalEventKind.ADDED:
            out[e.goal] = None
    return list(out)


def switches(record: Record, mutex: str) -> int:
    """How often the award of ``mutex`` changed hands between two winners (the
    paper's oscillation; cycles with no winner are skipped, as in
    :meth:`sim.loop.InProcessRun.switches`)."""
    last: str | None = None
    n = 0
    for w in record.winners(mutex):
        if w is None:
            continue
        if last is not None and w != last:
            n += 1
        last = w
    return n


def summarize(record: Record) -> Summary:
    """The :class:`Summary` of ``record``."""
    users = user_goals(record)
    first: dict[str, MetGoal] = {}
    discovered: list[str] = []
    start = record.cycles[0].cycle if record.cycles else 0
    for e in record.events:
        if e.event is GoalEventKind.MET and e.goal in users and e.goal not in first:
            first[e.goal] = MetGoal(e.goal, e.cycle, e.t)
        if e.event is GoalEventKind.ADDED and e.cycle > start and e.goal not in discovered:
            discovered.append(e.goal)
    met = tuple(sorted(first.values(), key=lambda m: (m.cycle, users.index(m.goal))))
    refused: dict[str, int] = {}
    for c in record.cycles:
        for x in c.refused:
            refused[x.reason] = refused.get(x.reason, 0) + x.count
    poses = record.poses
    length = (
        sum(math.hypot(q.x - p.x, q.y - p.y) for p, q in itertools.pairwise(poses))
        if poses
        else None
    )
    return Summary(
        deployment=record.deployment,
        cycles=len(record.cycles),
        duration=record.cycles[-1].t if record.cycles else 0.0,
        complete=record.complete,
        met=met,
        never_met=tuple(g for g in users if g not in first),
        discovered=tuple(discovered),
        switches={m: switches(record, m) for m in record.mutexes},
        path_length=length,
        completion_time=met[-1].t if met else None,
        faults=sum(len(c.faults) for c in record.cycles),
        rejected=sum(len(c.rejected) for c in record.cycles),
        missed=sum(len(c.missed) for c in record.cycles),
        refused=dict(sorted(refused.items())),
        end_reason=record.end.reason if record.end is not None else None,
    )


def format_summary(s: Summary) -> str:
    """The summary in a few lines of text."""
    state = "complete" if s.complete else "cut short (no /end: the run stopped or crashed)"
    lines = [f"run {s.deployment}: {s.cycles} cycles, t = 0 .. {s.duration:.2f} s, {state}"]
    if s.met:
        lines.append("goals met, in order:")
        lines += [
            f"  {i}. {m.goal} at t = {m.t:.2f} s (cycle {m.cycle})" for i, m in enumerate(s.met, 1)
        ]
    else:
        lines.append("goals met: none")
    if s.never_met:
        lines.append(f"never met: {', '.join(s.never_met)}")
    if s.discovered:
        lines.append(f"added during the run: {', '.join(s.discovered)}")
    if s.switches:
        lines.append("ownership switches: " + ", ".join(f"{m} {n}" for m, n in s.switches.items()))
    if s.path_length is not None:
        lines.append(f"path length: {s.path_length:.2f} m")
    if s.completion_time is not None:
        lines.append(f"completion time: {s.completion_time:.2f} s (last goal met)")
    lines.append(f"faults: {s.faults}, rejected commands: {s.rejected}, missed phases: {s.missed}")
    if s.refused:
        lines.append("refused messages: " + ", ".join(f"{k} {n}" for k, n in s.refused.items()))
    if s.end_reason:
        lines.append(f"ended: {s.end_reason}")
    return "\n".join(lines)
