"""``distarch check`` refuses what would run wrong, not only what would not run: names
given twice, mutexes no device drives or two drive, two simulators, a mutex a built
behavior needs, numbers that are not finite. Each is one line, exit 2, naming the
place in the file (found by a reviewer's own deployments, where each ran silently
wrong or failed later with a traceback)."""

from __future__ import annotations

import copy
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from distarch.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy"

Edit = Callable[[dict[str, Any]], None]


def _corridor() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((DEPLOY / "corridor.yaml").read_text())
    return data


def _discovery() -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((DEPLOY / "goal-discovery.yaml").read_text())
    data["world"] = str(DEPLOY / data["world"])
    return data


def _host(d: dict[str, Any], name: str) -> dict[str, Any]:
    host: dict[str, Any] = next(h for h in d["hosts"] if h["name"] == name)
    return host


def _second_nav_goal_named(goal: str, behavior: str | None = None) -> Edit:
    def edit(d: dict[str, Any]) -> None:
        g = copy.deepcopy(_host(d, "nav")["goals"][0])
        g["name"] = goal
        if behavior is not None:
            g["behavior_name"] = behavior
        _host(d, "nav2")["goals"].append(g)

    return edit


def _set(path: str, value: Any) -> Edit:
    def edit(d: dict[str, Any]) -> None:
        node: Any = d
        *keys, last = path.split("/")
        for k in keys:
            node = node[int(k)] if isinstance(node, list) else node[k]
        node[last] = value

    return edit


def _two_simulators(d: dict[str, Any]) -> None:
    d["hosts"].append({"name": "sim2", "simulator": True, "mutexes": ["gripper"]})


def _same_rule_twice(d: dict[str, Any]) -> None:
    rule = copy.deepcopy(_host(d, "vision")["discovery"][0])
    rule["name"] = "green_again"
    _host(d, "nav")["discovery"] = [rule]


def _grasp_without_a_gripper(d: dict[str, Any]) -> None:
    sim = _host(d, "sim")
    sim["mutexes"] = [m for m in sim["mutexes"] if m != "gripper"]
    _host(d, "nav")["goals"].append(
        {
            "name": "hold_p1",
            "condition": {"type": "holding", "params": {"puck": "p1"}},
            "behavior": {"type": "grasp", "params": {"puck": "p1"}},
        }
    )


def _camera_auctioned_on_a_host_that_only_connects(d: dict[str, Any]) -> None:
    # The robot listens; everyone else only connects to it. The behavior hosts need not
    # hear each other, but the camera's mutex host and the behavior hosts must.
    robot = _host(d, "robot")
    robot["mutexes"], robot["guards"] = ["motor"], ["motor", "camera"]
    robot["zenoh"] = {"listen": ["tcp/127.0.0.1:17450"]}
    d["hosts"].insert(1, {"name": "camhost", "mutexes": ["camera"]})
    for h in d["hosts"][1:]:
        h["zenoh"] = {"connect": ["tcp/127.0.0.1:17450"]}


CASES: dict[str, tuple[Callable[[], dict[str, Any]], Edit, str]] = {
    "a user goal's name on two hosts": (
        _corridor,
        _second_nav_goal_named("visit_red"),
        "hosts[2].goals[1]: goal name 'visit_red' is used twice: here and in hosts[1].goals[0]",
    ),
    "a behavior's name on two hosts": (
        _corridor,
        _second_nav_goal_named("visit_red_again", "go_to_red"),
        "behavior name 'go_to_red' is used twice",
    ),
    "the same discovery rule on two hosts": (
        _discovery,
        _same_rule_twice,
        "hosts[2].discovery[0]: discovery rule 'green_seen' is the same rule as"
        " hosts[1].discovery[0]",
    ),
    "a mutex on a host without devices": (
        _corridor,
        _set("hosts/1/mutexes", ["gripper"]),
        "hosts[1].mutexes[0]: mutex 'gripper' is driven by no host's devices",
    ),
    "guards on a host without devices": (
        _corridor,
        _set("hosts/1/guards", ["motor"]),
        "hosts[1].guards: host 'nav' guards motor but has no devices to drive them",
    ),
    "two device hosts driving one mutex": (
        _corridor,
        lambda d: d["hosts"].append(
            {"name": "robot2", "devices": {"type": "corridor"}, "guards": ["motor"]}
        ),
        "mutex 'motor' is driven by hosts 'robot' and 'robot2'",
    ),
    "two simulators": (
        _discovery,
        _two_simulators,
        "only one host runs the world (also hosts[0])",
    ),
    "the simulator guarding a mutex it has no actuator for": (
        _discovery,
        lambda d: _host(d, "sim")["mutexes"].append("laser_arm"),
        "drive no actuator behind mutex 'laser_arm' (they drive: motor, camera, gripper)",
    ),
    "a behavior that needs a mutex no host runs (set in its constructor)": (
        _discovery,
        _grasp_without_a_gripper,
        "needs mutex 'gripper', which no host runs",
    ),
    "two hosts listening on one address": (
        _corridor,
        lambda d: [
            h.__setitem__("zenoh", {"listen": ["tcp/127.0.0.1:17447"]}) for h in d["hosts"][:2]
        ],
        "hosts[1].zenoh.listen[0]: host 'nav' listens on tcp/127.0.0.1:17447, as host 'robot'",
    ),
    "two peers that must hear each other, neither listening": (
        _corridor,
        _camera_auctioned_on_a_host_that_only_connects,
        "hosts 'camhost' and 'nav' must hear each other, but neither listens",
    ),
    "a discovery rule's behavior params the behavior does not take": (
        _discovery,
        _set("hosts/2/discovery/0/params/behavior", {"spede": 2}),
        "discovery 'green_seen': behavior params:",
    ),
    "a NaN in a goal's params": (
        _corridor,
        _set("hosts/1/goals/0/behavior/params/target", float("nan")),
        "must be a number, not NaN",
    ),
    "an infinite target read from a string": (
        _discovery,
        _set("hosts/1/goals/0/factory/params/x", "1e400"),
        "x and y must be finite",
    ),
}


@pytest.mark.parametrize("name", list(CASES))
def test_check_refuses_a_deployment_that_would_run_wrong(
    name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base, edit, says = CASES[name]
    data = base()
    edit(data)
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    capsys.readouterr()
    code = cli_main(["check", str(path)])
    out, err = capsys.readouterr()
    assert code == 2, (out[-1000:], err[-2000:])
    assert "Traceback" not in err
    assert says in err, err


@pytest.mark.parametrize("base", [_corridor, _discovery], ids=["corridor", "goal-discovery"])
def test_the_shipped_deployments_pass_these_checks(
    base: Callable[[], dict[str, Any]], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(base(), sort_keys=False))
    assert cli_main(["check", str(path)]) == 0, capsys.readouterr().err


def test_two_hosts_may_each_listen_on_a_wildcard_address(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # On two machines, each may listen on 0.0.0.0:7447.
    data = _corridor()
    for h in data["hosts"][:2]:
        h["zenoh"] = {"listen": ["tcp/0.0.0.0:7447"]}
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli_main(["check", str(path)]) == 0, capsys.readouterr().err


def test_check_says_a_host_with_nothing_to_do_does_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _corridor()
    data["hosts"].append({"name": "spare", "goals": []})
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    capsys.readouterr()
    assert cli_main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "host spare: nothing (no goals, no mutexes)" in out
    assert "host nav: behaviors" in out


def test_behavior_hosts_that_only_connect_to_the_robot_are_fine(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # The robot (every mutex) listens; the behavior hosts only connect: each pair that
    # must talk has a direct link, and behavior hosts need not hear each other.
    data = _corridor()
    data["hosts"][0]["zenoh"] = {"listen": ["tcp/127.0.0.1:17450"]}
    for h in data["hosts"][1:]:
        h["zenoh"] = {"connect": ["tcp/127.0.0.1:17450"]}
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli_main(["check", str(path)]) == 0, capsys.readouterr().err


def test_an_infinity_a_type_takes_is_still_allowed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # camera_tracking's max_range defaults to infinity: writing it out must pass.
    data = _discovery()
    _host(data, "vision")["goals"][0]["factory"]["params"]["max_range"] = float("inf")
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli_main(["check", str(path)]) == 0, capsys.readouterr().err


def test_peers_that_connect_to_a_router_are_not_judged(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Every host connects to a Zenoh router outside the file (docs/deployments.md): the
    # router forwards between them.
    data = _corridor()
    for h in data["hosts"]:
        h["zenoh"] = {"connect": ["tcp/192.168.1.2:7447"]}
    path = tmp_path / "dep.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    assert cli_main(["check", str(path)]) == 0, capsys.readouterr().err
