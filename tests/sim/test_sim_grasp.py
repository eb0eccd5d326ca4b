"""A grasp and a go-to that both want the motor (a reviewer's world): they compare on
the way each has left, so one holds the motor and both goals are met. Before, the
grasp reported only ``grip_m`` and ``yaw_rad``, the go-to ``distance_m`` and
``time_to_start_s``: no variable in common, every ratio 1, and the denial counters
alone decided, so the motor changed hands every cycle and neither goal was met."""

from __future__ import annotations

import itertools

from distarch.behaviors import Grasp, visit_target_goal
from distarch.behaviors.conditions import Holding
from distarch.goals import Goal
from sim.config import parse_world_config
from sim.loop import run_in_process
from sim.world import World

WORLD = """
arena: {width: 6.0, height: 6.0}
pucks:
  - {name: p1, x: 3.0, y: 3.0}
  - {name: p2, x: 5.0, y: 1.0, color: orange}
targets:
  - {name: home, color: blue, x: 1.0, y: 5.0}
robot: {x: 1.0, y: 1.0, yaw_deg: 30}
"""


def test_a_grasp_and_a_go_to_share_the_motor_without_oscillating() -> None:
    goals = [
        Goal("hold_p2", Grasp(puck="p2"), condition=Holding("p2")),
        visit_target_goal("home", 1.0, 5.0),
    ]
    run = run_in_process(World(parse_world_config(WORLD)), goals, max_cycles=600)
    assert run.first_met(["hold_p2"]) and run.first_met(["visit_home"])
    owners = [r.owner("motor") for r in run.results]
    switches = sum(1 for a, b in itertools.pairwise(owners) if a and b and a != b)
    assert switches <= 3, switches


def test_a_grasp_that_drives_reports_the_go_tos_distance_type() -> None:
    from distarch.behavior import Snapshot

    world = World(parse_world_config(WORLD))
    snap = Snapshot(0, 0.0, world.snapshot())
    assert set(Grasp(puck="p2").distances(snap)) == {"distance_m", "yaw_rad"}
    assert set(Grasp(puck="p2", approach=False).distances(snap)) == {"grip_m"}
