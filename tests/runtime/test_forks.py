"""``distarch run``'s hosts forked from the launcher (distarch.hosts.forks): the same
runs as hosts started anew, the children's ends (exit codes, signals, never started),
and when the launcher does not fork."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

from distarch.record import read_record

ROOT = Path(__file__).resolve().parents[2]
CORRIDOR = ROOT / "deploy" / "corridor.yaml"


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "DISTARCH_FORK"}
    return {**env, "PYTHONPATH": str(ROOT), **extra}


def _run(path: Path, record: Path, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "distarch.cli", "run", str(path), "--record", str(record)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=record.parent,
        env=_env(**env),
    )


def _winners(record: Path) -> list[dict[str, str | None]]:
    return [{m: a.winner for m, a in c.auctions.items()} for c in read_record(record).cycles]


def test_forked_hosts_award_what_hosts_started_anew_award(tmp_path: Path) -> None:
    spec = yaml.safe_load(CORRIDOR.read_text())
    spec["plugins"] = ["tests.runtime.behaviors_for_tests"]
    spec["hosts"][0]["devices"] = {"type": "tests.runtime.behaviors_for_tests:ProcessCorridor"}
    path = tmp_path / "corridor.yaml"
    path.write_text(yaml.safe_dump(spec))
    (tmp_path / "forked").mkdir()
    (tmp_path / "anew").mkdir()
    forked = _run(path, tmp_path / "forked" / "run.mcap")
    anew = _run(path, tmp_path / "anew" / "run.mcap", DISTARCH_FORK="0")
    assert forked.returncode == 0, forked.stderr[-3000:]
    assert anew.returncode == 0, anew.stderr[-3000:]
    built = "[robot] WARNING corridor devices built in"
    assert f"{built} distarch-robot, forked" in forked.stderr.splitlines()
    assert any(
        line.startswith(built) and line.endswith("started anew")
        for line in anew.stderr.splitlines()
    ), anew.stderr[-2000:]
    # The goals met, in the same cycles, and every award the same: lockstep runs are
    # the same run however their processes began.
    met = [line for line in forked.stdout.splitlines() if " met at cycle " in line]
    assert met and met == [line for line in anew.stdout.splitlines() if " met at cycle " in line]
    winners = _winners(tmp_path / "forked" / "run.mcap")
    assert len(winners) > 10 and winners == _winners(tmp_path / "anew" / "run.mcap")


# Run in a process of its own: this one (pytest's) runs threads, so it may not fork.
_CHILDREN = r"""
import asyncio, json, os, signal, sys, threading
from distarch.hosts.forks import fork_hosts, fork_possible, release

corridor, missing = sys.argv[1], sys.argv[2]
# As under a terminal: a shell that started this job in the background (CI's) leaves
# SIGINT ignored, and a forked child would inherit that.
signal.signal(signal.SIGINT, signal.default_int_handler)
out = {"possible": fork_possible()}
forks = fork_hosts(["ok", "bad", "sigint", "killed", "unused"])
out["forked"] = sorted(forks)
pids = {h: f.pid for h, f in forks.items()}

async def main():
    res = {}
    for h, argv in (("ok", ["check", corridor]), ("bad", ["check", missing])):
        p = await forks[h].start(argv)
        text = (await p.stdout.read()).decode(), (await p.stderr.read()).decode()
        res[h] = [await p.wait(), *text]
    # Ended before they were started: a Ctrl-C while waiting, a SIGKILL.
    os.kill(pids["sigint"], signal.SIGINT)
    os.kill(pids["killed"], signal.SIGKILL)
    for h in ("sigint", "killed"):
        p = await forks[h].start(["check", corridor])
        res[h] = [await p.wait()]
    try:
        await forks["ok"].start(["check", corridor])
    except RuntimeError as e:
        res["again"] = str(e)
    return res

out.update(asyncio.run(main()))
release(forks)
try:
    os.waitpid(pids["unused"], os.WNOHANG)
    out["unused reaped"] = False
except ChildProcessError:
    out["unused reaped"] = True
out["names"] = sorted(set(open(f"/proc/self/task/{t}/comm").read().strip()
                          for t in os.listdir("/proc/self/task")))
t = threading.Thread(target=threading.Event().wait, args=(5,), daemon=True)
t.start()
out["with a thread"] = fork_possible()
out["with a thread forks"] = fork_hosts(["x"]) == {}
print(json.dumps(out))
"""


def test_a_forked_child_ends_with_its_commands_code_a_signal_or_unused(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", _CHILDREN, str(CORRIDOR), str(tmp_path / "missing.yaml")],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = json.loads(proc.stdout.splitlines()[-1])
    assert out["possible"] is None
    assert out["forked"] == ["bad", "killed", "ok", "sigint", "unused"]
    code, stdout, stderr = out["ok"]
    assert code == 0 and "corridor" in stdout and stderr == "", out["ok"]
    code, stdout, stderr = out["bad"]
    assert code == 2 and stdout == "" and stderr.startswith("distarch check: "), out["bad"]
    assert len(stderr.splitlines()) == 1, stderr
    assert out["sigint"] == [130]
    assert out["killed"] == [-9]
    assert "started already" in out["again"]
    assert out["unused reaped"] is True
    assert out["with a thread"] == "2 Python threads" and out["with a thread forks"]


def test_the_launcher_does_not_fork_when_told_not_to() -> None:
    code = "from distarch.hosts.forks import fork_possible; print(fork_possible())"
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=60,
        env=_env(DISTARCH_FORK="0"),
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "DISTARCH_FORK=0", proc.stderr
