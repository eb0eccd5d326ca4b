"""The paper's three experiments award and apply the same in both act modes.

Their behaviors command a mutex from the snapshot and from holding it only, so
offering commands with the requests (``act: with_requests``, one hop per cycle
fewer over processes) must not change a single award or applied command.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from distarch import ActMode
from distarch.runtime.deployment import parse_deployment
from distarch.runtime.reference import run_reference

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"


def _run(name: str, act: ActMode) -> list[tuple[object, object]]:
    path = DEPLOY / name
    spec = yaml.safe_load(path.read_text())
    spec["cycle"] = dict(spec.get("cycle", {}), act=act.value)
    plan = parse_deployment(yaml.safe_dump(spec, sort_keys=False), str(path), path.parent)
    assert plan.layout().cycle.act is act
    return [
        (dict(r.awards), {m: (c.behavior, c.via) for m, c in r.applied.items()})
        for r in run_reference(plan)
    ]


@pytest.mark.parametrize(
    "name", ["visit-two-targets.yaml", "time-critical.yaml", "goal-discovery.yaml"]
)
def test_experiment_is_the_same_when_commands_come_with_the_requests(name: str) -> None:
    paper = _run(name, ActMode.AFTER_AWARD)
    offered = _run(name, ActMode.WITH_REQUESTS)
    assert len(paper) > 100
    assert offered == paper
