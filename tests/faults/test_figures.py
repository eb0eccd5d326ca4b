"""The fault table's figures are asserted: each has a bound, the bounds say what the
docs' "measured" column says, and a figure outside its bound fails its test."""

from __future__ import annotations

from pathlib import Path

import pytest

from . import fault_helpers as F

DOC = (Path(__file__).resolve().parents[2] / "docs" / "faults.md").read_text()


@pytest.mark.parametrize("key", list(F.BOUNDS), ids=lambda k: f"{k[0]}/{k[1]}")
def test_each_bound_is_the_docs_measured_column(key: tuple[str, str]) -> None:
    b = F.BOUNDS[key]
    assert b.low <= b.high
    # The docs' row for this test says what the bound stands for.
    test = key[0].split("[")[0]
    rows = [line for line in DOC.splitlines() if test.split("::")[1] in line]
    assert rows, f"docs/faults.md has no row for {test}"
    # (a row whose test column says "same" belongs to the row above it)
    same = [line for line in DOC.splitlines() if line.rstrip().endswith("| same |")]
    assert any(b.measured in line for line in rows + same), (b.measured, rows)


def test_a_figure_outside_its_bound_fails(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(F, "FIGURES", tmp_path / "figures.json")
    test = "test_kill_phases::test_behavior_host_killed[act]"
    F.figure("kill", "cycles without a motor command", 1, "cycles", test)
    with pytest.raises(AssertionError, match=r"outside \[1, 1\].*1 cycle without"):
        F.figure("kill", "cycles without a motor command", 2, "cycles", test)
    # Without parameters of its own, a test's figure takes the test's bound.
    with pytest.raises(AssertionError, match="outside"):
        F.figure("kill", "cycles without a motor command", 1, "cycles", test[:-5] + "[idle]")
    with pytest.raises(KeyError, match="no bound"):
        F.figure("kill", "something new", 1, "s", test)
    assert "something new" in (tmp_path / "figures.json").read_text()  # recorded first
