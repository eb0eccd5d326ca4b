"""World files: every bad file names the field and the line of the problem."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim.config import WorldConfigError, load_world_config, parse_world_config
from sim.world import World

# Line numbers below refer to this text (line 1 is "name: test").
GOOD = """\
name: test
arena: {width: 6.0, height: 4.0}
walls:
  - {from: [3.0, 0.0], to: [3.0, 2.0]}
  - from: [1.0, 3.0]
    to: [2.0, 3.0]
    thickness: 0.2
boxes:
  - {center: [5.0, 3.0], size: [0.5, 0.5]}
targets:
  - {name: red, color: red, x: 5.0, y: 1.0}
objects:
  - {name: green, color: green, x: 4.0, y: 3.0, radius: 0.2}
pucks:
  - {name: p1, x: 2.0, y: 1.0}
robot: {x: 1.0, y: 1.0, yaw_deg: 0}
"""


def _lines(text: str) -> list[str]:
    return text.splitlines(keepends=True)


def _error(text: str) -> str:
    with pytest.raises(WorldConfigError) as info:
        parse_world_config(text, source="world.yaml")
    return str(info.value)


def _replace(line_no: int, new: str) -> str:
    lines = _lines(GOOD)
    lines[line_no - 1] = new + "\n"
    return "".join(lines)


def test_good_file_loads_with_defaults(tmp_path: Path) -> None:
    path = tmp_path / "w.yaml"
    path.write_text(GOOD)
    cfg = load_world_config(path)
    assert cfg.walls[1].thickness == 0.2
    assert cfg.targets[0].radius == 0.5
    assert cfg.sensors.laser.rays == 181
    assert cfg.sensors.camera.fov_deg == 60.0
    assert World.from_file(path).pose == (1.0, 1.0, 0.0)


def test_unknown_key_names_key_and_line() -> None:
    text = _replace(7, "    thikness: 0.2")
    assert _error(text) == ("world.yaml:7: walls[1].thikness: unknown key "
                            "(known: from, to, thickness)")


def test_unknown_top_level_key() -> None:
    text = GOOD + "gravity: 9.81\n"
    assert _error(text).startswith("world.yaml:17: gravity: unknown key (known: name, seed, ")


def test_wrong_type_names_field_and_line() -> None:
    text = _replace(11, "  - {name: red, color: red, x: five, y: 1.0}")
    message = _error(text)
    assert message.startswith("world.yaml:11: targets[0].x: ")
    assert "number" in message


def test_missing_key_points_at_its_parent() -> None:
    text = _replace(16, "robot: {y: 1.0}")
    assert _error(text) == "world.yaml:16: robot.x: missing key"


def test_wall_of_zero_length() -> None:
    text = _replace(4, "  - {from: [3.0, 1.0], to: [3.0, 1.0]}")
    assert _error(text) == "world.yaml:4: walls[0]: wall of zero length (from == to == [3.0, 1.0])"


def test_target_inside_a_wall() -> None:
    text = _replace(11, "  - {name: red, color: red, x: 3.02, y: 1.0}")
    assert _error(text) == "world.yaml:11: targets[0]: target 'red' is inside walls[0]"


def test_target_inside_a_box() -> None:
    text = _replace(11, "  - {name: red, color: red, x: 5.1, y: 3.1}")
    assert _error(text) == "world.yaml:11: targets[0]: target 'red' is inside boxes[0]"


def test_robot_starting_inside_a_wall() -> None:
    # 0.15 m from the wall's face: closer than the robot's radius of 0.225 m.
    text = _replace(16, "robot: {x: 2.8, y: 1.0}")
    assert _error(text) == ("world.yaml:16: robot: the robot (radius 0.225) starts inside "
                            "walls[0]")


def test_objects_outside_the_arena() -> None:
    text = _replace(13, "  - {name: green, color: green, x: 7.0, y: 3.0}")
    assert _error(text) == ("world.yaml:13: objects[0]: object 'green' is (partly) outside "
                            "the arena")
    text = _replace(11, "  - {name: red, color: red, x: 5.0, y: -1.0}")
    assert _error(text) == ("world.yaml:11: targets[0]: target 'red' at [5.0, -1.0] is outside "
                            "the arena")
    text = _replace(15, "  - {name: p1, x: 2.0, y: 4.5}")
    assert _error(text) == "world.yaml:15: pucks[0]: puck 'p1' is (partly) outside the arena"
    text = _replace(6, "    to: [2.0, 9.0]")
    assert _error(text) == ("world.yaml:6: walls[1].to: wall end [2.0, 9.0] is outside the "
                            "arena [0, 6] x [0, 4]")


def test_every_problem_is_reported_each_on_its_line() -> None:
    text = _replace(4, "  - {from: [3.0, 1.0], to: [3.0, 1.0]}")
    text = "".join(line if i != 15 else "robot: {x: 9.0, y: 1.0}\n"
                   for i, line in enumerate(_lines(text)))
    assert _error(text).splitlines() == [
        "world.yaml:4: walls[0]: wall of zero length (from == to == [3.0, 1.0])",
        "world.yaml:16: robot: the robot (radius 0.225) starts (partly) outside the arena",
    ]


def test_duplicate_names_and_keys() -> None:
    text = _replace(15, "  - {name: red, x: 2.0, y: 1.0}")
    assert _error(text) == "world.yaml:15: pucks[0].name: name 'red' is already used by targets[0]"
    text = GOOD + "robot: {x: 1.0, y: 1.0}\n"
    assert _error(text) == "world.yaml:17: robot: duplicate key (first on line 16)"


def test_not_yaml_and_not_a_mapping() -> None:
    assert _error(GOOD + "walls: [\n").startswith("world.yaml:")
    assert _error("") == "world.yaml:1: (top level): empty world file"
    assert _error("- 1\n- 2\n") == "world.yaml:1: (top level): a world file is a mapping of keys"


def test_world_checks_a_config_built_in_python() -> None:
    cfg = parse_world_config(GOOD)
    bad = cfg.model_copy(update={"robot": cfg.robot.model_copy(update={"x": 3.0})})
    with pytest.raises(WorldConfigError, match=r"robot: the robot .* starts inside walls\[0\]"):
        World(bad)
