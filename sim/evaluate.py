"""The paper's claims measured on generated worlds: one run per world, against an oracle.

``python -m sim.evaluate --family all --worlds 100 --seed 1`` generates 100 worlds of
each family (:mod:`sim.generate`), runs each in process (the core engine against the
simulator, lockstep, step 0.1 s: :func:`sim.loop.run_in_process`, the awards of the
deployment run over processes), compares what happened with what the world's
geometry says should happen (:mod:`sim.oracle`: never the project's activations),
prints a table per family and writes one JSON line per world.

What is measured, per world:

* ``finished``: every user goal met (discovered ones too) within ``max_cycles``;
* ``order``: the user goals in the order they were met, against the oracle's order:
  A and C, the target with the shorter way from the start first (the shorter tour);
  B, the time-critical target first; C, the discovered goal before any visit;
* B ``started_in_time``: the time-critical go-to took the motor, and held it for at
  least 1 s (or until its target was visited), before its time to start ran out;
* ``switches``: every change of the motor's award winner (the README's count,
  hand-overs after a goal is met included); ``preemptions``: changes away from a
  behavior whose goal was still unmet (oscillation, any length); ``sustained``:
  preemptions between awards held at least 1 s (an award that ends with its goal met
  counts as held), what a user sees as the robot changing its mind;
* ``path_ratio``: the path driven until the last goal was met over the straight-line
  tour in the expected order (:meth:`sim.oracle.Oracle.tour`: straight at each target
  in turn, as if there were no walls); ``path_ratio_geo`` over the same tour along
  the shortest collision-free ways; ``path_ratio_strict`` over the strict
  straight-line lower bound (:meth:`sim.oracle.Oracle.tour_bound`, which a robot
  reaches only by clipping each visit circle);
* ``wall_s``: wall-clock seconds of the run.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from multiprocessing import TimeoutError as MPTimeoutError
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import yaml

from distarch.progress import Progress
from sim.generate import DISCOVERY_RANGE, FAMILIES, RADIUS, Case, case_goals, generate
from sim.geometry import Point
from sim.loop import InProcessRun, run_in_process
from sim.oracle import Oracle
from sim.summary import summarize, table
from sim.tally import Tally
from sim.world import World

__all__ = [
    "Expectation",
    "Outcome",
    "evaluate_case",
    "expect",
    "main",
    "measure",
    "summarize",
    "table",
]

#: An award held this long (s) is sustained.
SUSTAINED_S = 1.0
#: The clear cases of A: the closer target's straight-line distance under this
#: fraction of the other's.
CLEAR_RATIO = 0.6
#: Family C: the discovered goal is expected first when green is within the discovery
#: range, in sight, along at least this much (m) of every reasonable way to the closer
#: target (:meth:`sim.oracle.Oracle.ways`: the shortest, and those round the other end
#: of a wall no more than 15 % longer), before its visit circle.
SEEN_ALONG = 1.0
MAX_CYCLES = 1800


@dataclass
class Expectation:
    """What the geometry says about a case."""

    near: str
    """The target with the shorter way from the start."""
    far: str
    ratio_sl: float
    """The nearer target's straight-line distance over the other's."""
    ratio_geo: float
    """The same for the shortest ways."""
    clear: bool
    """A straight-line ratio under :data:`CLEAR_RATIO`, and the shortest ways agree
    on which target is nearer."""
    order: list[str]
    """The user goals in the expected order."""
    bound_sl: float
    """The straight-line tour in the expected order (:meth:`sim.oracle.Oracle.tour`)."""
    bound_geo: float
    """The same along the shortest collision-free ways."""
    bound_strict: float
    """The strict straight-line lower bound (:meth:`sim.oracle.Oracle.tour_bound`)."""
    critical: str | None = None
    deadline: float | None = None
    green_eligible: bool = False
    """C: green within the discovery range and in sight along the way (see
    :data:`SEEN_ALONG`)."""
    green_seen_along: float = 0.0


def expect(case: Case, oracle: Oracle | None = None) -> Expectation:
    """The oracle's expectation for ``case``, from its geometry alone."""
    o = oracle or Oracle(case.world)
    s = case.start
    pts = case.targets
    sl = {n: math.dist(s, p) for n, p in pts.items()}
    geo = {n: o.distance(s, p) for n, p in pts.items()}
    near, far = sorted(pts, key=lambda n: (geo[n], n))
    sl_near = min(sl, key=lambda n: sl[n])
    ratio_sl = min(sl.values()) / max(sl.values())
    ratio_geo = geo[near] / geo[far]
    clear = ratio_sl < CLEAR_RATIO and sl_near == near
    first = case.critical or near
    second = next(n for n in pts if n != first)
    legs = [pts[first], pts[second]]
    bound_sl = o.tour(s, legs, RADIUS, geodesic=False)
    bound_geo = o.tour(s, legs, RADIUS)
    strict = Oracle.tour_bound(s, legs, RADIUS, in_order=True)
    order = [f"visit_{near}", f"visit_{far}"]
    e = Expectation(near, far, ratio_sl, ratio_geo, clear, order, bound_sl, bound_geo, strict)
    if case.family == "B":
        assert case.critical is not None
        other = next(n for n in pts if n != case.critical)
        e.critical, e.deadline = case.critical, case.time_to_start
        e.order = [f"visit_{case.critical}", f"visit_{other}"]
    if case.family == "C":
        green = case.green
        assert green is not None
        ways = o.ways(s, pts[near])
        assert ways
        way = ways[0]
        reach = math.radians(case.world.sensors.camera.pan_limit_deg
                             + case.world.sensors.camera.fov_deg / 2)
        e.green_seen_along = min(_seen_along(o, w.sample(0.05), green, w.length - RADIUS,
                                             reach) for w in ways)
        e.green_eligible = e.green_seen_along >= SEEN_ALONG
        # From the point of the way nearest green (green itself is solid).
        at = min((p for _, p in way.sample(0.05)), key=lambda p: math.dist(p, green))
        after = o.closer(at, pts)
        e.order = ["face_green", *(f"visit_{n}" for n in after)]
    return e


def _seen_along(o: Oracle, samples: Sequence[tuple[float, Point]], green: Point,
                until: float, reach: float = math.pi) -> float:
    """How much (m) of the way, up to ``until`` m along it, has green within the
    discovery range, in sight, and within ``reach`` rad of the way's direction (the
    camera's pan limit plus half its field of view: what a camera on a robot driving
    along the way can be turned to)."""
    total = 0.0
    last: float | None = None
    prev: Point | None = None
    for d, p in samples:
        if d > until:
            break
        heading = None if prev is None or p == prev else math.atan2(p[1] - prev[1],
                                                                   p[0] - prev[0])
        prev = p
        ok = math.dist(p, green) <= DISCOVERY_RANGE and o.sees(p, green)
        if ok and heading is not None:
            off = math.atan2(green[1] - p[1], green[0] - p[0]) - heading
            ok = abs(math.remainder(off, math.tau)) <= reach
        if ok and last is not None:
            total += d - last
        last = d if ok else None
    return total


@dataclass
class Outcome:
    """What a run did, measured."""

    finished: bool
    order: list[str]
    met_t: dict[str, float]
    sim_s: float
    wall_s: float
    switches: int
    preemptions: int
    sustained: int
    sustained_all: int
    """Changes between sustained awards, hand-overs included."""
    path_m: float
    critical_start_t: float | None = None
    added: list[str] = field(default_factory=list)


def _goal_of(behavior: str) -> str:
    if behavior.startswith("go_to_"):
        return "visit_" + behavior.removeprefix("go_to_")
    if behavior.startswith("center_on_"):
        return "face_" + behavior.removeprefix("center_on_")
    return behavior


def award_runs(winners: Sequence[str | None]) -> list[tuple[str, int, int]]:
    """Maximal stretches of cycles with the same award winner: ``(winner, first,
    last)``; cycles with no winner end a stretch."""
    out: list[tuple[str, int, int]] = []
    for n, w in enumerate(winners):
        if w is None:
            continue
        if out and out[-1][0] == w and out[-1][2] == n - 1:
            out[-1] = (w, out[-1][1], n)
        else:
            out.append((w, n, n))
    return out


def count_switches(winners: Sequence[str | None], met_cycle: dict[str, int],
                   step: float) -> tuple[int, int, int]:
    """``(preemptions, sustained, sustained_all)`` of a motor's award winners (see the
    module's docstring); ``met_cycle``: goal -> the cycle it was met."""
    runs = award_runs(winners)

    def unmet_at(goal: str, cycle: int) -> bool:
        m = met_cycle.get(goal)
        return m is None or m > cycle

    pre = 0
    for (w0, _, _), (w1, f1, _) in itertools.pairwise(runs):
        if w0 != w1 and unmet_at(_goal_of(w0), f1):
            pre += 1
    held = [r for r in runs
            if (r[2] - r[1] + 1) * step >= SUSTAINED_S - 1e-9
            or met_cycle.get(_goal_of(r[0]), -10) in (r[2], r[2] + 1)]
    sus = sus_all = 0
    for (w0, _, _), (w1, f1, _) in itertools.pairwise(held):
        if w0 == w1:
            continue
        sus_all += 1
        if unmet_at(_goal_of(w0), f1):
            sus += 1
    return pre, sus, sus_all


def measure(run: InProcessRun, user: Iterable[str], critical: str | None = None) -> Outcome:
    """The :class:`Outcome` of ``run``."""
    users = set(user) | set(run.added)
    first = run.first_met(users)
    met_cycle = {m.goal: m.cycle for m in run.first_met()}
    winners = run.winners("motor")
    pre, sus, sus_all = count_switches(winners, met_cycle, run.step)
    end_t = max((m.t for m in first), default=run.sim_s) if run.finished else run.sim_s
    pts = [p for p in run.trail if p.t <= end_t + 1e-9]
    path = sum(math.hypot(b.x - a.x, b.y - a.y) for a, b in itertools.pairwise(pts))
    crit_t: float | None = None
    if critical is not None:
        beh = f"go_to_{critical}"
        goal = f"visit_{critical}"
        for w, f, last in award_runs(winners):
            if w == beh and ((last - f + 1) * run.step >= SUSTAINED_S - 1e-9
                             or met_cycle.get(goal, -10) in (last, last + 1)):
                crit_t = f * run.step
                break
    return Outcome(run.finished, [m.goal for m in first], {m.goal: round(m.t, 2) for m in first},
                   round(run.sim_s, 2), run.wall_s, run.switches("motor"), pre, sus, sus_all,
                   path, crit_t, list(run.added))


def evaluate_case(family: str, seed: int, index: int, max_cycles: int = MAX_CYCLES,
                  visit: dict[str, Any] | None = None, center: dict[str, Any] | None = None
                  ) -> dict[str, Any]:
    """Generate, run and judge one case; its JSON line as a dict (``visit``, ``center``:
    behavior variants, see :func:`sim.generate.case_goals`)."""
    case = generate(family, seed, index)
    exp = expect(case)
    goals, rules = case_goals(case, visit, center)
    user = [g.name for g in goals if g.condition is not None]
    run = run_in_process(World(case.world), goals, rules, max_cycles=max_cycles)
    out = measure(run, user, exp.critical)
    rec: dict[str, Any] = {
        "family": family, "seed": seed, "index": index, "name": case.name,
        "walls": len(case.world.walls), "blocked": list(case.blocked),
        "expect": asdict(exp), "outcome": asdict(out),
    }
    rec["judged"] = judge(family, exp, out)
    return rec


def judge(family: str, exp: Expectation, out: Outcome) -> dict[str, Any]:
    """The claims, case by case (``None``: the claim does not apply to this case)."""
    visits = [g for g in out.order if g.startswith("visit_")]
    j: dict[str, Any] = {
        "completed": out.finished,
        "closer_first": (visits[:1] == [f"visit_{exp.near}"])
        if exp.clear and family != "B" else None,
        "order_agrees": out.order == exp.order if out.finished else False,
        "path_ratio": out.path_m / exp.bound_sl if out.finished and exp.bound_sl > 0 else None,
        "path_ratio_geo": out.path_m / exp.bound_geo if out.finished and exp.bound_geo > 0
        else None,
        "path_ratio_strict": out.path_m / exp.bound_strict
        if out.finished and exp.bound_strict > 0 else None,
    }
    if family == "B":
        crit = f"visit_{exp.critical}"
        started = out.critical_start_t is not None and exp.deadline is not None \
            and out.critical_start_t <= exp.deadline + 1e-9
        j["critical_first"] = visits[:1] == [crit]
        j["started_in_time"] = started
        j["critical_claim"] = j["critical_first"] and started
    if family == "C":
        first_visit = next((i for i, g in enumerate(out.order) if g.startswith("visit_")),
                           len(out.order))
        faced = "face_green" in out.order[:first_visit]
        j["discovered_first"] = faced if exp.green_eligible else None
        j["discovered_first_any"] = faced
    return j


def plot_case(family: str, seed: int, index: int, path: Path,
              max_cycles: int = MAX_CYCLES, visit: dict[str, Any] | None = None,
              center: dict[str, Any] | None = None) -> dict[str, Any]:
    """Run one case and draw its path, coloured by the motor's owner, into ``path``
    (PNG); return its JSON line as a dict."""
    from sim.render import render_png

    case = generate(family, seed, index)
    exp = expect(case)
    goals, rules = case_goals(case, visit, center)
    user = [g.name for g in goals if g.condition is not None]
    world = World(case.world)
    run = run_in_process(world, goals, rules, max_cycles=max_cycles)
    out = measure(run, user, exp.critical)
    owners = run.owners("motor")
    trail = [(*p, owners[min(len(owners) - 1, int(round(p.t / run.step, 6)))] if owners else None)
             for p in run.trail]
    title = (f"{case.name}: {' > '.join(out.order)} (expected {' > '.join(exp.order)}); "
             f"sustained {out.sustained}, all {out.switches}")
    render_png(world, path, trail, title=title)
    return {"expect": asdict(exp), "outcome": asdict(out)}


def _one(args: tuple[str, int, int, int, dict[str, Any], dict[str, Any]]) -> dict[str, Any]:
    return evaluate_case(*args)


def _indexed(item: tuple[int, tuple[str, int, int, int, dict[str, Any], dict[str, Any]]]
             ) -> tuple[int, dict[str, Any]]:
    return item[0], evaluate_case(*item[1])


def run_all(families: Sequence[str], worlds: int, seed: int, jobs: int = 2,
            max_cycles: int = MAX_CYCLES, first: int = 0, visit: dict[str, Any] | None = None,
            center: dict[str, Any] | None = None, progress: Progress | None = None
            ) -> dict[str, list[dict[str, Any]]]:
    """Evaluate ``worlds`` cases of each family (indices ``first`` on), telling
    ``progress`` (if given) as each world is done; the records in the tasks' order."""
    tasks = [(f, seed, i, max_cycles, visit or {}, center or {})
             for f in families for i in range(first, first + worlds)]
    tally = Tally(progress, families, worlds)
    tally.start(seed, jobs)
    recs: list[dict[str, Any]] = [{}] * len(tasks)
    if jobs > 1:
        with get_context("spawn").Pool(jobs) as pool:
            # Unordered, to tell each world as it is done (the records are put back in
            # the tasks' order); a timeout, to keep a terminal's elapsed time moving.
            it = pool.imap_unordered(_indexed, enumerate(tasks))
            while True:
                try:
                    n, r = it.next(0.1)
                except StopIteration:
                    break
                except MPTimeoutError:
                    tally.tick()
                    continue
                recs[n] = r
                tally.world(r)
    else:
        for n, t in enumerate(tasks):
            recs[n] = _one(t)
            tally.world(recs[n])
    out: dict[str, list[dict[str, Any]]] = {f: [] for f in families}
    for r in recs:
        out[r["family"]].append(r)
    return out


def _pairs(ap: argparse.ArgumentParser, items: Sequence[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            ap.error(f"expected KEY=VALUE, got {item!r}")
        out[key] = yaml.safe_load(value)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.evaluate",
                                 description="The paper's claims on generated worlds.")
    ap.add_argument("--family", default="all", help="A, B, C or all (default)")
    ap.add_argument("--worlds", type=int, default=100, help="worlds per family (default 100)")
    ap.add_argument("--seed", type=int, default=1, help="the seed set (default 1)")
    ap.add_argument("--first", type=int, default=0, help="the first world's index")
    ap.add_argument("--jobs", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--max-cycles", type=int, default=MAX_CYCLES)
    ap.add_argument("--visit", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter for every visit_target goal (a variant, e.g. "
                         "yaw=bearing); repeatable")
    ap.add_argument("--center", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter for the discovered centre-on-colour behavior; repeatable")
    ap.add_argument("--plot", type=Path, default=None, metavar="DIR",
                    help="draw every world whose claims failed into DIR")
    ap.add_argument("--out", type=Path, default=None,
                    help="JSON lines file (default runs/worlds-seed<SEED>.jsonl)")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress on stderr (default: a status line on a terminal, a"
                         " line per world done elsewhere)")
    args = ap.parse_args(argv)
    fams = list(FAMILIES) if args.family == "all" else [args.family]
    for f in fams:
        if f not in FAMILIES:
            ap.error(f"unknown family {f!r}")
    visit, center = _pairs(ap, args.visit), _pairs(ap, args.center)
    t0 = time.perf_counter()
    with Progress(sys.stderr, enabled=not args.no_progress) as progress:
        by = run_all(fams, args.worlds, args.seed, args.jobs, args.max_cycles, args.first,
                     visit, center, progress)
    out = args.out or Path("runs") / f"worlds-seed{args.seed}.jsonl"
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", encoding="utf-8") as fh:
        for f in fams:
            for r in by[f]:
                fh.write(json.dumps(r, sort_keys=True) + "\n")
    print(table(by, args.seed))
    if args.plot is not None:
        args.plot.mkdir(parents=True, exist_ok=True)
        for f in fams:
            for r in by[f]:
                j = r["judged"]
                bad = not j["completed"] or j["closer_first"] is False \
                    or j.get("critical_claim") is False or j.get("discovered_first") is False \
                    or r["outcome"]["sustained"] > 1
                if bad:
                    plot_case(f, args.seed, r["index"], args.plot / f"{r['name']}.png",
                              args.max_cycles, visit, center)
    print(f"\n{sum(len(v) for v in by.values())} worlds in {time.perf_counter() - t0:.1f} s "
          f"wall ({args.jobs} processes); records: {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
