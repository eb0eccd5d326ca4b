"""A third-party robot (examples/toyrobot) found by its entry point, as installed.

The example's distribution is made visible to ``importlib.metadata`` the way an
installed one is: a ``.dist-info`` directory (its METADATA and entry_points.txt, as
``pip install`` writes them) on ``sys.path`` of the processes that run it. No pip run
(slow, and it would change this environment for every other test).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from distarch.runtime.deployment import DeploymentError, load_deployment

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "toyrobot"


def _installed(tmp_path: Path) -> dict[str, str]:
    """An environment in which the example is an installed distribution."""
    project = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())["project"]
    dist = tmp_path / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n"
    )
    lines = []
    for group, points in project["entry-points"].items():
        lines.append(f"[{group}]")
        lines += [f"{name} = {value}" for name, value in points.items()]
    (dist / "entry_points.txt").write_text("\n".join(lines) + "\n")
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(tmp_path), str(EXAMPLE / "src"), env.get("PYTHONPATH", "")]
    ).rstrip(os.pathsep)
    return env


def _distarch(env: dict[str, str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "distarch.cli", *args],
        capture_output=True, text=True, timeout=120, cwd=REPO, env=env,
    )


def test_the_example_robot_is_found_by_its_entry_point_and_runs(tmp_path: Path) -> None:
    env = _installed(tmp_path)
    toy = str(EXAMPLE / "toy.yaml")
    check = _distarch(env, "check", toy)
    assert check.returncode == 0, check.stderr
    assert "host robot: clock; devices toy; mutexes motor" in check.stdout
    run = _distarch(env, "run", toy, "--no-record")
    assert run.returncode == 0, run.stdout + run.stderr
    assert re.search(r"goal visit_dock met at cycle \d+", run.stdout), run.stdout


def test_without_the_distribution_the_type_is_unknown() -> None:
    with pytest.raises(DeploymentError, match=r"unknown devices type 'toy' \(registered: "):
        load_deployment(EXAMPLE / "toy.yaml")
