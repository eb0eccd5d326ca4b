"""The in-process reference run of a deployment: one :class:`~distarch.engine.Engine`
for every host's goals, against the same devices, in the same order as the
distributed runtime. The distributed run in lockstep mode must award exactly what
this awards, cycle by cycle."""

from __future__ import annotations

from distarch.behavior import Snapshot
from distarch.engine import CycleResult

from .deployment import Plan

__all__ = ["run_reference"]


def run_reference(plan: Plan) -> list[CycleResult]:
    """Run ``plan`` in one process until it stops as the clock would stop it."""
    layout = plan.layout()
    engine, _ = plan.engine()
    devices = {h: plan.device_set(h) for h in layout.hosts}
    cyc = layout.cycle
    out: list[CycleResult] = []
    n = 0
    while True:
        readings: dict[str, object] = {}
        # The clock's readings first, then the other device hosts' in host order
        # (as a behavior host merges tick and sense messages).
        order = [layout.clock] + [h for h in layout.hosts if h != layout.clock]
        for h in order:
            d = devices[h]
            if d is not None:
                readings.update(d.readings())
        result = engine.step(Snapshot(n, n * cyc.step, readings))
        out.append(result)
        for h, guarded in layout.device_hosts.items():
            d = devices[h]
            assert d is not None
            for m in guarded:
                cmd = result.applied.get(m)
                if cmd is None:
                    d.idle(m)
                else:
                    d.apply(m, cmd.payload)
        for h in layout.hosts:
            d = devices[h]
            if d is not None:
                d.step(cyc.step)
        if cyc.until_goals_met and engine.goals.unmet_user_goals() == 0:
            return out
        if cyc.max_cycles is not None and n + 1 >= cyc.max_cycles:
            return out
        n += 1
