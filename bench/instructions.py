"""Instructions per cycle: the runtime's CPU cost as a count that the machine's load
does not move.

Cycles/s and CPU time on a shared two-core machine move by 10-30 % from one run to
the next; the number of instructions a cycle executes moves by well under 1 %. So a
change to the runtime's hot path is measured here, by valgrind's callgrind (every
thread of every process counted), on the bench deployment of bench.runtime_cycle
(4 hosts, 3 mutexes, 10 stub behaviors, lockstep) in both act modes:

* ``inprocess``: every host in this one process over the in-memory transport: the
  runtime's own Python work per cycle (messages built, encoded, decoded and
  validated, waits, inboxes, auctions, goals, the report), no Zenoh, no threads;
* ``processes``: every host an OS process over Zenoh, as bench.runtime_cycle runs
  them (bench/harness.py's driver): the Python work plus Zenoh's threads, per host.

Each process zeroes its counters at cycle ``A`` and dumps them at cycle ``B``
(``--window A:B``, lockstep: the marks fall between two cycles), so start-up and
shutdown are left out and one run gives the figure. valgrind runs the code about
50 times slower: the default window takes about 1 minute in process and 3 in
processes per act mode. Needs ``valgrind`` (Debian: ``apt-get install valgrind``).

    python -m bench.instructions --out instructions.json
    python -m bench.instructions --only inprocess --act after_award
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench.deployments import stub_deployment  # noqa: E402

ACTS = ("after_award", "with_requests")
WINDOW = (20, 120)


def _spec(act: str, last: int) -> dict[str, Any]:
    spec = stub_deployment(
        processes=4,
        mutexes=3,
        behaviors=10,
        cycles=last + 5,
        # valgrind slows everything ~50x: nothing may time out or expire meanwhile.
        phase_timeout=120.0,
        startup_timeout=600.0,
        cycle={"act": act},
    )
    spec["zenoh"] = {"lease_ms": 120_000}
    return spec


def _totals(dump: Path) -> int:
    """The instruction count of a callgrind dump (its ``totals:`` line)."""
    m = re.search(r"^totals:\s+(\d+)", dump.read_text(errors="replace"), re.MULTILINE)
    if m is None:
        raise RuntimeError(f"{dump}: no totals line")
    return int(m.group(1))


def _env() -> dict[str, str]:
    # The ROS 2 wheels' bootstrapper re-executes Python once with its library path;
    # that exec would leave valgrind behind (the process would run uninstrumented).
    return {
        **os.environ,
        "_ROS_WHEELS_BOOTSTRAP_COMPLETE": "1",
        "PYTHONHASHSEED": "0",
        "PYTHONPATH": os.pathsep.join(x for x in (str(ROOT), os.environ.get("PYTHONPATH")) if x),
    }


# -- in process ---------------------------------------------------------------------


def _child(act: str, first: int, last: int) -> int:
    """Under callgrind: every host of the deployment in this process, memory bus."""
    import asyncio

    import yaml

    from distarch.hosts.process import settle_memory
    from distarch.runtime.deployment import load_deployment
    from distarch.runtime.host import CycleReport, Host
    from distarch.runtime.memory import MemoryBus

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bench.yaml"
        path.write_text(yaml.safe_dump(_spec(act, last), sort_keys=False))
        plan = load_deployment(path)
    layout = plan.layout()

    def mark(r: CycleReport) -> None:
        if r.cycle in (first, last):
            flag = "-z" if r.cycle == first else "-d"
            subprocess.run(
                ["callgrind_control", flag, str(os.getpid())],
                check=True,
                capture_output=True,
                timeout=120,
            )

    async def main() -> None:
        bus = MemoryBus()
        hosts = [
            Host.from_plan(plan, h, bus.transport(h), on_cycle=mark if h == layout.clock else None)
            for h in layout.hosts
        ]
        for h in hosts:
            await h.transport.start()
        settle_memory()  # as distarch host does
        await asyncio.gather(*(h.run() for h in hosts))

    from distarch.hosts.process import run_event_loop

    async def wrapped() -> int:
        await main()
        return 0

    return run_event_loop(wrapped())


def in_process(act: str, first: int, last: int, tmp: Path) -> dict[str, Any]:
    out = tmp / f"inprocess-{act}.callgrind"
    cmd = [
        "valgrind",
        "--tool=callgrind",
        f"--callgrind-out-file={out}",
        sys.executable,
        "-m",
        "bench.instructions",
        "--child",
        act,
        str(first),
        str(last),
    ]
    p = subprocess.run(cmd, cwd=ROOT, env=_env(), capture_output=True, text=True, timeout=3600)
    if p.returncode != 0:
        raise RuntimeError(f"in-process run failed ({p.returncode}):\n{p.stderr[-2000:]}")
    n = _totals(out.with_name(out.name + ".1"))
    return {"instructions_per_cycle": round(n / (last - first)), "cycles": last - first}


# -- processes ----------------------------------------------------------------------


def processes(act: str, first: int, last: int, tmp: Path, receive: str = "loop") -> dict[str, Any]:
    from bench.harness import run_deployment

    spec = _spec(act, last)
    spec["zenoh"] = {**spec["zenoh"], "receive": receive}
    run = run_deployment(
        spec,
        timeout=3600,
        workdir=tmp / f"processes-{act}-{receive}",
        callgrind=f"{first}:{last}",
    )
    per = {h: round(_totals(p) / (last - first)) for h, p in sorted(run.profiles.items())}
    return {
        "instructions_per_cycle": sum(per.values()),
        "per_host": per,
        "cycles": last - first,
        "messages": {h: d.get("counts", {}) for h, d in run.hosts.items()},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--act", choices=["both", *ACTS], default="both")
    p.add_argument("--only", choices=["inprocess", "processes"])
    p.add_argument("--window", default=f"{WINDOW[0]}:{WINDOW[1]}", help="cycles A:B counted")
    p.add_argument(
        "--receive",
        choices=["loop", "channels"],
        default="loop",
        help="the hosts' zenoh.receive in the processes runs (default: loop)",
    )
    p.add_argument("--out", type=Path)
    p.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        act, first, last = args.child
        return _child(act, int(first), int(last))
    if shutil.which("valgrind") is None or shutil.which("callgrind_control") is None:
        print("valgrind is not installed (apt-get install valgrind): nothing measured")
        return 2
    first, last = (int(x) for x in args.window.split(":"))
    if not 0 < first < last:
        p.error("--window A:B needs 0 < A < B")
    acts = ACTS if args.act == "both" else (args.act,)
    kinds = [args.only] if args.only else ["inprocess", "processes"]
    doc: dict[str, Any] = {
        "bench": "instructions",
        "window": [first, last],
        "receive": args.receive,
        "results": {},
    }
    with tempfile.TemporaryDirectory(prefix="distarch-instructions-") as d:
        tmp = Path(d)
        for kind in kinds:
            for act in acts:
                if kind == "inprocess":
                    res = in_process(act, first, last, tmp)
                    label = f"{kind}/{act}"
                else:
                    res = processes(act, first, last, tmp, args.receive)
                    label = f"{kind}/{act}" + ("" if args.receive == "loop" else f"/{args.receive}")
                doc["results"][label] = res
                hosts = res.get("per_host")
                extra = ("  " + "  ".join(f"{h} {v:,}" for h, v in hosts.items())) if hosts else ""
                n = res["instructions_per_cycle"]
                print(f"{kind:10} {act:14} {n:>12,} instructions per cycle{extra}", flush=True)
    if args.out:
        args.out.write_text(json.dumps(doc, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
