"""Two device hosts: the clock drives one actuator, another host drives the other.

The other device host sends its readings (``sense``) to the behavior hosts and its
``done`` to the clock; with ``act: with_requests`` it takes the offered commands from
the requests and, when its mutex is auctioned on another host, that host's awards.
Both act modes must award and apply exactly what the in-process reference does.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from distarch.runtime.deployment import load_deployment
from distarch.runtime.reference import run_reference
from distarch.testing import start_deployment

CYCLES = 60


def _seek(j: int, mutex: str, target: float) -> dict:  # type: ignore[type-arg]
    return {
        "name": f"g{j}",
        "condition": {
            "type": "tests.runtime.behaviors_for_tests:StubReached",
            "params": {"mutex": mutex, "target": target},
        },
        "latch": True,
        "behavior": {
            "type": "bench.stubs:StubSeek",
            "params": {"mutex": mutex, "target": target, "speed": 0.5},
        },
        "behavior_name": f"seek{j}",
    }


def _clumsy(j: int, mutex: str, target: float) -> dict:  # type: ignore[type-arg]
    goal = _seek(j, mutex, target)
    goal["behavior"]["type"] = "tests.runtime.behaviors_for_tests:ClumsySeek"
    return goal


def deployment(tmp_path: Path, act: str, eyes_auction: bool, clock_apart: bool = False) -> Path:
    """``dev`` (clock) drives m0; ``eyes`` drives m1, and runs its auction or not.

    ``clock_apart``: the clock is a host of its own, with no devices: it hears of the
    commands applied from the device hosts' done, and of the faults in act from the
    behavior hosts' own commands, never second hand.
    """
    spec = {
        "name": "two-device-hosts",
        "plugins": ["bench.stubs", "tests.runtime.behaviors_for_tests"],
        "cycle": {"step": 0.5, "max_cycles": CYCLES, "until": "never", "act": act},
        "hosts": [
            {
                "name": "dev",
                "devices": {"type": "bench.stubs:StubDevices", "params": {"mutexes": ["m0"]}},
                "mutexes": ["m0"] if eyes_auction else ["m0", "m1"],
                "guards": ["m0"],
            },
            {
                "name": "eyes",
                "devices": {"type": "bench.stubs:StubDevices", "params": {"mutexes": ["m1"]}},
                **({"mutexes": ["m1"]} if eyes_auction else {}),
                "guards": ["m1"],
            },
            {
                "name": "b0",
                "goals": [_seek(0, "m0", 1.0), _seek(1, "m1", -1.0), _seek(2, "m0", -2.0)],
            },
            {"name": "b1", "goals": [_seek(3, "m1", 2.0), _seek(4, "m0", 3.0)]},
            # b2 drives m1 only, which eyes guards; its act fails now and then.
            {"name": "b2", "goals": [_clumsy(5, "m1", 0.5)]},
        ],
    }
    if clock_apart:
        spec["hosts"].insert(0, {"name": "pace", "clock": True})  # type: ignore[attr-defined]
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return path


@pytest.mark.asyncio
@pytest.mark.parametrize("act", ["after_award", "with_requests"])
@pytest.mark.parametrize(
    ("eyes_auction", "clock_apart"),
    [(True, False), (False, False), (True, True)],
    ids=["own-auction", "auction-on-clock", "clock-apart"],
)
async def test_a_second_device_host_matches_the_engine(
    tmp_path: Path, act: str, eyes_auction: bool, clock_apart: bool
) -> None:
    path = deployment(tmp_path, act, eyes_auction, clock_apart)
    plan = load_deployment(path)
    assert plan.layout().guards == {"m0": "dev", "m1": "eyes"}
    ref = run_reference(plan)
    async with start_deployment(path, transport="memory") as dep:
        await dep.step(CYCLES)
        got = dep.reports
    assert len(got) == len(ref) == CYCLES
    for g, r in zip(got, ref, strict=True):
        assert g.auctions == dict(r.auctions), f"cycle {r.cycle}"
        # m1's command is applied on eyes: the clock learns whose from its done.
        applied = {m: c.behavior for m, c in g.applied.items()} | g.applied_elsewhere
        assert applied == {m: c.behavior for m, c in r.applied.items()}, f"cycle {r.cycle}"
        # Every fault of the cycle is in its report, act's too (in the paper's order
        # those come with the commands, which the clock takes too).
        assert sorted(g.faults) == sorted(r.faults), f"cycle {r.cycle}"
    assert any(f.hook == "act" for r in ref for f in r.faults)
    # Goals were met one after another: both mutexes changed owner over the run.
    assert len({r.winner("m0") for r in ref} - {None}) > 1
    assert len({r.winner("m1") for r in ref} - {None}) > 1
