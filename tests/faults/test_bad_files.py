"""Bad files refused by every command: one line per problem, exit code 2, no traceback,
in bounded time and memory.

Each case is a real ``distarch`` process under a 1 GiB address-space cap
(``RLIMIT_AS``) and a timeout. The cases run concurrently, once per session (a
fixture), and each test checks its own. ``python -m tests.faults.test_bad_files``
prints the table of exit codes, times and peak memory (docs/faults.md).
"""

from __future__ import annotations

import hashlib
import os
import random
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy"
CAP = 1 << 30
TIMEOUT = 60.0
WORKERS = 4


# -- running a command under a cap ----------------------------------------------------


@dataclass(frozen=True)
class Outcome:
    code: int
    stdout: str
    stderr: str
    seconds: float
    peak_mb: float
    timed_out: bool = False


def _cap() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CAP, CAP))


def run_capped(args: list[str], cwd: Path, timeout: float = TIMEOUT) -> Outcome:
    """``python -m distarch.cli ARGS`` under the memory cap: exit code, output, wall
    time and peak resident memory (``wait4``'s ``ru_maxrss``)."""
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        proc = subprocess.Popen(
            [sys.executable, "-m", "distarch.cli", *args],
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=err,
            preexec_fn=_cap,
            start_new_session=True,
        )
        result: list[tuple[int, int, resource.struct_rusage]] = []
        waiter = threading.Thread(target=lambda: result.append(os.wait4(proc.pid, 0)))
        waiter.start()
        waiter.join(timeout)
        timed_out = waiter.is_alive()
        if timed_out:
            os.killpg(proc.pid, signal.SIGKILL)
            waiter.join()
        seconds = time.monotonic() - t0
        _, status, usage = result[0]
        proc.returncode = os.waitstatus_to_exitcode(status)  # reaped by wait4
        out.seek(0)
        err.seek(0)
        return Outcome(
            proc.returncode,
            out.read().decode(errors="replace"),
            err.read().decode(errors="replace"),
            seconds,
            usage.ru_maxrss / 1024,
            timed_out,
        )


# -- the bad files ----------------------------------------------------------------------


def corridor() -> dict[str, object]:
    data: dict[str, object] = yaml.safe_load((DEPLOY / "corridor.yaml").read_text())
    return data


def laughs(levels: int = 9, fanout: int = 9) -> str:
    """A "billion laughs": each level lists the previous one ``fanout`` times."""
    out = [f"lol0: &lol0 [{', '.join(['lol'] * fanout)}]"]
    for i in range(1, levels + 1):
        out.append(f"lol{i}: &lol{i} [{', '.join([f'*lol{i - 1}'] * fanout)}]")
    return "\n".join(out) + "\n"


def world_data() -> dict[str, object]:
    data: dict[str, object] = yaml.safe_load(
        (DEPLOY / "worlds" / "goal-discovery.yaml").read_text()
    )
    return data


def sim_deployment(d: Path, world: str | Path) -> Path:
    text = (DEPLOY / "goal-discovery.yaml").read_text()
    text = text.replace("world: worlds/goal-discovery.yaml", f"world: {world}")
    path = d / f"sim-{hashlib.sha1(str(world).encode()).hexdigest()[:10]}.yaml"
    path.write_text(text)
    return path


def world_file(d: Path, name: str, edit: Callable[[dict[str, object]], object]) -> Path:
    data = world_data()
    edit(data)
    path = d / f"{name}.world.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def set_in(data: dict[str, object], keys: str, value: object) -> None:
    *path, last = keys.split(".")
    node: object = data
    for k in path:
        assert isinstance(node, dict)
        node = node.setdefault(k, {})
    assert isinstance(node, dict)
    node[last] = value


@dataclass(frozen=True)
class Case:
    """A command on a bad file: what it must say (a fragment of its one line)."""

    args: tuple[str, ...]
    says: str
    lines: int = 1


def _cases(d: Path) -> Iterator[tuple[str, Case]]:
    rng = random.Random(16)
    dep = d / "dep.yaml"
    dep.write_text(yaml.safe_dump(corridor(), sort_keys=False))

    def write(name: str, content: str | bytes) -> Path:
        p = d / name
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        return p

    fifo = d / "fifo.yaml"
    os.mkfifo(fifo)  # nobody ever writes: opening it to read would block for ever
    png = b"\x89PNG\r\n\x1a\n" + bytes(rng.randrange(256) for _ in range(4000))

    # -- deployment files
    deployments = {
        "binary": (write("bin.yaml", png), "not UTF-8 text (byte 0x89 at offset 0)"),
        "nul bytes": (write("nul.yaml", "name: x\x00\x00\n"), "control character #x0000"),
        "latin-1": (write("latin.yaml", "name: caf\xe9\n".encode("latin-1")), "not UTF-8"),
        "nested 100k deep": (
            write("deep.yaml", "hosts: " + "[" * 100_000 + "]" * 100_000 + "\n"),
            "exceeded maximum nesting depth",  # libyaml's own limit: 1000 flow levels
        ),
        "nested 100 deep": (
            write("deep100.yaml", "hosts: " + "[" * 100 + "]" * 100 + "\n"),
            "nested more than 64 levels deep",
        ),
        "nested block 200 deep": (
            write("block.yaml", "".join("  " * i + f"k{i}:\n" for i in range(200)) + "x\n"),
            "nested more than 64 levels deep",
        ),
        "billion laughs": (write("laughs.yaml", laughs() + "name: x\n"), "aliases expand"),
        "alias chain 2000 long": (
            write(
                "chain.yaml",
                "a0: &a0 [1]\n" + "".join(f"a{i}: &a{i} [*a{i - 1}]\n" for i in range(1, 2000)),
            ),
            "(aliases expanded)",
        ),
        "2 MiB": (write("big.yaml", "# " + "x" * (2 << 20) + "\n"), "larger than 1048576 bytes"),
        "/dev/zero": (Path("/dev/zero"), "is a device, not a regular deployment file"),
        "FIFO": (fifo, "is a FIFO, not a regular deployment file"),
        "directory": (d, "is a directory, not a regular deployment file"),
        "missing": (d / "nope.yaml", "no such deployment file"),
        "integer of 5000 digits": (
            write("int.yaml", "name: x\ncycle: {max_cycles: " + "9" * 5000 + "}\n"),
            "Exceeds the limit (4300 digits)",
        ),
    }
    for name, (path, says) in deployments.items():
        yield f"check: {name}", Case(("check", str(path)), says)
    for name in ("billion laughs", "/dev/zero", "FIFO"):
        path, says = deployments[name]
        yield f"run: {name}", Case(("run", str(path), "--no-record"), says)
    yield "host: binary", Case(("host", str(deployments["binary"][0]), "--host", "nav"), "UTF-8")
    yield (
        "goal add: --spec @/dev/zero",
        Case(
            ("goal", "add", str(dep), "--spec", "@/dev/zero"),
            "is a device, not a regular goal file",
        ),
    )
    yield (
        "goal add: --spec laughs",
        Case(("goal", "add", str(dep), "--spec", laughs()), "aliases expand"),
    )
    yield "goal add: --spec @FIFO", Case(("goal", "add", str(dep), "--spec", f"@{fifo}"), "FIFO")

    # -- goal parameters of the wrong type (the constructor raises)
    for err, params in (
        ("ValueError", "{target: blue, x: abc, y: 6.0}"),
        ("TypeError", "{target: blue, x: [1, 2], y: 6.0}"),
    ):
        text = (
            (DEPLOY / "goal-discovery.yaml")
            .read_text()
            .replace("{target: blue, x: 5.0, y: 6.0}", params)
            .replace("world: worlds/", f"world: {DEPLOY}/worlds/")
        )
        yield (
            f"check: factory params, {err}",
            Case(
                ("check", str(write(f"params-{err}.yaml", text))),
                f"hosts[1].goals[0].factory.params: bad params for goal 'visit_blue' (goal factory"
                f" 'visit_target'): {err}",
            ),
        )

    # -- worlds
    worlds: dict[str, tuple[Path, str]] = {
        "missing": (d / "no-world.yaml", "no such world file"),
        "/dev/zero": (Path("/dev/zero"), "is a device, not a regular world file"),
        "FIFO": (fifo, "is a FIFO, not a regular world file"),
        "binary": (d / "bin.yaml", "not UTF-8 text"),
        "billion laughs": (write("laughs.world.yaml", laughs()), "aliases expand"),
        "nested 100k deep": (d / "deep.yaml", "exceeded maximum nesting depth"),
        "dt 1e9": (
            world_file(d, "dt", lambda w: set_in(w, "physics.dt", 1e9)),
            "physics.dt: Input should be less than or equal to 1",
        ),
        "dt 1e-6": (
            world_file(d, "dt-small", lambda w: set_in(w, "physics.dt", 1e-6)),
            "physics.dt: Input should be greater than or equal to 0.0001",
        ),
        "dt 0.0005 (200 steps a cycle)": (
            world_file(d, "dt-200", lambda w: set_in(w, "physics.dt", 0.0005)),
            "is 200 physics steps of 0.0005 s, more than 100",
        ),
        "dt 0.03 (not a divisor of the step)": (
            world_file(d, "dt-03", lambda w: set_in(w, "physics.dt", 0.03)),
            "not a whole multiple of the physics step 0.03 s",
        ),
        "20 million rays": (
            world_file(d, "rays", lambda w: set_in(w, "sensors.laser.rays", 20_000_000)),
            "sensors.laser.rays: Input should be less than or equal to 4096",
        ),
        "4096 rays over 400 walls": (
            world_file(
                d,
                "laser-work",
                lambda w: (
                    set_in(w, "sensors.laser.rays", 4096),
                    set_in(
                        w,
                        "walls",
                        [  # in the free north-west corner
                            {
                                "from": [0.2, 6.1 + i * 0.004],
                                "to": [2.0, 6.1 + i * 0.004],
                                "thickness": 0.002,
                            }
                            for i in range(400)
                        ],
                    ),
                ),
            ),
            "ray tests per scan, more than 1000000",
        ),
        "arena 1e9 m": (
            world_file(d, "arena", lambda w: set_in(w, "arena.width", 1e9)),
            "arena.width: Input should be less than or equal to 1000",
        ),
        "NaN robot x": (
            world_file(d, "nan", lambda w: set_in(w, "robot.x", float("nan"))),
            "robot.x: Input should be a finite number",
        ),
        "1000 targets": (
            world_file(
                d,
                "targets",
                lambda w: set_in(
                    w,
                    "targets",
                    [{"name": f"t{i}", "color": "red", "x": 1, "y": 1} for i in range(1000)],
                ),
            ),
            "targets: Tuple should have at most 200 items",
        ),
    }
    for name, (world, says) in worlds.items():
        yield f"check: world {name}", Case(("check", str(sim_deployment(d, world))), says)
    for name in ("/dev/zero", "dt 1e9", "20 million rays", "billion laughs"):
        world, says = worlds[name]
        yield (
            f"run: world {name}",
            Case(("run", str(sim_deployment(d, world)), "--no-record"), says),
        )

    # -- records
    records = {
        "/dev/zero": (Path("/dev/zero"), "not a regular file"),
        "FIFO": (fifo, "not a regular file"),
        "binary": (d / "bin.yaml", "not an MCAP file"),
        "directory": (d, "is a directory"),
        "empty": (write("empty.mcap", b""), "empty file"),
    }
    for name, (path, says) in records.items():
        yield f"summary: {name}", Case(("summary", str(path)), says)
    # In process: a FIFO (only the capped `summary` case reads /dev/zero).
    for cmd in (("why", "--cycle", "1"), ("replay",), ("plot",)):
        yield f"{cmd[0]}: FIFO", Case((cmd[0], str(fifo), *cmd[1:]), "not a regular file")


#: The cases of issue 16's table and a few more, run as processes under the memory cap;
#: the others run in this process through ``distarch.cli.main`` (faster: no start-up).
CAPPED = {
    "check: binary",
    "check: nested 100k deep",
    "check: billion laughs",
    "run: billion laughs",
    "check: /dev/zero",
    "check: FIFO",
    "check: factory params, ValueError",
    "check: world missing",
    "check: world 4096 rays over 400 walls",
    "run: world /dev/zero",
    "run: world dt 1e9",
    "run: world 20 million rays",
    "run: world billion laughs",
    "summary: /dev/zero",
}


def _names() -> list[str]:
    with tempfile.TemporaryDirectory() as d:
        return [name for name, _ in _cases(Path(d))]


def test_the_capped_cases_exist() -> None:
    assert set(_names()) >= CAPPED


@pytest.fixture(scope="module")
def cases(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Case]:
    return dict(_cases(tmp_path_factory.mktemp("bad-files")))


@pytest.fixture(scope="module")
def outcomes(cases: dict[str, Case]) -> dict[str, Outcome]:
    """Every case run once, ``WORKERS`` at a time."""
    with ThreadPoolExecutor(WORKERS) as pool:
        futures = {
            n: pool.submit(run_capped, list(c.args), ROOT) for n, c in cases.items() if n in CAPPED
        }
        return {n: f.result() for n, f in futures.items()}


@pytest.mark.parametrize("name", [n for n in _names() if n in CAPPED])
def test_a_bad_file_is_one_line_and_exit_code_2_under_a_memory_cap(
    name: str, cases: dict[str, Case], outcomes: dict[str, Outcome]
) -> None:
    case, got = cases[name], outcomes[name]
    assert not got.timed_out, f"{name}: still running after {TIMEOUT} s"
    assert got.code == 2, (got.code, got.stdout[-500:], got.stderr[-2000:])
    assert "Traceback" not in got.stderr
    assert got.stdout == ""
    lines = got.stderr.splitlines()
    assert len(lines) == case.lines, lines[:5]
    assert lines[0].startswith(f"distarch {case.args[0]}: "), lines[0]
    assert case.says in lines[0], lines[0]
    assert got.seconds < 20.0
    assert got.peak_mb < 300


@pytest.mark.parametrize("name", [n for n in _names() if n not in CAPPED])
def test_a_bad_file_is_one_line_and_exit_code_2(
    name: str, cases: dict[str, Case], capsys: pytest.CaptureFixture[str]
) -> None:
    from distarch.cli import main as cli_main

    case = cases[name]
    capsys.readouterr()
    code = cli_main(list(case.args))
    out, err = capsys.readouterr()
    assert code == 2, (out[-500:], err[-2000:])
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == case.lines, lines[:5]
    assert lines[0].startswith(f"distarch {case.args[0]}: "), lines[0]
    assert case.says in lines[0], lines[0]


def main() -> None:
    """Print every case's outcome as a table (the figures of docs/faults.md)."""
    print("| case | exit | time (s) | peak RSS (MB) | says |")
    print("| --- | --- | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as d:
        _table(Path(d))


def _table(d: Path) -> None:
    for name, case in _cases(d):
        got = run_capped(list(case.args), ROOT)
        first = (got.stderr.splitlines() or ["(nothing)"])[0]
        says = first if len(first) < 140 else first[:137] + "..."
        print(f"| {name} | {got.code} | {got.seconds:.2f} | {got.peak_mb:.0f} | `{says}` |")


if __name__ == "__main__":
    main()
