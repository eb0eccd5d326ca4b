"""A fixed sample of generated worlds, ten per family (seed set 1, indices 0-9), run in
process as ``python -m sim.evaluate`` runs them. What each run must do comes from the
oracle (the world's geometry), never from a recorded run:

* every goal met;
* A, in a clear case: the target with the shorter way first;
* B: the time-critical target first, its go-to holding the motor (1 s or more) before
  its time to start ran out;
* C, where green is in the camera's discovery range on every reasonable way: green
  faced before any target is visited;
* at most 3 sustained switches, and a path no shorter than the strict lower bound
  (a check of the oracle as much as of the run).
"""

from __future__ import annotations

from typing import Any

import pytest

from sim.evaluate import evaluate_case
from sim.generate import FAMILIES

SAMPLE = [(f, i) for f in FAMILIES for i in range(10)]
_cache: dict[tuple[str, int], dict[str, Any]] = {}


def _record(family: str, index: int) -> dict[str, Any]:
    key = (family, index)
    if key not in _cache:
        _cache[key] = evaluate_case(family, 1, index)
    return _cache[key]


@pytest.mark.parametrize(("family", "index"), SAMPLE)
def test_sample_world_does_what_its_geometry_says(family: str, index: int) -> None:
    rec = _record(family, index)
    exp, out = rec["expect"], rec["outcome"]
    assert out["finished"], rec["name"]
    visits = [g for g in out["order"] if g.startswith("visit_")]
    assert sorted(visits) == ["visit_blue", "visit_red"]
    if family == "A" and exp["clear"]:
        assert visits[0] == f"visit_{exp['near']}"
    if family == "B":
        assert visits[0] == f"visit_{exp['critical']}"
        assert out["critical_start_t"] is not None
        assert out["critical_start_t"] <= exp["deadline"]
    if family == "C":
        assert out["added"] == ["face_green"] or not exp["green_eligible"]
        if exp["green_eligible"]:
            assert out["order"][0] == "face_green"
    assert out["sustained"] <= 3
    assert out["path_m"] >= exp["bound_strict"] * (1 - 1e-9)


def test_the_sample_holds_every_kind_of_case() -> None:
    recs = [_record(f, i) for f, i in SAMPLE]
    a = [r for r in recs if r["family"] == "A"]
    c = [r for r in recs if r["family"] == "C"]
    assert any(r["expect"]["clear"] for r in a)
    assert any(r["walls"] == 0 for r in recs) and any(r["walls"] == 2 for r in recs)
    assert any(r["blocked"] for r in recs)  # a wall across the straight way
    assert any(r["expect"]["green_eligible"] for r in c)
