"""The engine: phases, faults of behaviors, maxima modes, purity of the core."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from distarch import (
    Behavior,
    ConfigError,
    CycleMachine,
    Engine,
    Goal,
    Phase,
    PhaseError,
)
from distarch.examples.corridor import run_corridor

from .helpers import Scripted, snap


def test_a_raising_behavior_is_withdrawn_and_the_others_go_on(
    caplog: pytest.LogCaptureFixture,
) -> None:
    bad = Scripted("bad", dist={"distance_m": 0.1}, raise_in="distances")
    good = Scripted("good", dist={"distance_m": 5.0})
    e = Engine([Goal("a", bad), Goal("b", good)], mutexes=["motor"])
    r = e.step(snap(0))
    assert r.winner("motor") == "good"
    assert [(f.behavior, f.hook) for f in r.faults] == [("bad", "distances/counters")]
    assert "boom in distances" in r.faults[0].error
    assert bad.acted() == []
    assert e.statistics().faults == 1
    assert "withdrawn" in caplog.text


@pytest.mark.parametrize("value", [-3.0, math.nan, math.inf])
def test_a_bad_distance_at_run_time_withdraws_the_behavior(value: float) -> None:
    bad = Scripted("bad", dist={"distance_m": value})
    good = Scripted("good", dist={"distance_m": 5.0})
    r = Engine([Goal("a", bad), Goal("b", good)], mutexes=["motor"]).step(snap(0))
    assert r.winner("motor") == "good"
    assert "bad" in r.faults[0].behavior and repr(value) in r.faults[0].error


def test_an_unknown_variable_at_run_time_is_a_fault_naming_it() -> None:
    bad = Scripted("bad", dist={"distnce_m": 1.0})
    r = Engine([Goal("a", bad)], mutexes=["motor"]).step(snap(0))
    assert r.winner("motor") is None
    assert "unknown variable type 'distnce_m'" in r.faults[0].error


def test_raising_in_act_drops_its_commands_only() -> None:
    bad = Scripted("bad", mutexes=("camera",), dist={"pan_rad": 1.0}, raise_in="act")
    good = Scripted("good")
    r = Engine([Goal("a", bad), Goal("b", good)], mutexes=["motor", "camera"]).step(snap(0))
    assert r.owner("motor") == "good"
    assert "camera" not in r.applied
    assert [f.hook for f in r.faults] == ["act"]


def test_global_maxima_span_mutexes_and_per_mutex_do_not() -> None:
    def build(mode: str) -> Engine:
        return Engine(
            [
                Goal("a", Scripted("a", dist={"distance_m": 2.0})),
                Goal("b", Scripted("b", dist={"distance_m": 1.0})),
                Goal("c", Scripted("c", mutexes=("camera",), dist={"distance_m": 8.0})),
            ],
            mutexes=["motor", "camera"],
            maxima=mode,
        )

    g = build("global").step(snap(0))
    assert g.auctions["motor"].maxima == {"distance_m": 8.0}
    assert g.auctions["motor"].activations == {"a": 0.75, "b": 0.875}
    p = build("per_mutex").step(snap(0))
    assert p.auctions["motor"].maxima == {"distance_m": 2.0}
    assert p.auctions["motor"].activations == {"a": 0.0, "b": 0.5}
    with pytest.raises(ConfigError, match="maxima must be one of"):
        build("everywhere")


def test_custom_activation_gets_the_shared_maxima() -> None:
    seen: list[dict[str, float]] = []

    class Custom(Scripted):
        def activation(self, distances, counters, maxima):  # type: ignore[no-untyped-def]
            seen.append(dict(maxima))
            return 0.99

    c = Custom("custom", dist={"distance_m": 9.0})
    r = Engine(
        [Goal("a", c), Goal("b", Scripted("b", dist={"distance_m": 3.0}))], mutexes=["motor"]
    ).step(snap(0))
    assert seen == [{"distance_m": 9.0}]
    assert r.winner("motor") == "custom"
    assert r.auctions["motor"].bid("custom").custom


def test_custom_activation_out_of_range_withdraws() -> None:
    class Custom(Scripted):
        def activation(self, distances, counters, maxima):  # type: ignore[no-untyped-def]
            return 7.0

    r = Engine([Goal("a", Custom("custom")), Goal("b", Scripted("b"))], mutexes=["motor"]).step(
        snap(0)
    )
    assert r.winner("motor") == "b"
    assert r.faults[0].hook == "activation"


def test_cycle_machine_refuses_phases_out_of_order() -> None:
    m = CycleMachine()
    m.begin(0)
    with pytest.raises(PhaseError, match="cannot go from goals to maxima"):
        m.enter(Phase.MAXIMA)
    for p in (Phase.REQUESTS, Phase.MAXIMA, Phase.AWARD, Phase.ACT):
        m.enter(p)
    m.end()
    with pytest.raises(PhaseError, match="cycles must increase"):
        m.begin(0)
    e = Engine([], mutexes=["motor"])
    e.step(snap(5))
    with pytest.raises(PhaseError):
        e.step(snap(5))


def test_behavior_without_act_says_so() -> None:
    class Lazy(Behavior):
        mutexes = ("motor",)

    r = Engine([Goal("a", Lazy())], mutexes=["motor"]).step(snap(0))
    assert "must implement act()" in r.faults[0].error


def test_corridor_example_meets_the_closer_goal_first() -> None:
    results = list(run_corridor())
    met = [ev.goal for r in results for ev in r.events if ev.event == "met"]
    assert met == ["visit_blue", "visit_red"]
    # the camera goal ran beside the motor goals the whole time
    assert all(r.owner("camera") == "sweep_camera" for r in results)


def test_the_same_inputs_give_the_same_awards() -> None:
    a = [r.auctions for r in run_corridor()]
    b = [r.auctions for r in run_corridor()]
    assert a == b


PURE = [
    "distarch",
    "distarch.activation",
    "distarch.auction",
    "distarch.behavior",
    "distarch.commands",
    "distarch.cycle",
    "distarch.engine",
    "distarch.errors",
    "distarch.goals",
    "distarch.variables",
    "distarch.examples.corridor",
]


def test_the_core_imports_no_io() -> None:
    code = (
        "import sys\n"
        f"for m in {PURE!r}: __import__(m)\n"
        "io = ('zenoh', 'asyncio', 'pymunk')\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in io)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
