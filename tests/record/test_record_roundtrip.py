"""A record reads back exactly what was written: auctions, events, poses, commands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from distarch.goals import GoalEventKind
from distarch.record import TOPICS, RecordError, RunRecorder, read_record
from distarch.record.scene import SCENE_TOPICS
from distarch.record.schema import AuctionRecord
from distarch.runtime.codec import encode_value

from .helpers import CORRIDOR, record_corridor


def test_round_trip_of_an_in_process_run(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    results = record_corridor(path)
    rec = read_record(path)
    assert rec.complete and rec.dropped_bytes == 0
    assert rec.end is not None and rec.end.cycles == len(results) == CORRIDOR.cycles
    assert rec.meta.deployment == "corridor"
    assert rec.mutexes == ("motor", "camera")
    assert [c.cycle for c in rec.cycles] == list(range(CORRIDOR.cycles))
    for got, want in zip(rec.cycles, results, strict=True):
        assert got.t == want.t
        # Rebuilt as the core's AuctionResult, floats bit for bit.
        assert got.auctions == dict(want.auctions)
        assert got.events == want.events
        assert {m: c.behavior for m, c in got.applied.items()} == {
            m: c.behavior for m, c in want.applied.items()
        }
        for m, c in want.applied.items():
            assert got.applied[m].via == c.via
            assert got.applied[m].payload == encode_value(c.payload)
        assert got.marker.winners == {m: a.winner for m, a in want.auctions.items()}
    # The corridor's 1-D position is the pose's x.
    assert rec.cycle(0).pose is not None and rec.cycle(0).pose.x == 0.0
    assert rec.poses[-1].x == pytest.approx(-5.0, abs=0.25)
    assert rec.auction(3, "motor").winner == "go_to_blue"
    assert "winner: go_to_blue" in rec.auction(3, "motor").explain()
    met = [(e.goal, e.cycle) for e in rec.events if e.event is GoalEventKind.MET]
    assert met == [("visit_blue", CORRIDOR.blue), ("visit_red", CORRIDOR.red)]
    with pytest.raises(RecordError, match="no cycle 99"):
        rec.cycle(99)
    with pytest.raises(RecordError, match="no auction of mutex 'gripper'"):
        rec.auction(3, "gripper")


def test_channels_are_json_with_a_json_schema_each(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    record_corridor(path)
    with path.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "distarch"
        summary = reader.get_summary()
        assert summary is not None
        topics = {c.topic: c for c in summary.channels.values()}
        assert set(topics) == set(TOPICS) | set(SCENE_TOPICS)
        for c in topics.values():
            assert c.message_encoding == "json"
            schema = summary.schemas[c.schema_id]
            assert schema.encoding == "jsonschema"
            if c.topic in TOPICS:
                assert json.loads(schema.data)["title"] == TOPICS[c.topic].__name__
                assert schema.name == TOPICS[c.topic].__name__
            else:  # the scene, in Foxglove's own schemas
                assert schema.name == json.loads(schema.data)["title"]
                assert schema.name.startswith("foxglove.")
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        by_topic = {t: counts.get(c.id, 0) for t, c in topics.items()}
        assert by_topic["/meta"] == by_topic["/end"] == 1
        assert by_topic["/cycle"] == by_topic["/pose"] == CORRIDOR.cycles
        assert by_topic["/scene/pose"] == by_topic["/tf"] == CORRIDOR.cycles
        assert 1 <= by_topic["/scene/robot"] < CORRIDOR.cycles  # when the motor's owner changes
        assert by_topic["/scene/world"] == 0  # the corridor has no world file
        assert by_topic["/auction"] == 2 * CORRIDOR.cycles  # motor and camera, every cycle
        meta = [m for m in reader.iter_metadata() if m.name == "distarch"]
        assert meta and meta[0].metadata["deployment"] == "corridor"
    with path.open("rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/auction"]):
            data = json.loads(message.data)
            AuctionRecord.model_validate(data)
            assert set(data) == {"cycle", "t", "mutex", "maxima", "requests", "winner", "reason"}
            for r in data["requests"]:
                assert {
                    "behavior",
                    "distances",
                    "counters",
                    "activation",
                    "ratios",
                    "counter_terms",
                    "run_start",
                    "rank",
                    "custom",
                } <= set(r)


def test_a_distance_of_minus_one_is_kept(tmp_path: Path) -> None:
    from distarch.auction import MutexAuction, Request

    a = MutexAuction("motor").run(
        0,
        [
            Request("b1", "motor", {"distance_m": -1.0, "yaw_rad": 0.5}),
            Request("b2", "motor", {"distance_m": 2.0, "yaw_rad": 1.0}),
        ],
        {"distance_m": 2.0, "yaw_rad": 1.0},
    )
    from distarch.engine import CycleResult

    result = CycleResult(0, 0.0, (), (), {"motor": a}, {}, (), ())
    path = tmp_path / "r.mcap"
    with RunRecorder(path, deployment="x") as rec:
        rec.record_engine_cycle(result, {})
    back = read_record(path).auction(0, "motor")
    assert back == a
    assert back.bid("b1").distances["distance_m"] == -1.0
    assert read_record(path).cycle(0).pose is None


def test_a_closed_recorder_refuses_more(tmp_path: Path) -> None:
    path = tmp_path / "r.mcap"
    rec = RunRecorder(path, deployment="x")
    rec.close("done")
    rec.close()  # idempotent
    from distarch.engine import CycleResult

    with pytest.raises(ValueError, match="closed"):
        rec.record_engine_cycle(CycleResult(0, 0.0, (), (), {}, {}, (), ()), {})
    back = read_record(path)
    assert back.complete and back.cycles == () and back.end is not None
    assert back.end.reason == "done"


def test_a_distributed_cycle_report_with_rejections_faults_and_misses(tmp_path: Path) -> None:
    from distarch.auction import MutexAuction, Request
    from distarch.commands import Command, Rejection, RejectReason
    from distarch.devices import Odometry, VelocityCommand
    from distarch.goals import BehaviorFault, GoalEvent
    from distarch.runtime.host import CycleReport

    a = MutexAuction("motor").run(0, [Request("go", "motor", {"distance_m": 1.0})], {})
    cmd = Command(0, "motor", "wander", "go", VelocityCommand(0.2, 0.1))
    report = CycleReport(  # as the clock host makes it
        cycle=0,
        t=0.0,
        readings={"position2d": Odometry(1.0, 2.0, 0.5, 0.0, 0.0)},
        auctions={"motor": a},
        events=(GoalEvent(0, 0.0, "g", GoalEventKind.ADDED),),
        applied={"motor": cmd},
        applied_elsewhere={"camera": "sweep"},
        rejected=(Rejection(Command(0, "motor", "go", "go", None), RejectReason.DUPLICATE),),
        faults=(BehaviorFault(0, "bad", "distances", "ValueError: nan"),),
        missed={"sense": ("eyes",)},
        tick_wall=1234.5,
        members=("a", "b"),
        joined=("b",),
        gone=("c",),
    )
    path = tmp_path / "r.mcap"
    with RunRecorder(path, deployment="d", meta={"world": None, "hosts": ["a", "b"]}) as rec:
        rec.write(report)
    c = read_record(path).cycle(0)
    assert (c.joined, c.gone) == (("b",), ("c",))
    assert c.auctions == {"motor": a}
    assert c.pose is not None and (c.pose.x, c.pose.y, c.pose.yaw) == (1.0, 2.0, 0.5)
    assert c.applied["motor"].via == "go" and c.applied["motor"].local
    assert c.applied["motor"].payload == encode_value(cmd.payload)
    assert c.applied["camera"].behavior == "sweep" and not c.applied["camera"].local
    assert c.owner("motor") == "wander" and c.winner("motor") == "go"
    assert [(r.behavior, r.reason) for r in c.rejected] == [("go", "duplicate")]
    assert c.faults == (BehaviorFault(0, "bad", "distances", "ValueError: nan"),)
    assert c.missed == {"sense": ("eyes",)}
    assert c.marker.wall == 0.0
    assert c.events == (GoalEvent(0, 0.0, "g", GoalEventKind.ADDED),)
