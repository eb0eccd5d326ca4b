"""``distarch report``'s page, opened in a real headless Chromium and used as a person
would: the keyboard on the cycle slider, then what the page shows is read back and
compared with the record (read independently, with the record's reader).

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package
(``.ci/run`` installs them and sets ``DISTARCH_REQUIRE_BROWSER=1``, so that in CI a
missing browser fails instead of skipping). A screenshot of the page is written
beside the test's files and, when ``DISTARCH_ARTIFACTS`` names a directory, there.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from distarch.record.reader import Record, read_record

from ..browser import chromium, console_errors, keep_screenshot, robot_on_screen
from .helpers import cli


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    with chromium(tmp_path_factory.mktemp("chromium")) as driver:
        yield driver


def _motor_bidders(rec: Record) -> set[str]:
    out: set[str] = set()
    for c in rec.cycles:
        a = c.auctions.get("motor")
        out.update(b.behavior for b in (a.bids if a else ()))
        if "motor" in c.applied:
            out.add(c.applied["motor"].behavior)
    return out


def test_the_page_plays_the_run_back(
    browser: Any, sim_a: tuple[Path, Any], tmp_path: Path
) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    record_path, _ = sim_a
    out = tmp_path / "report.html"
    proc = cli("report", str(record_path), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    rec = read_record(record_path)
    world = rec.meta.world
    assert world is not None
    from sim.config import load_world_config

    arena = load_world_config(world).arena

    browser.get(out.resolve().as_uri())
    assert browser.find_element(By.ID, "title").text == rec.deployment
    errors = console_errors(browser)
    assert errors == [], errors

    box = browser.execute_script(
        "const r = document.getElementById('arena').getBoundingClientRect();"
        "return [r.left, r.top, r.width, r.height];"
    )

    def expected(x: float, y: float) -> tuple[float, float]:
        left, top, width, height = box
        return left + x / arena.width * width, top + height - y / arena.height * height

    slider = browser.find_element(By.ID, "cycle")
    slider.send_keys(Keys.HOME)
    for n, key in ((0, Keys.HOME), (len(rec.cycles) - 1, Keys.END)):
        slider.send_keys(key)
        pose = rec.cycles[n].pose
        assert pose is not None
        got = robot_on_screen(browser)
        want = expected(pose.x, pose.y)
        assert abs(got[0] - want[0]) < 2 and abs(got[1] - want[1]) < 2, (n, got, want)
        assert f"cycle {rec.cycles[n].cycle}," in browser.find_element(By.ID, "label").text

    # The cycle of a known award: of the cycles where two or more bid for the motor,
    # the one where the winner's margin was smallest (the closest decision).
    contested = [c for c in rec.cycles if c.winner("motor") and len(c.auctions["motor"].bids) >= 2]
    assert contested

    def margin_of(c: Any) -> float:
        a = sorted((b.activation for b in c.auctions["motor"].bids), reverse=True)
        return float(a[0] - a[1])

    known = min(contested, key=margin_of)
    acts = sorted((b.activation for b in known.auctions["motor"].bids), reverse=True)
    margin = acts[0] - acts[1]
    slider.send_keys(Keys.HOME)
    slider.send_keys(Keys.ARROW_RIGHT * rec.cycles.index(known))
    award = browser.find_element(By.CSS_SELECTOR, "#awards [data-mutex='motor']")
    assert f"motor \u2192 {known.winner('motor')} by {margin:.6f}" in award.text
    assert "margin over" in browser.find_element(By.ID, "why").text
    assert f"cycle {known.cycle}, mutex 'motor'" in browser.find_element(By.ID, "why").text

    rows = browser.find_elements(By.CSS_SELECTOR, ".tl-row[data-mutex='motor']")
    assert sorted(r.get_attribute("data-behavior") for r in rows) == sorted(_motor_bidders(rec))

    keep_screenshot(browser, tmp_path / "report.png")
    errors = console_errors(browser)
    assert errors == [], errors
