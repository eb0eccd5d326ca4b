"""A headless Chromium for the tests of the report page (static and live).

Needs Debian's ``chromium`` and ``chromium-driver`` and the ``selenium`` package
(``.ci/run`` installs them and sets ``DISTARCH_REQUIRE_BROWSER=1``, so that in CI a
missing browser fails instead of skipping).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
DRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


def _missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed"
    for p in (CHROMIUM, DRIVER):
        if not Path(p).is_file():
            return f"{p} is missing (apt-get install chromium chromium-driver)"
    return None


@contextmanager
def chromium(profile: Path) -> Iterator[Any]:
    """A Selenium driver of a headless Chromium (skips, or fails under
    ``DISTARCH_REQUIRE_BROWSER=1``, where there is none)."""
    why = _missing()
    if why is not None:
        if os.environ.get("DISTARCH_REQUIRE_BROWSER") == "1":
            pytest.fail(why)
        pytest.skip(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    # Headless and quiet: no sandbox (CI runs as root), no calls home (the machine's
    # network is closed, and every refused connection would be a console line).
    for a in (
        "--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--window-size=1300,1100", f"--user-data-dir={profile}",
    ):  # fmt: skip
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    try:
        yield driver
    finally:
        driver.quit()


def console_errors(driver: Any) -> list[Any]:
    """The page's console errors since the last call."""
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def robot_on_screen(driver: Any) -> tuple[float, float]:
    """The robot's drawn centre, in the page's pixels."""
    x, y = driver.execute_script(
        "const r = document.querySelector('#robot circle').getBoundingClientRect();"
        "return [r.left + r.width / 2, r.top + r.height / 2];"
    )
    return float(x), float(y)


def arena_to_screen(driver: Any, width: float, height: float) -> Any:
    """A function from world coordinates to the page's pixels, from the drawn arena."""
    left, top, w, h = driver.execute_script(
        "const r = document.getElementById('arena').getBoundingClientRect();"
        "return [r.left, r.top, r.width, r.height];"
    )

    def at(x: float, y: float) -> tuple[float, float]:
        return left + x / width * w, top + h - y / height * h

    return at


def keep_screenshot(driver: Any, path: Path) -> None:
    """Save a screenshot to ``path`` and, when ``DISTARCH_ARTIFACTS`` names a directory,
    a copy there."""
    assert driver.save_screenshot(str(path)) and path.stat().st_size > 10_000
    artifacts = os.environ.get("DISTARCH_ARTIFACTS")
    if artifacts:
        Path(artifacts).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(artifacts) / path.name)
