"""The scene's messages are Foxglove's schemas: every field the models name, nothing
else, and each message builds again with the Foxglove SDK's own types."""

from __future__ import annotations

import inspect
import json
import math
from pathlib import Path
from typing import Any, get_args, get_origin

import pytest
from pydantic import BaseModel

from distarch.devices import LaserScan, Odometry, PanTilt
from distarch.record.channels import CHANNELS, RecordChannels, channel_schemas
from distarch.record.scene import SceneBuilder, load_world, world_update
from distarch.record.scene_schema import SCENE_TOPICS, Time, schema_name
from distarch.record.schema import TOPICS, MetaRecord

fm = pytest.importorskip("foxglove.messages")

ROOT = Path(__file__).resolve().parents[2]
WORLD = ROOT / "deploy" / "worlds" / "two-targets.yaml"
_ENUMS = {
    "LinePrimitive": ("LineStrip", "LineLoop", "LineList"),  # 0, 1, 2
    "SceneEntityDeletion": ("MatchingId", "All"),
}


def to_sdk(model: type[BaseModel], data: Any) -> Any:
    """``data`` (JSON) as the SDK's object of ``model``'s schema, field by field: an
    unknown or misspelt field is a TypeError of the SDK's constructor."""
    name = schema_name(model).removeprefix("foxglove.")
    sdk = getattr(fm, name)
    assert set(data) == set(model.model_fields), (name, set(data) ^ set(model.model_fields))
    kwargs: dict[str, Any] = {}
    for field, info in model.model_fields.items():
        value, ann = data[field], info.annotation
        if ann is Time:
            kind = fm.Duration if field == "lifetime" else fm.Timestamp
            kwargs[field] = kind(sec=value["sec"], nsec=value["nsec"])
        elif inspect.isclass(ann) and issubclass(ann, BaseModel):
            kwargs[field] = to_sdk(ann, value)
        elif get_origin(ann) is list:
            (inner,) = get_args(ann)
            if inspect.isclass(inner) and issubclass(inner, BaseModel):
                kwargs[field] = [to_sdk(inner, v) for v in value]
            elif inner is Any:
                assert value == [], (name, field)  # primitives distarch never draws
            else:
                kwargs[field] = value
        elif field == "type" and name in _ENUMS:
            member = getattr(getattr(fm, f"{name}LineType" if name == "LinePrimitive" else
                                     f"{name}Type"), _ENUMS[name][value])  # fmt: skip
            assert member.value == value
            kwargs[field] = member
        else:
            kwargs[field] = value
    return sdk(**kwargs)


def check(topic: str, data: bytes) -> Any:
    """One scene message: it validates, has every field, and the SDK encodes it."""
    model = SCENE_TOPICS[topic]
    parsed = json.loads(data)
    assert model.model_validate(parsed).model_dump(mode="json") == parsed
    sdk = to_sdk(model, parsed)
    assert sdk.encode()  # protobuf, by the SDK
    assert type(sdk).get_schema().name == schema_name(model)
    return parsed


def sim_readings(x: float = 1.0, y: float = 4.0, yaw: float = 0.3) -> dict[str, object]:
    from sim.world import World

    world = World.from_file(WORLD)
    world.teleport(x, y, yaw)
    return world.snapshot()


def test_every_channel_has_a_schema_named_as_foxglove_names_it() -> None:
    schemas = channel_schemas()
    assert list(CHANNELS) == [*TOPICS, *SCENE_TOPICS]
    for topic in SCENE_TOPICS:
        name, data = schemas[topic]
        assert name.startswith("foxglove.") and json.loads(data)["title"] == name
        assert hasattr(fm, name.removeprefix("foxglove."))
    assert schemas["/scene/laser"][0] == "foxglove.LaserScan"
    assert schemas["/scene/pose"][0] == "foxglove.PoseInFrame"
    assert schemas["/scene/robot"][0] == schemas["/scene/world"][0] == "foxglove.SceneUpdate"
    assert schemas["/tf"][0] == "foxglove.FrameTransforms"


def test_the_world_is_a_scene_update_the_sdk_builds() -> None:
    cfg = load_world(WORLD)
    assert cfg is not None
    data = world_update(cfg).model_dump(mode="json")
    check("/scene/world", json.dumps(data).encode())
    ids = [e["id"] for e in data["entities"]]
    assert "floor" in ids and "target/blue" in ids and "target/red" in ids
    walls = [e for e in data["entities"] if e["id"].startswith("obstacle/")]
    assert len(walls) == len(cfg.obstacle_polygons())  # arena walls and W1


def test_a_cycle_of_the_simulator_gives_every_scene_channel() -> None:
    meta = MetaRecord(deployment="d", world=str(WORLD))
    ch = RecordChannels(meta)
    opening = {t for t, _, _ in ch.opening()}
    assert opening == {"/meta", "/scene/world"}
    seen: dict[str, list[Any]] = {}
    for n, (x, yaw) in enumerate([(1.0, 0.0), (1.2, 0.1), (1.4, 0.2)]):
        readings = sim_readings(x, 4.0, yaw)
        msgs = ch.cycle(n, n * 0.1, readings, {}, (), {}, {"motor": "go_to_blue"}, (), (), {})
        assert msgs[-1][0] == "/cycle"  # the marker stays last
        for topic, ns, data in msgs:
            assert ns == round(n * 0.1 * 1e9)
            if topic in SCENE_TOPICS:
                seen.setdefault(topic, []).append(check(topic, data))
    assert len(seen["/tf"]) == len(seen["/scene/pose"]) == len(seen["/scene/laser"]) == 3
    assert len(seen["/scene/path"]) == 2  # a segment from the second cycle on
    assert len(seen["/scene/robot"]) == 1  # drawn again only when the owner changes
    tf = seen["/tf"][-1]["transforms"]
    assert [(f["parent_frame_id"], f["child_frame_id"]) for f in tf] == [
        ("world", "base_link"),
        ("base_link", "camera"),
    ]
    assert tf[0]["translation"]["x"] == 1.4
    assert math.isclose(2 * math.atan2(tf[0]["rotation"]["z"], tf[0]["rotation"]["w"]), 0.2)
    scan = seen["/scene/laser"][-1]
    laser = sim_readings(1.4, 4.0, 0.2)["laser"]
    assert isinstance(laser, LaserScan)
    assert scan["ranges"] == [round(r, 3) for r in laser.ranges]
    assert scan["start_angle"] == laser.angle_min and scan["frame_id"] == "base_link"
    robot = seen["/scene/robot"][0]["entities"]
    assert [e["id"] for e in robot] == ["robot", "camera"]
    assert robot[0]["texts"][0]["text"] == "go_to_blue"  # the motor's owner, by name


def test_the_robot_is_drawn_again_when_the_owner_changes() -> None:
    b = SceneBuilder()
    readings = {"position2d": Odometry(0.0, 0.0, 0.0, 0.0, 0.0)}
    topics = []
    for n, owner in enumerate(["a", "a", "b", "b", None]):
        topics.append([t for t, _ in b.cycle(n * 0.1, n, (n * 0.1, 0.0, 0.0), readings,
                                                 {"motor": owner})])  # fmt: skip
    robot = [n for n, ts in enumerate(topics) if "/scene/robot" in ts]
    assert robot == [0, 2, 4]
    assert b.colour("a") != b.colour("b")


@pytest.mark.parametrize(
    "readings",
    [
        {},  # no pose at all: no scene
        {"position": type("P", (), {"x": 2.0})()},  # the corridor's 1-D position
        {"position2d": Odometry(1.0, 2.0, 0.5, 0.0, 0.0)},  # odometry only (a ROS 2 robot)
        {
            "position2d": Odometry(1.0, 2.0, 0.5, 0.0, 0.0),
            "laser": LaserScan(-1.0, 0.5, 8.0, (1.0, math.nan, 2.0)),  # a bad scan: left out
            "camera": PanTilt(0.2, 0.0),
        },
    ],
)
def test_a_robot_without_a_world_gets_what_its_readings_give(readings: dict[str, object]) -> None:
    ch = RecordChannels(MetaRecord(deployment="d"))  # no world file
    assert [t for t, _, _ in ch.opening()] == ["/meta"]
    for n in range(2):
        msgs = ch.cycle(n, n * 0.1, readings, {}, (), {}, {}, (), (), {})
        scene = {t for t, _, _ in msgs if t in SCENE_TOPICS}
        for topic, _, data in msgs:
            if topic in SCENE_TOPICS:
                check(topic, data)
        if not readings:
            assert scene == set()
        else:
            assert {"/tf", "/scene/pose"} <= scene
            assert "/scene/laser" not in scene


def test_a_world_file_that_does_not_load_gives_no_world(tmp_path: Path) -> None:
    bad = tmp_path / "w.yaml"
    bad.write_text("arena: {width: -1}\n")
    assert load_world(bad) is None and load_world(tmp_path / "none.yaml") is None
    assert [
        t for t, _, _ in RecordChannels(MetaRecord(deployment="d", world=str(bad))).opening()
    ] == ["/meta"]
