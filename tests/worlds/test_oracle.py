"""The oracle (sim.oracle, sim.evaluate.expect) on hand-made worlds whose answers are
obvious, and the evaluator's switch counting on hand-made award sequences."""

from __future__ import annotations

import math

import pytest

from sim.config import parse_world_config
from sim.evaluate import count_switches, expect
from sim.generate import Case, GoalSpec
from sim.oracle import Oracle, segment_hits_convex, segments_cross

R = 0.225 + 0.05  # the oracle's grown radius: robot radius + clearance


def _cfg(extra: str = "", robot: str = "{x: 1.0, y: 4.0, yaw_deg: 0}",
         targets: str = "[{name: red, color: red, x: 9, y: 4}, "
                        "{name: blue, color: blue, x: 4, y: 4}]") -> object:
    return parse_world_config(
        f"name: t\narena: {{width: 10, height: 8}}\nrobot: {robot}\ntargets: {targets}\n{extra}")


def _case(family: str, cfg: object, critical: str | None = None) -> Case:
    goals = (GoalSpec("visit_blue", "visit_target"), GoalSpec("visit_red", "visit_target"))
    return Case(family, 0, 0, cfg, goals, critical=critical,  # type: ignore[arg-type]
                time_to_start=5.0 if critical else None)


def test_open_arena_straight_ways() -> None:
    o = Oracle(_cfg())  # type: ignore[arg-type]
    way = o.path((1.0, 4.0), (9.0, 4.0))
    assert way is not None
    assert way.length == pytest.approx(8.0)
    assert way.points == ((1.0, 4.0), (9.0, 4.0))
    assert o.closer((1.0, 4.0), {"red": (9.0, 4.0), "blue": (4.0, 4.0)}) == ["blue", "red"]


def test_wall_across_the_way_goes_round_the_nearer_end() -> None:
    # A wall at x = 5 from y = 2 to y = 5: from (1, 4) to (9, 4) the way goes over the
    # top end (1 m above the way) rather than the bottom one (2 m below).
    o = Oracle(_cfg("walls: [{from: [5, 2], to: [5, 5]}]"))  # type: ignore[arg-type]
    way = o.path((1.0, 4.0), (9.0, 4.0))
    assert way is not None
    assert len(way.points) >= 3
    assert max(p[1] for p in way.points) > 5.0 + R - 1e-3
    # Exactly round the two grown corners at (5 +- (0.05 + R), 5 + R).
    c1, c2 = (5 - 0.05 - R, 5 + R), (5 + 0.05 + R, 5 + R)
    expected = math.dist((1, 4), c1) + math.dist(c1, c2) + math.dist(c2, (9, 4))
    assert way.length == pytest.approx(expected, abs=1e-3)
    assert o.visible((1.0, 4.0), (1.0, 7.0))
    assert not o.visible((1.0, 4.0), (9.0, 4.0))
    assert not o.sees((4.0, 3.0), (6.0, 3.0))
    assert o.sees((4.0, 6.0), (6.0, 6.0))


def test_a_long_wall_makes_the_nearer_target_the_farther_way() -> None:
    # Blue is 3 m away as the crow flies but behind a 6 m wall; red is 5 m away in the open.
    cfg = _cfg("walls: [{from: [2.5, 1], to: [2.5, 7]}]",
               targets="[{name: red, color: red, x: 1, y: 7.5}, "
                       "{name: blue, color: blue, x: 4, y: 4}]")
    o = Oracle(cfg)  # type: ignore[arg-type]
    assert o.closer((1.0, 4.0), {"red": (1.0, 7.5), "blue": (4.0, 4.0)}) == ["red", "blue"]
    e = expect(_case("A", cfg))
    assert e.near == "red"
    assert not e.clear  # the straight line says blue, the ways say red: not a clear case


def test_no_way_through_a_closed_wall() -> None:
    o = Oracle(_cfg("walls: [{from: [5, 0], to: [5, 8]}]"))  # type: ignore[arg-type]
    assert o.path((1.0, 4.0), (9.0, 4.0)) is None
    assert o.distance((1.0, 4.0), (9.0, 4.0)) == math.inf


def test_ways_round_either_end_of_a_symmetric_wall() -> None:
    o = Oracle(_cfg("walls: [{from: [5, 3], to: [5, 5]}]"))  # type: ignore[arg-type]
    ways = o.ways((1.0, 4.0), (9.0, 4.0))
    tops = {max(p[1] for p in w.points) > 5.0 for w in ways}
    assert tops == {True, False}  # over the top and under the bottom: equally long
    assert all(w.length <= 1.15 * ways[0].length + 1e-9 for w in ways)


def test_tours_and_bounds_by_hand() -> None:
    o = Oracle(_cfg())  # type: ignore[arg-type]
    # Start (1, 4), blue (4, 4), red (9, 4), radius 0.5, all on one line: the tour
    # drives 2.5 m to blue's circle, then from (3.5, 4) 5.5 - 0.5 = 5 m to red's.
    assert o.tour((1, 4), [(4, 4), (9, 4)], 0.5, geodesic=False) == pytest.approx(7.5)
    assert o.tour((1, 4), [(4, 4), (9, 4)], 0.5) == pytest.approx(7.5)
    # The strict bound may cut both circles: 2.5 + (5 - 1).
    assert Oracle.tour_bound((1, 4), [(4, 4), (9, 4)], 0.5, in_order=True) == pytest.approx(6.5)
    # In the best order (the same here).
    assert Oracle.tour_bound((1, 4), [(9, 4), (4, 4)], 0.5) == pytest.approx(6.5)


def test_expectations_of_each_family() -> None:
    cfg = _cfg()
    a = expect(_case("A", cfg))
    assert a.order == ["visit_blue", "visit_red"] and a.clear
    assert a.ratio_sl == pytest.approx(3 / 8)
    b = expect(_case("B", cfg, critical="red"))
    assert b.order == ["visit_red", "visit_blue"] and b.deadline == 5.0
    # 7.5 m to red's circle, then from (8.5, 4) 4.5 - 0.5 m back to blue's.
    assert b.bound_sl == pytest.approx(7.5 + 4.0)


@pytest.mark.parametrize(("green", "eligible"), [((3.0, 5.0), True), ((2.0, 1.5), True),
                                                 ((0.3, 3.0), False), ((1.0, 7.5), False)])
def test_green_on_the_way_is_eligible_beside_or_behind_it_is_not(
        green: tuple[float, float], eligible: bool) -> None:
    """Green 1 m beside the way to blue is within 3 m of it for metres, and so is green
    2.5 m to the right of it (the camera pans 90 degrees and sees 30 more); green 1.2 m
    behind-right of the start is within range only where the camera on a robot driving
    east cannot turn to it; green 3.5 m off the way is never in range."""
    cfg = _cfg(f"objects: [{{name: green, color: green, x: {green[0]}, y: {green[1]}}}]")
    e = expect(_case("C", cfg))
    assert e.green_eligible is eligible
    assert e.order[0] == "face_green"


def test_segment_predicates() -> None:
    assert segments_cross((0, 0), (2, 2), (0, 2), (2, 0))
    assert not segments_cross((0, 0), (1, 0), (0, 1), (1, 1))
    square = ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0))
    assert segment_hits_convex((-1, 0.5), (2, 0.5), square)
    assert not segment_hits_convex((-1, 0.0), (2, 0.0), square)  # along an edge
    assert not segment_hits_convex((-1, 2), (2, 2), square)


# -- switches -------------------------------------------------------------------------


def test_hand_over_after_a_goal_is_met_is_not_a_switch() -> None:
    winners = ["go_to_blue"] * 50 + ["go_to_red"] * 60
    pre, sus, sus_all = count_switches(winners, {"visit_blue": 50, "visit_red": 110}, 0.1)
    assert (pre, sus, sus_all) == (0, 0, 1)


def test_one_cycle_blips_are_switches_but_not_sustained_ones() -> None:
    winners = ["go_to_blue"] * 30 + ["go_to_red"] + ["go_to_blue"] * 30 + ["go_to_red"] * 5 \
        + ["go_to_blue"] * 20 + ["go_to_red"] * 40
    met = {"visit_blue": 86, "visit_red": 126}
    pre, sus, sus_all = count_switches(winners, met, 0.1)
    assert pre == 4  # blue -> red twice (blips) and red -> blue twice
    assert (sus, sus_all) == (0, 1)  # only the hand-over joins two sustained awards


def test_a_real_change_of_mind_is_a_sustained_switch() -> None:
    winners = ["go_to_blue"] * 30 + ["go_to_red"] * 30 + ["go_to_blue"] * 30 + \
        [None] * 3 + ["go_to_red"] * 10
    met = {"visit_blue": 90, "visit_red": 103}
    pre, sus, sus_all = count_switches(winners, met, 0.1)
    assert (pre, sus, sus_all) == (2, 2, 3)


def test_a_short_award_that_ends_in_its_goal_counts_as_held() -> None:
    winners = ["center_on_green"] * 5 + ["go_to_blue"] * 40
    pre, sus, sus_all = count_switches(winners, {"face_green": 5, "visit_blue": 45}, 0.1)
    assert (pre, sus, sus_all) == (0, 0, 1)
