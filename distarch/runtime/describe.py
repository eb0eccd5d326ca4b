"""``distarch check``'s account of a plan: which host runs what, which mutex lives
where, each goal tree as built."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING

from distarch.goals import Goal

if TYPE_CHECKING:
    from .deployment import GoalSpec, Plan

__all__ = ["describe"]


def describe(plan: Plan) -> str:
    """The plan in words: which host runs what, which mutex lives where."""
    lay = plan.layout()
    out = [
        f"deployment {plan.name!r} ({plan.source}): {len(lay.hosts)} hosts,"
        f" mode {lay.cycle.mode.value}, maxima {lay.maxima.value},"
        f" act {lay.cycle.act.value}"
    ]
    for h in plan.spec.hosts:
        roles = []
        if h.name == lay.clock:
            roles.append("clock")
        if h.simulator:
            roles.append(f"simulator ({plan.spec.world})")
        if h.devices is not None:
            roles.append(f"devices {h.devices.type}")
        if h.mutexes:
            roles.append("mutexes " + ", ".join(h.mutexes))
        if plan.guards(h):
            roles.append("drives " + ", ".join(plan.guards(h)))
        if h.name in lay.behavior_hosts:
            roles.append("behaviors")
        # A host with nothing to do takes no part in the cycles (goal add refuses it:
        # give it a goal, even a standing one, to keep it for goals added later).
        out.append(f"  host {h.name}: " + ("; ".join(roles) or "nothing (no goals, no mutexes)"))
        for g in h.goals:
            if g.factory is not None:
                out.append(f"    goal {g.name} = {g.factory.type} {json.dumps(g.factory.params)}")
                out.extend("      " + line for line in _tree_lines(plan.build_goal(g)))
            else:
                out.extend("    " + line for line in _goal_lines(g))
        for r in h.discovery:
            out.append(f"    discovery {r.name} ({r.type} {json.dumps(r.params)})")
    return "\n".join(out)


def _goal_lines(g: GoalSpec, depth: int = 0) -> list[str]:
    b = g.behavior.type if g.behavior else "?"
    pad = "  " * depth
    lines = [f"{pad}goal {g.name} -> {b}"]
    for p in g.prerequisites:
        lines += [f"{pad}  prerequisite:", *_goal_lines(p, depth + 2)]
    for c in g.corequisites:
        lines += [f"{pad}  co-requisite:", *_goal_lines(c, depth + 2)]
    return lines


def _tree_lines(g: Goal, depth: int = 0) -> list[str]:
    """A built goal tree, as :func:`_goal_lines` prints a spec."""
    pad = "  " * depth
    met = "latched" if g.latch else ("standing" if g.condition is None else "")
    lines = [
        f"{pad}goal {g.name} -> {g.behavior.name} ({type(g.behavior).__name__}"
        f"{', ' + met if met else ''}; mutexes {', '.join(g.behavior.mutexes) or '-'})"
    ]
    for p in g.prerequisites:
        lines += [f"{pad}  prerequisite:", *_tree_lines(p, depth + 2)]
    for c in g.corequisites:
        lines += [f"{pad}  co-requisite:", *_tree_lines(c, depth + 2)]
    return lines
