"""The shipped Foxglove layout is what distarch writes for the paper's experiments, and
every topic and message path in it names a channel and a field the record has."""

from __future__ import annotations

import json
import re
from pathlib import Path

from distarch.record.channels import CHANNELS
from distarch.record.schema import TOPICS, AuctionRecord, CycleMarker
from distarch.runtime.deployment import load_deployment
from distarch.runtime.messages import BidMsg
from distarch.view.layout import LAYOUT_FILE, behaviors_by_mutex, layout_of

ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS = ("visit-two-targets", "time-critical", "goal-discovery")


def test_the_shipped_layout_is_the_experiments_layout() -> None:
    plans = [load_deployment(ROOT / "deploy" / f"{n}.yaml") for n in EXPERIMENTS]
    assert json.loads(LAYOUT_FILE.read_text()) == layout_of(plans)
    by = behaviors_by_mutex(plans)
    assert {"go_to_blue", "go_to_red", "smart_wander_blue", "smart_wander_red"} <= set(by["motor"])
    assert set(by) == {"motor", "camera", "gripper"}


def test_every_path_of_the_layout_names_a_channel_and_a_field() -> None:
    layout = json.loads(LAYOUT_FILE.read_text())
    panels = layout["configById"]
    assert set(panels) == {"3D!scene", "Plot!activation", "StateTransitions!owners",
                           "RawMessages!cycle"}  # fmt: skip

    # The layout tree names exactly the panels configured.
    def leaves(node: object) -> list[str]:
        if isinstance(node, str):
            return [node]
        assert isinstance(node, dict)
        return leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)
    assert set(panels["3D!scene"]["topics"]) <= set(CHANNELS)
    assert panels["3D!scene"]["followTf"] == "world"
    assert panels["RawMessages!cycle"]["topicPath"] in TOPICS
    plot = [p["value"] for p in panels["Plot!activation"]["paths"]]
    assert plot
    for path in plot:
        m = re.fullmatch(r'/auction\{mutex=="motor"\}\.requests\[:\]\{behavior=="(\w+)"\}'
                         r"\.(\w+)", path)  # fmt: skip
        assert m, path
        assert m.group(2) in BidMsg.model_fields and "requests" in AuctionRecord.model_fields
    for p in panels["StateTransitions!owners"]["paths"]:
        topic, field, mutex = p["value"].split(".")
        assert topic == "/cycle" and field in CycleMarker.model_fields
        assert mutex in ("motor", "camera", "gripper")


def test_a_deployment_gets_a_layout_of_its_own(tmp_path: Path) -> None:
    from distarch.cli import main

    out = tmp_path / "corridor.json"
    assert main(["view", str(ROOT / "deploy" / "corridor.yaml"), "--layout", str(out)]) == 0
    layout = json.loads(out.read_text())
    labels = [p["label"] for p in layout["configById"]["Plot!activation"]["paths"]]
    assert set(labels) == {"go_to_red", "go_to_blue"}
