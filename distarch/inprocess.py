"""A deployment file run in one process against the simulator: the in-process runner.

:func:`run_plan` puts every host's goals and discovery rules of a deployment in one
engine (``plan.engine()``) and drives the simulator's world with it, cycle by cycle, as
the distributed runtime would (its awards are those of
:func:`distarch.runtime.reference.run_reference`), keeping the world's trail for figures.

It lives here, above both the runtime (which knows no robot) and the simulator (which
imports nothing of the runtime), so that neither has to import the other.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sim.deviceset import SimDeviceSet
from sim.loop import InProcessRun, drive

if TYPE_CHECKING:
    from distarch.runtime.deployment import Plan

__all__ = ["InProcessRun", "run_plan"]


def run_plan(plan: Plan, *, max_cycles: int | None = None) -> InProcessRun:
    """Run a deployment's plan in process, as the distributed runtime would run it.

    One engine holds every host's goals and discovery rules (``plan.engine()``); the
    deployment's simulator world is the only device set. The run stops as the
    deployment's clock stops it: once no user goal with a condition is unmet (with
    ``until: goals_met``), or after ``max_cycles`` (default: the deployment's). Its
    awards are those of :func:`distarch.runtime.reference.run_reference`.

    Raises:
        TypeError: the deployment has no simulator world.
    """
    engine, sets = plan.engine()
    (devices,) = sets
    if not isinstance(devices, SimDeviceSet):
        raise TypeError(f"deployment {plan.name!r} has no simulator world")
    cyc = plan.layout().cycle
    limit = max_cycles if max_cycles is not None else (cyc.max_cycles or 5000)
    given = set(engine.goals.user_goals)

    def done(run: InProcessRun) -> bool:
        return cyc.until_goals_met and engine.goals.unmet_user_goals() == 0

    return drive(engine, devices, given, step=cyc.step, max_cycles=limit, done=done)
