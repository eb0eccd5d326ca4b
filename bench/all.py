"""Every benchmark in one run: one table, one JSON, the plots (PNG).

    python -m bench.all --quick --out bench-out/     # about a minute
    python -m bench.all --out bench-out/             # the full sweep (tens of minutes)

Sections (each also runs alone, see bench/README.md):

- ``cycle``: the runtime's lockstep cycle (4 processes, 3 mutexes, 10 stub behaviors,
  bench/runtime_cycle.py) beside bench/bare_cycle.py's bare zenoh-python cycle with as
  many processes, its ``asyncio``, ``callback`` and ``channel`` variants, with and
  without the all-to-all phase, same run;
- ``scaling``: the runtime's cycles/s and CPU per cycle (all hosts) for 10/30/100/300
  behaviors over 2/4/8 processes, 1 or 3 mutexes, on one host or split over hosts; a
  fitted exponent of per-cycle cost against behaviors (log-log slope);
- ``pytrees``: the in-process engine at 20 behaviors beside py_trees trees of 20 leaves
  (bench/peers_pytrees.py);
- ``dora``: the cross-process arbitration cycle beside the same cycle as a dora-rs
  dataflow of Python nodes (bench/peers_dora.py);
- ``sim``: the simulator's laser scan, blobfinder, physics step, and experiment C end to
  end with every host a process, as simulated s per wall-clock s (bench/sim_speed.py);
- ``realtime``: sensing-to-actuation latency at a 100 Hz period (bench/realtime_latency.py).

Writes ``OUT/bench.json`` (every section's document, the machine, the targets),
``OUT/bench.png`` (the headline comparisons) and ``OUT/scaling.png``. A section that
fails is reported (``status: error``) and the others still run; a peer that cannot run
here (dora-rs or py_trees not installed, dora cannot start) is ``unavailable`` with the
reason. Exit code 1 if a section failed.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import statistics
import subprocess
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # run as a script from a checkout
    sys.path.insert(0, str(ROOT))

from bench import bare_cycle, peers_dora, peers_pytrees, realtime_latency, sim_speed  # noqa: E402
from bench.runtime_cycle import figures_of, machine, run_runtime  # noqa: E402
from bench.scaling import combos  # noqa: E402
from bench.scaling import plot as plot_scaling  # noqa: E402

SECTIONS = ("cycle", "scaling", "pytrees", "dora", "sim", "realtime")
# The runtime in both act modes (the deployment's cycle.act): the paper's order
# (tick, requests, awards, commands: as many hops as the bare cycle), and commands
# offered with the requests (tick, requests: half the hops).
RUNTIME_ACTS = {
    "runtime": "after_award",
    "runtime offered": "with_requests",
    "runtime channels": "after_award",
    "offered channels": "with_requests",
}
# zenoh.receive of each runtime variant (the others: loop, the default).
RUNTIME_RECEIVE = {"runtime channels": "channels", "offered channels": "channels"}


# Issue 17's targets (bench/README.md): the runtime against the bare asyncio cycle of
# the same round, CPU per cycle of all four processes, and how much one CPU burner may
# move a ratio.
TARGET_RATIO = {"after_award": 0.9, "with_requests": 1.3}
TARGET_WORST_OFFERED = 1.0
TARGET_CPU_US = {"after_award": 2500.0, "with_requests": 1500.0}
TARGET_LOADED_WITHIN = 0.2
TARGET_100X8 = 250.0
TARGET_DORA = {"after_award": 1.0, "with_requests": 1.3}
# The bare cycle's variants; with a CPU burner beside them (--burner) only without the
# all-to-all phase, to keep the run short.
BARE_VARIANTS = ("asyncio", "callback", "channel")


class Unavailable(Exception):
    """The section's peer cannot run here; the message says why."""


@contextlib.contextmanager
def cpu_burner(n: int = 1) -> Iterator[None]:
    """``n`` processes that spin on a CPU each while the block runs (a robot's
    computer busy with perception and planning beside the arbitration)."""
    procs: list[subprocess.Popen[bytes]] = []
    try:
        for _ in range(n):
            procs.append(
                subprocess.Popen(
                    [sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL
                )
            )
        yield
    finally:
        for pr in procs:
            pr.kill()
        for pr in procs:
            pr.wait()


# --- sections ----------------------------------------------------------------------


def section_cycle(cfg: dict[str, Any]) -> dict[str, Any]:
    """Runtime lockstep cycle beside the bare cycles (asyncio, callback; a2a off/on)."""
    cycles, warmup, rounds = cfg["cycles"], cfg["warmup"], cfg["rounds"]
    processes, mutexes, behaviors = 4, 3, 10
    per_round: list[dict[str, Any]] = []
    for _ in range(rounds):
        r: dict[str, Any] = {"load_before": list(os.getloadavg())}
        r.update(_measure_round(cfg, (False, True), BARE_VARIANTS))
        r["load_after"] = list(os.getloadavg())
        if cfg.get("burner"):
            # The same round again beside CPU burners: how much a busy machine moves
            # each ratio (issue 17: within 20 % of its quiet value).
            with cpu_burner(cfg["burner"]):
                r["loaded"] = _measure_round(cfg, (False,), BARE_VARIANTS)
        per_round.append(r)
    rows: dict[str, dict[str, float]] = {}
    names = [*RUNTIME_ACTS, *per_round[0]["bare"]]

    def entry(r: dict[str, Any], n: str) -> dict[str, Any]:
        return r[n] if n in RUNTIME_ACTS else r["bare"][n]

    for n in names:
        got = [entry(r, n) for r in per_round if not entry(r, n).get("error")]
        if got:
            rows[n] = {
                k: statistics.median(g[k] for g in got)
                for k in ("cycles_per_s", "median_us", "p99_us", "cpu_us_per_cycle_total")
                if all(g.get(k) is not None for g in got)
            }
    # Median over rounds of each round's ratio, and the worst round.
    keys = sorted({k for r in per_round for k in r["ratios"]})
    ratios = {
        k: statistics.median(r["ratios"][k] for r in per_round if k in r["ratios"]) for k in keys
    }
    worst = {k: min(r["ratios"][k] for r in per_round if k in r["ratios"]) for k in keys}
    load = [x for r in per_round for x in (r["load_before"][0], r["load_after"][0])]
    loaded_rounds = [r["loaded"] for r in per_round if "loaded" in r]
    loaded: dict[str, Any] = {}
    if loaded_rounds:
        lkeys = sorted({k for r in loaded_rounds for k in r["ratios"]})
        lr = {
            k: statistics.median(r["ratios"][k] for r in loaded_rounds if k in r["ratios"])
            for k in lkeys
        }
        loaded = {
            "burners": cfg["burner"],
            "ratios": lr,
            "worst_ratios": {
                k: min(r["ratios"][k] for r in loaded_rounds if k in r["ratios"]) for k in lkeys
            },
            # Each loaded median over the quiet median of the same ratio.
            "over_quiet": {k: lr[k] / ratios[k] for k in lkeys if ratios.get(k)},
            "cpu_us_per_cycle_total": {
                n: statistics.median(
                    r[n]["cpu_us_per_cycle_total"]
                    for r in loaded_rounds
                    if r[n].get("cpu_us_per_cycle_total") is not None
                )
                for n in RUNTIME_ACTS
                if any(r[n].get("cpu_us_per_cycle_total") is not None for r in loaded_rounds)
            },
            # The 1-minute load lags: after a loaded part, the next quiet round's
            # figure still carries the burners'.
            "note": "load_1min of the quiet rounds includes the burners' lagging load",
        }
    return {
        "config": {
            "processes": processes,
            "mutexes": mutexes,
            "behaviors": behaviors,
            "cycles": cycles,
            "warmup": warmup,
            "rounds": rounds,
            "mode": "lockstep",
            "act": RUNTIME_ACTS,
            "receive": RUNTIME_RECEIVE,
        },
        "summary": rows,
        "ratios": ratios,
        "worst_ratios": worst,
        "load_1min": {"min": min(load), "max": max(load)},
        "loaded": loaded,
        "rounds": per_round,
    }


def _measure_round(
    cfg: dict[str, Any], a2a_options: tuple[bool, ...], bare_variants: tuple[str, ...]
) -> dict[str, Any]:
    """One round of the cycle section: the bare cycles, then every runtime variant,
    and each runtime's ratio over each bare cycle of the round (so a burst of load hits
    both sides of a ratio). A run that fails is kept as its error; the round goes on."""
    processes, mutexes, behaviors = 4, 3, 10
    cycles, warmup = cfg["cycles"], cfg["warmup"]
    r: dict[str, Any] = {"bare": {}}
    for a2a in a2a_options:
        for v in bare_variants:
            name = f"{v}{' a2a' if a2a else ''}"
            try:
                got = bare_cycle.run_variant(v, processes - 1, a2a, cycles, warmup)
                r["bare"][name] = asdict(got)
            except TimeoutError as e:
                r["bare"][name] = {"error": str(e)}
    for name, act in RUNTIME_ACTS.items():
        receive = RUNTIME_RECEIVE.get(name, "loop")
        try:
            rt, _ = run_runtime(
                processes, mutexes, behaviors, cycles, warmup, act=act, receive=receive
            )
        except RuntimeError as e:
            r[name] = {"error": str(e)}
            continue
        r[name] = figures_of(rt, "stages")
    r["ratios"] = _round_ratios(r)
    return r


def _round_ratios(r: dict[str, Any]) -> dict[str, float]:
    """Each runtime variant of a round over each bare variant of the same round."""
    return {
        _ratio_name(rt, n): r[rt]["cycles_per_s"] / b["cycles_per_s"]
        for rt in RUNTIME_ACTS
        if rt in r and r[rt].get("cycles_per_s")
        for n, b in r["bare"].items()
        if not b.get("error") and b.get("cycles_per_s")
    }


def _ratio_name(runtime: str, bare: str) -> str:
    return f"{runtime.replace(' ', '_')}_over_bare_{bare.replace(' ', '_')}"


def _loglog_slope(xs: list[float], ys: list[float]) -> float | None:
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys, strict=True) if x > 0 and y > 0]
    if len({p[0] for p in pts}) < 2:
        return None
    mx = statistics.fmean(p[0] for p in pts)
    my = statistics.fmean(p[1] for p in pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx


def section_scaling(cfg: dict[str, Any]) -> dict[str, Any]:
    """The runtime over behaviors x processes x mutexes x split; fits and the 100x8 target."""
    # The grid runs with commands offered with the requests (the faster act mode);
    # the 100 behaviors x 8 processes points also in the paper's order, to compare.
    if cfg["quick"]:
        todo = [(10, 8, 3, False), (100, 8, 3, False)]
    else:
        todo = combos([10, 30, 100, 300], [2, 4, 8], [1, 3])
    # The grid on the loop (as earlier runs, so the exponents compare); the 100 x 8
    # points also on channels (what a host of distarch run takes in lockstep).
    big = [t for t in todo if t[0] == 100 and t[1] == 8]
    runs = (
        [(*t, "with_requests", "loop") for t in todo]
        + [(*t, "after_award", "loop") for t in big]
        + [(*t, act, "channels") for act in ("with_requests", "after_award") for t in big]
    )
    results: list[dict[str, Any]] = []
    for b, procs, m, split, act, receive in runs:
        row: dict[str, Any] = {
            "behaviors": b,
            "processes": procs,
            "mutexes": m,
            "split": split,
            "act": act,
            "receive": receive,
        }
        # Fewer cycles for the big ones (hundreds of behaviors run at tens of cycles/s).
        n = max(cfg["scaling_cycles_min"], cfg["scaling_cycles"] * 30 // max(30, b))
        try:
            rt, _ = run_runtime(
                procs,
                m,
                b,
                n,
                min(cfg["warmup"], n // 5 + 1),
                split=split,
                act=act,
                receive=receive,
            )
            row.update(figures_of(rt))
        except RuntimeError as e:
            row["error"] = str(e)
        results.append(row)
        print(
            f"  scaling {b:4d} behaviors {procs} processes {m} mutexes"
            f"{' split' if split else ''} ({act}, {receive}): "
            + (
                f"{row['cycles_per_s']:.0f} cycles/s, CPU {row['cpu_us_per_cycle_total']:.0f}"
                " us/cycle"
                if "error" not in row
                else "ERROR " + row["error"].splitlines()[0]
            ),
            flush=True,
        )
    fits: dict[str, dict[str, Any]] = {}
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in results:
        if "error" in r or r["act"] != "with_requests" or r["receive"] != "loop":
            continue
        label = f"{r['processes']}p {r['mutexes']}m" + (" split" if r["split"] else "")
        groups.setdefault(label, []).append(r)
    for label, rs in sorted(groups.items()):
        rs.sort(key=lambda r: r["behaviors"])
        xs = [float(r["behaviors"]) for r in rs]
        fits[label] = {
            "behaviors": xs,
            "cpu_exponent": _loglog_slope(xs, [r["cpu_us_per_cycle_total"] for r in rs]),
            "period_exponent": _loglog_slope(xs, [1e6 / r["cycles_per_s"] for r in rs]),
        }
    exps = [
        f[k] for f in fits.values() for k in ("cpu_exponent", "period_exponent") if f[k] is not None
    ]
    at100x8 = [
        r for r in results if "error" not in r and r["behaviors"] == 100 and r["processes"] == 8
    ]
    return {
        "results": results,
        "fits": fits,
        "note": "exponent: slope of log(cost) on log(behaviors); 1.0 = linear",
        "max_exponent": max(exps) if exps else None,
        "meets_linear": bool(exps) and max(exps) <= 1.0,
        "at_100_behaviors_8_processes": [
            {k: r[k] for k in ("mutexes", "split", "act", "receive", "cycles_per_s")}
            for r in at100x8
        ],
        "meets_250_at_100x8": bool(at100x8)
        and min(r["cycles_per_s"] for r in at100x8) >= TARGET_100X8,
    }


def section_pytrees(cfg: dict[str, Any]) -> dict[str, Any]:
    doc = peers_pytrees.run(
        20, 3, cfg["pytrees_cycles"], min(200, cfg["pytrees_cycles"]), cfg["pytrees_rounds"]
    )
    if doc["error"]:
        raise Unavailable(doc["error"])
    return doc


def section_dora(cfg: dict[str, Any]) -> dict[str, Any]:
    why = peers_dora.unavailable()
    if why:
        raise Unavailable(why)
    doc = peers_dora.run(cfg["cycles"], cfg["warmup"], cfg["rounds"])
    if doc["dora_error"] and all(
        "no result written" in str(r.get("error")) for r in doc["rounds"]["dora-rs"]
    ):
        raise Unavailable(f"dora could not start here: {doc['dora_error']}")
    return doc


def section_sim(cfg: dict[str, Any]) -> dict[str, Any]:
    doc = sim_speed.run(cfg["quick"])
    if "error" in doc["experiment_c_processes"]:
        raise RuntimeError(doc["experiment_c_processes"]["error"])
    return doc


def section_realtime(cfg: dict[str, Any]) -> dict[str, Any]:
    doc = realtime_latency.run(cfg["realtime_cycles"], min(cfg["warmup"], 100), 0.01)
    if doc.get("error"):  # the run itself failed (none applied in time is a result)
        raise RuntimeError(doc["error"])
    offered = realtime_latency.run(
        cfg["realtime_cycles"], min(cfg["warmup"], 100), 0.01, act="with_requests"
    )
    offered.pop("latencies_ms", None)
    doc["offered"] = offered
    return doc


RUNNERS: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
    "cycle": section_cycle,
    "scaling": section_scaling,
    "pytrees": section_pytrees,
    "dora": section_dora,
    "sim": section_sim,
    "realtime": section_realtime,
}


# --- the table ---------------------------------------------------------------------


def _f(x: float | None, fmt: str = ".0f") -> str:
    return "-" if x is None else format(x, fmt)


def table(doc: dict[str, Any]) -> list[tuple[str, str, str, str]]:
    """(what, figure, target, verdict) rows."""
    rows: list[tuple[str, str, str, str]] = []
    s = doc["sections"]

    def bad(name: str) -> bool:
        if s.get(name, {}).get("status") != "ok":
            st = s.get(name, {"status": "skipped", "reason": "not selected"})
            rows.append((name, f"{st['status']}: {str(st.get('reason', ''))[:70]}", "", ""))
            return True
        return False

    if not bad("cycle"):
        c = s["cycle"]["result"]["summary"]
        for n, r in c.items():
            rows.append(
                (
                    f"cycle: {n + ' (4p 3m 10b)' if n in RUNTIME_ACTS else 'bare ' + n}",
                    f"{r['cycles_per_s']:.0f} c/s, med {r['median_us']:.0f} us,"
                    f" p99 {r['p99_us']:.0f} us"
                    + (
                        f", CPU {r['cpu_us_per_cycle_total']:.0f} us/cycle"
                        if r.get("cpu_us_per_cycle_total") is not None
                        else ""
                    ),
                    "",
                    "",
                )
            )
        res = s["cycle"]["result"]
        load = res.get("load_1min")
        loaded = res.get("loaded") or {}
        for n, act in RUNTIME_ACTS.items():
            key = _ratio_name(n, "asyncio")
            rat = res["ratios"].get(key)
            low = res.get("worst_ratios", {}).get(key)
            want = TARGET_RATIO[act]
            ok = rat is not None and rat >= want
            if act == "with_requests":
                ok = ok and low is not None and low >= TARGET_WORST_OFFERED
            rows.append(
                (
                    f"cycle: {n} / bare asyncio",
                    f"{_f(rat, '.2f')}x median of {len(res['rounds'])} rounds,"
                    f" worst {_f(low, '.2f')}x"
                    + (f"; load {load['min']:.1f}-{load['max']:.1f}" if load else ""),
                    f">= {want}x"
                    + (f", worst >= {TARGET_WORST_OFFERED}x" if act == "with_requests" else ""),
                    "-" if rat is None else ("met" if ok else "MISSED"),
                )
            )
            cpu = c.get(n, {}).get("cpu_us_per_cycle_total")
            rows.append(
                (
                    f"cycle: {n}, CPU per cycle (4 processes)",
                    f"{_f(cpu)} us",
                    f"<= {TARGET_CPU_US[act]:.0f} us",
                    "-" if cpu is None else ("met" if cpu <= TARGET_CPU_US[act] else "MISSED"),
                )
            )
            if loaded:
                lr = loaded["ratios"].get(key)
                oq = loaded["over_quiet"].get(key)
                rows.append(
                    (
                        f"cycle: {n} / bare asyncio, {loaded['burners']} CPU burner(s)",
                        f"{_f(lr, '.2f')}x (worst {_f(loaded['worst_ratios'].get(key), '.2f')}x),"
                        f" {_f(oq, '.2f')} of quiet",
                        f"within {TARGET_LOADED_WITHIN:.0%} of quiet",
                        "-"
                        if oq is None
                        else ("met" if abs(oq - 1) <= TARGET_LOADED_WITHIN else "MISSED"),
                    )
                )
    if not bad("scaling"):
        sc = s["scaling"]["result"]
        for label, f in sc["fits"].items():
            rows.append(
                (
                    f"scaling {label}: cost exponent",
                    f"CPU {_f(f['cpu_exponent'], '.2f')}, period {_f(f['period_exponent'], '.2f')}"
                    f" over {','.join(str(int(x)) for x in f['behaviors'])} behaviors",
                    "<= 1 (linear)",
                    "",
                )
            )
        rows.append(
            (
                "scaling: worst exponent",
                _f(sc["max_exponent"], ".2f"),
                "<= 1.0",
                "met" if sc["meets_linear"] else "MISSED",
            )
        )
        for r in sc["at_100_behaviors_8_processes"]:
            rows.append(
                (
                    f"scaling: 100 behaviors, 8 processes, {r['mutexes']}m"
                    + (" split" if r["split"] else "")
                    + f" ({r.get('act', 'after_award')}, {r.get('receive', 'loop')})",
                    f"{r['cycles_per_s']:.0f} c/s",
                    f">= {TARGET_100X8:.0f} c/s",
                    "met" if r["cycles_per_s"] >= TARGET_100X8 else "MISSED",
                )
            )
    if not bad("pytrees"):
        p = s["pytrees"]["result"]["summary"]
        e = p["distarch-engine"]
        rows.append(
            (
                "in-process: distarch Engine.step, 20 behaviors",
                f"{e['cycles_per_s']:.0f} c/s, med {e['median_us']:.0f} us",
                "",
                "",
            )
        )
        for k in peers_pytrees.TREES:
            t = p.get(f"py_trees-{k}")
            if t:
                ratio = p[f"engine_over_py_trees_{k}"]
                rows.append(
                    (
                        f"in-process: py_trees tick, 20 leaves, {k}",
                        f"{t['cycles_per_s']:.0f} c/s, med {t['median_us']:.0f} us;"
                        f" engine/py_trees {ratio:.2f}x",
                        "engine >= py_trees",
                        "met" if ratio >= 1 else "MISSED",
                    )
                )
    if not bad("dora"):
        d = s["dora"]["result"]
        for n, r in d["summary"].items():
            fig = (
                f"{r['cycles_per_s']:.0f} c/s, med {r['median_us']:.0f} us, p99 {r['p99_us']:.0f}"
                if "cycles_per_s" in r
                else f"ERROR {str(r.get('error'))[:60]}"
            )
            rows.append((f"arbitration 1m+3b: {n}", fig, "", ""))
        for label, act, key in (
            ("after_award", "after_award", "distarch_over_dora"),
            ("with_requests", "with_requests", "distarch_offered_over_dora"),
            ("after_award, channels", "after_award", "distarch_channels_over_dora"),
            ("with_requests, channels", "with_requests", "distarch_offered_channels_over_dora"),
        ):
            if key not in d:
                continue
            ratio = d.get(key)
            want = TARGET_DORA[act]
            ok = ratio is not None and (ratio > want if want == 1.0 else ratio >= want)
            rows.append(
                (
                    f"arbitration: distarch ({label}) / dora-rs",
                    _f(ratio, ".2f") + "x",
                    f"> {want}x" if want == 1.0 else f">= {want}x",
                    "-" if ratio is None else ("met" if ok else "MISSED"),
                )
            )
    if not bad("sim"):
        sm = s["sim"]["result"]
        pa = sm["parts"]
        rows.append(
            (
                "sim parts (us)",
                f"physics {pa['us_per_physics_step']}, laser {pa['us_per_laser_scan_vectorised']},"
                f" blobfinder {pa['us_per_blobfinder_update']}",
                "",
                "",
            )
        )
        for key, label in (
            ("experiment_c_processes", "after_award"),
            ("experiment_c_processes_offered", "with_requests"),
        ):
            c = sm.get(key)
            if c is None or "error" in c:
                continue
            rows.append(
                (
                    f"experiment C, hosts as processes, whole launch ({label})",
                    f"{c['whole_launch_speed']:.1f}x real time ({c['simulated_s']:.1f} s in"
                    f" {c['whole_launch_wall_s']:.2f} s)",
                    ">= 20x",
                    "met" if c["whole_launch_speed"] >= 20 else "MISSED",
                )
            )
            if "cycles_only_speed" in c:
                rows.append(
                    (
                        f"experiment C, hosts as processes, cycles only ({label})",
                        f"{c['cycles_only_speed']:.1f}x ({c['ms_per_cycle']:.2f} ms/cycle)",
                        ">= 20x",
                        "met" if c["cycles_only_speed"] >= 20 else "MISSED",
                    )
                )
        i = sm["experiment_c_in_process"]
        rows.append(("experiment C, in process", f"{i['sim_to_wall_speed']}x", "", ""))
    if not bad("realtime"):
        res = s["realtime"]["result"]
        for label, r in (("after_award", res), ("with_requests", res.get("offered"))):
            if not r or "sense_to_actuate_p99_ms" not in r:
                continue
            figure = (
                f"med {r['sense_to_actuate_median_ms']:.2f} ms, p99"
                f" {r['sense_to_actuate_p99_ms']:.2f} ms"
                if r.get("samples")
                else "none applied in time"
            )
            rows.append(
                (
                    f"realtime 100 Hz: sensing-to-actuation ({label})",
                    f"{figure} ({r['cycles_per_s']:.1f} c/s)",
                    f"p99 < {realtime_latency.TARGET_P99_MS:g} ms",
                    "met" if r["meets_target"] else "MISSED",
                )
            )
    return rows


def print_table(rows: list[tuple[str, str, str, str]]) -> None:
    w = [max(len(r[i]) for r in rows) for i in range(4)] if rows else [0] * 4
    for r in rows:
        print("  ".join(x.ljust(w[i]) for i, x in enumerate(r)).rstrip())


# --- plots -------------------------------------------------------------------------


def plot(doc: dict[str, Any], path: Path) -> None:
    """The headline comparisons, one panel each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = doc["sections"]
    fig, axes = plt.subplots(2, 3, figsize=(16, 8.5))
    ax = axes.flat

    def bars(a: Any, labels: list[str], values: list[float], title: str, ylabel: str) -> None:
        a.bar(labels, values, color=["#c33" if "distarch" in x else "#888" for x in labels])
        for i, v in enumerate(values):
            a.text(i, v, f"{v:.0f}" if v >= 10 else f"{v:.1f}", ha="center", va="bottom")
        a.set_title(title, fontsize=10)
        a.set_ylabel(ylabel)
        a.tick_params(axis="x", labelrotation=20, labelsize=8)

    def na(a: Any, name: str) -> None:
        st = s.get(name, {"status": "not run"})
        a.text(0.5, 0.5, f"{name}: {st['status']}", ha="center", transform=a.transAxes)
        a.set_axis_off()

    if s.get("cycle", {}).get("status") == "ok":
        c = s["cycle"]["result"]["summary"]
        bars(
            next(ax),
            [(f"distarch {n}" if n in RUNTIME_ACTS else f"bare {n}") for n in c],
            [r["cycles_per_s"] for r in c.values()],
            "lockstep cycle, 4 processes (3 mutexes, 10 behaviors)",
            "cycles/s",
        )
    else:
        na(next(ax), "cycle")
    if s.get("dora", {}).get("status") == "ok":
        d = s["dora"]["result"]["summary"]
        ok = {n: r for n, r in d.items() if "cycles_per_s" in r}
        bars(
            next(ax),
            [n.replace("distarch-", "distarch ") for n in ok],
            [r["cycles_per_s"] for r in ok.values()],
            "arbitration cycle, 1 mutex + 3 behavior processes",
            "cycles/s",
        )
    else:
        na(next(ax), "dora")
    if s.get("pytrees", {}).get("status") == "ok":
        p = s["pytrees"]["result"]["summary"]
        ok = {n: r for n, r in p.items() if isinstance(r, dict)}
        bars(
            next(ax),
            [n.replace("distarch-engine", "distarch engine") for n in ok],
            [r["median_us"] for r in ok.values()],
            "in process, 20 behaviors / leaves: median per cycle",
            "us",
        )
    else:
        na(next(ax), "pytrees")
    if s.get("sim", {}).get("status") == "ok":
        sm = s["sim"]["result"]
        labels = []
        vals = []
        for key, tag in (
            ("experiment_c_processes", ""),
            ("experiment_c_processes_offered", " (offered)"),
        ):
            c = sm.get(key, {})
            if "whole_launch_speed" in c:
                labels.append(f"processes, whole launch{tag}")
                vals.append(c["whole_launch_speed"])
            if "cycles_only_speed" in c:
                labels.append(f"processes, cycles only{tag}")
                vals.append(c["cycles_only_speed"])
        labels.append("in process")
        vals.append(sm["experiment_c_in_process"]["sim_to_wall_speed"])
        a = next(ax)
        bars(a, labels, vals, "experiment C: simulated s per wall-clock s", "x real time")
        a.axhline(20, color="k", ls="--", lw=1)
    else:
        na(next(ax), "sim")
    if s.get("realtime", {}).get("status") == "ok":
        a = next(ax)
        lat = doc["_realtime_latencies_ms"]
        a.hist(lat, bins=60, color="#c33")
        r = s["realtime"]["result"]
        if r.get("samples"):
            a.axvline(r["sense_to_actuate_p99_ms"], color="k", ls="--", lw=1, label="p99")
        else:
            a.text(0.5, 0.5, "no command applied in time", ha="center", transform=a.transAxes)
        a.axvline(5.0, color="#888", ls=":", lw=1, label="target 5 ms")
        a.set_title("realtime 100 Hz: sensing-to-actuation", fontsize=10)
        a.set_xlabel("ms")
        a.legend(fontsize=8)
    else:
        na(next(ax), "realtime")
    if s.get("scaling", {}).get("status") == "ok":
        a = next(ax)
        for label, f in s["scaling"]["result"]["fits"].items():
            rs = [
                r
                for r in s["scaling"]["result"]["results"]
                if "error" not in r
                and f"{r['processes']}p {r['mutexes']}m" + (" split" if r["split"] else "") == label
            ]
            rs.sort(key=lambda r: r["behaviors"])
            a.loglog(
                [r["behaviors"] for r in rs],
                [r["cpu_us_per_cycle_total"] / 1e3 for r in rs],
                marker="o",
                label=f"{label} (exp {_f(f['cpu_exponent'], '.2f')})",
            )
        a.set_xlabel("behaviors")
        a.set_ylabel("CPU ms per cycle, all hosts")
        a.set_title("per-cycle cost vs behaviors (log-log)", fontsize=10)
        a.legend(fontsize=6)
        a.grid(alpha=0.3, which="both")
    else:
        na(next(ax), "scaling")
    m = doc["machine"]
    fig.suptitle(
        f"distarch benchmarks ({m['cpus']} CPUs, load {m['loadavg_1min']:.1f},"
        f" zenoh {m['zenoh']}, Python {m['python']})"
        + (" --quick" if doc["config"]["quick"] else "")
    )
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# --- main --------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="small counts: about a minute")
    p.add_argument("--out", type=Path, default=Path("bench-out"), help="directory (bench-out)")
    p.add_argument("--only", help=f"comma-separated sections among {','.join(SECTIONS)}")
    p.add_argument("--skip", default="", help="comma-separated sections to leave out")
    p.add_argument("--cycles", type=int, help="measured cycles of the cross-process benches")
    p.add_argument("--warmup", type=int)
    p.add_argument("--rounds", type=int)
    p.add_argument(
        "--burner",
        type=int,
        default=0,
        metavar="N",
        help="run each round of the cycle section again beside N CPU burners (issue 17: 1)",
    )
    a = p.parse_args(argv)
    only = [x for x in (a.only or ",".join(SECTIONS)).split(",") if x]
    skip = {x for x in a.skip.split(",") if x}
    for x in [*only, *skip]:
        if x not in SECTIONS:
            p.error(f"unknown section {x!r}; choose among {', '.join(SECTIONS)}")
    cycles = a.cycles or (500 if a.quick else 3000)
    cfg: dict[str, Any] = {
        "quick": a.quick,
        "cycles": cycles,
        "warmup": a.warmup if a.warmup is not None else (50 if a.quick else 200),
        # The full run's headline comparison: the median of 5 rounds and the worst.
        "rounds": a.rounds or (1 if a.quick else 5),
        "scaling_cycles": min(cycles, 200) if a.quick else 600,
        "scaling_cycles_min": min(cycles, 50 if a.quick else 150),
        "pytrees_cycles": min(10 * cycles, 2000) if a.quick else 4000,
        # Five short rounds rather than two long ones: the median over rounds then
        # shrugs off a burst of load on this shared machine.
        "pytrees_rounds": 2 if a.quick else 5,
        "realtime_cycles": cycles if a.quick else 3000,
        "burner": a.burner,
    }
    doc: dict[str, Any] = {"bench": "all", "machine": machine(), "config": cfg, "sections": {}}
    t_all = time.perf_counter()
    for name in SECTIONS:
        if name not in only or name in skip:
            doc["sections"][name] = {"status": "skipped", "reason": "not selected"}
            continue
        print(f"== {name}", flush=True)
        t0 = time.perf_counter()
        try:
            res = RUNNERS[name](cfg)
            doc["sections"][name] = {"status": "ok", "result": res}
        except Unavailable as e:
            doc["sections"][name] = {"status": "unavailable", "reason": str(e)}
            print(f"  unavailable: {e}", flush=True)
        except Exception as e:
            doc["sections"][name] = {
                "status": "error",
                "reason": f"{type(e).__name__}: {e}",
                "traceback": traceback.format_exc(),
            }
            print(f"  ERROR {type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}")
        doc["sections"][name]["seconds"] = time.perf_counter() - t0
    doc["seconds"] = time.perf_counter() - t_all
    rows = table(doc)
    doc["table"] = [
        dict(zip(("what", "figure", "target", "verdict"), r, strict=True)) for r in rows
    ]
    print()
    print_table(rows)
    print(f"\n{doc['seconds']:.0f} s; files in {a.out}/")
    a.out.mkdir(parents=True, exist_ok=True)
    if doc["sections"]["realtime"]["status"] == "ok":
        # Kept for the histogram only (not in the JSON: thousands of numbers).
        doc["_realtime_latencies_ms"] = doc["sections"]["realtime"]["result"].pop(
            "latencies_ms", []
        )
    plot(doc, a.out / "bench.png")
    doc.pop("_realtime_latencies_ms", None)
    if doc["sections"]["scaling"]["status"] == "ok":
        plot_scaling(
            {"machine": doc["machine"], "results": doc["sections"]["scaling"]["result"]["results"]},
            a.out / "scaling.png",
        )
    (a.out / "bench.json").write_text(json.dumps(doc, indent=2) + "\n")
    return 1 if any(s["status"] == "error" for s in doc["sections"].values()) else 0


if __name__ == "__main__":
    sys.exit(main())
