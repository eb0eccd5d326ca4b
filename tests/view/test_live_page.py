"""The report page served live by ``distarch run --view``, in a real headless Chromium.

The page is loaded from the viewer before the run starts (``--view-wait``: the page's
connection starts it); once the run is over and the viewer has stopped, what the page
holds is compared with the run's record, read independently: every cycle's entry
equal to the one ``distarch report`` puts in its page for that record, the robot drawn
where the record has it at the first and the last cycle, the closest award's winner
and margin under the slider, one timeline row per motor behavior. A screenshot is
kept as an artifact.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from distarch.record.reader import CycleRecord, read_record
from distarch.record.report import report_data

from ..browser import arena_to_screen, chromium, console_errors, keep_screenshot, robot_on_screen
from .helpers import Lines, short_run, start_cli

pytest.importorskip("foxglove")
pytest.importorskip("websockets")

CYCLES = 80


def test_the_live_page_shows_the_run_as_its_record_does(tmp_path: Path) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    from sim.config import load_world_config

    dep = short_run(tmp_path, CYCLES, name="live-page")
    record = tmp_path / "run.mcap"
    proc = start_cli("run", str(dep), "--view", "--view-port", "0", "--view-page-port", "0",
                     "--view-wait", "--record", str(record))  # fmt: skip
    out = Lines(proc.stdout)
    try:
        url = out.until("view: page http://").split("view: page ", 1)[1].split()[0]
        with chromium(tmp_path / "chromium") as browser:
            browser.get(url)  # its connection is the client the run waits for
            assert "(live)" in browser.find_element(By.ID, "title").text
            assert proc.wait(timeout=240) == 0, out.done()
            # The launcher stopped the viewer after the run: the page says so and keeps
            # what it received.
            WebDriverWait(browser, 60).until(
                lambda d: d.find_element(By.ID, "status").get_attribute("data-closed") == "1"
            )
            assert console_errors(browser) == []
            rec = read_record(record)
            want = report_data(rec)
            got = browser.execute_script(
                "return {cycles: C, mutexes: D.mutexes, colours: D.colours};"
            )
            assert len(got["cycles"]) == len(rec.cycles) == CYCLES, "\n".join(out.all)
            assert got["cycles"] == want["cycles"]
            assert got["mutexes"] == want["mutexes"] and got["colours"] == want["colours"]
            # The activation plot (matplotlib's, drawn by the viewer) came for every cycle.
            plot = browser.execute_script("return D.plot;")
            assert plot["t"] == [rec.cycles[0].t, rec.cycles[-1].t]
            assert browser.find_elements(By.CSS_SELECTOR, "#plot-svg svg")

            assert rec.meta.world is not None
            arena = load_world_config(rec.meta.world).arena
            at = arena_to_screen(browser, arena.width, arena.height)
            slider = browser.find_element(By.ID, "cycle")
            for n, key in ((0, Keys.HOME), (CYCLES - 1, Keys.END)):
                slider.send_keys(key)
                pose = rec.cycles[n].pose
                assert pose is not None
                x, y = robot_on_screen(browser)
                wx, wy = at(pose.x, pose.y)
                assert abs(x - wx) < 2 and abs(y - wy) < 2, (n, (x, y), (wx, wy))

            contested = [c for c in rec.cycles if len(c.auctions["motor"].bids) >= 2]
            assert contested, "no cycle with two motor bids: the test's world is wrong"

            def margin(c: CycleRecord) -> float:
                acts = sorted((b.activation for b in c.auctions["motor"].bids), reverse=True)
                return float(acts[0] - acts[1])

            known = min(contested, key=margin)
            slider.send_keys(Keys.HOME)
            slider.send_keys(Keys.ARROW_RIGHT * rec.cycles.index(known))
            award = browser.find_element(By.CSS_SELECTOR, "#awards [data-mutex='motor']")
            assert f"motor \u2192 {known.winner('motor')} by {margin(known):.6f}" in award.text
            assert f"cycle {known.cycle}, mutex 'motor'" in browser.find_element(By.ID, "why").text
            rows = browser.find_elements(By.CSS_SELECTOR, ".tl-row[data-mutex='motor']")
            assert sorted(r.get_attribute("data-behavior") for r in rows) == sorted(
                want["mutexes"]["motor"]
            )
            keep_screenshot(browser, tmp_path / "live-page.png")
            assert console_errors(browser) == []
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        out.done()
    assert any("pages" in line and "1 pages" in line for line in out.all), "\n".join(out.all)
