"""The security config pieces (pure), the deployment's security checks, and each
host's secured session settings."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from distarch.errors import ConfigError
from distarch.runtime import keys
from distarch.runtime import security as S
from distarch.runtime.deployment import DeploymentError, load_deployment, parse_deployment
from distarch.runtime.layout import Layout
from distarch.runtime.sessions import zenoh_settings
from distarch.runtime.zenoh_transport import ZenohSettings, build_config

ROOT = Path(__file__).resolve().parents[2]

LAYOUT = Layout(
    deployment="d",
    hosts=("robot", "arm", "nav", "nav2"),
    behavior_hosts=("nav", "nav2"),
    mutex_hosts={"robot": ("motor",), "arm": ("camera",)},
    device_hosts={"robot": ("motor", "camera")},
    clock="robot",
)
MODES: dict[str, S.Mode] = {"robot": "peer", "arm": "peer", "nav": "client", "nav2": "client"}
CREDS = S.Credentials("/c/ca.pem", "/c/h.pem", "/c/h.key")


def _rule(acl: dict[str, Any], rid: str) -> dict[str, Any]:
    (r,) = [r for r in acl["rules"] if r["id"] == rid]
    return r


def _may_put(acl: dict[str, Any], subject: str, key: str) -> bool:
    """Whether the policy lets ``subject`` put ``key`` in (exact keys, as generated)."""
    (pol,) = [p for p in acl["policies"] if p["subjects"] == [f"member:{subject}"]]
    for rid in pol["rules"]:
        r = _rule(acl, rid)
        if "put" in r["messages"] and "ingress" in r["flows"] and key in r["key_exprs"]:
            return True
    return False


def test_kinds_follow_the_roles() -> None:
    # The clock sends no sense, done or auctions (its own readings travel in the tick,
    # its own auctions go straight into its record), so it may not put them either;
    # it alone puts the cycle's record for viewers (observe).
    assert {k.value for k in S.allowed_kinds(LAYOUT, "robot")} == {
        "hello", "resend", "tick", "stop", "reply", "scoring", "awards", "observe",
    }  # fmt: skip
    assert {k.value for k in S.allowed_kinds(LAYOUT, "arm")} == {
        "hello", "resend", "scoring", "awards", "auctions",
    }  # fmt: skip
    assert {k.value for k in S.allowed_kinds(LAYOUT, "nav")} == {
        "hello", "resend", "requests", "scores", "commands",
    }  # fmt: skip
    assert S.published_keys(LAYOUT, "nav")[0] == "distarch/d/hello/nav"


def test_policy_names_every_member_by_certificate_and_denies_the_rest() -> None:
    acl = S.access_control(LAYOUT, MODES)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert [s["cert_common_names"] for s in acl["subjects"]] == [[h] for h in LAYOUT.hosts]
    assert all("usernames" not in s for s in acl["subjects"])
    ids = [r["id"] for r in acl["rules"]]
    assert len(ids) == len(set(ids))
    # Only the mutex host publishes its awards, scoring (and, but the clock, auctions).
    for kind in ("awards", "auctions", "scoring"):
        for owner in ("robot", "arm"):
            k = keys.key("d", kind, owner)
            allowed = [] if (kind, owner) == ("auctions", "robot") else [owner]
            assert [h for h in ("robot", "arm", "nav", "nav2") if _may_put(acl, h, k)] == allowed
    # Only the clock ticks and stops; behavior hosts publish their own requests.
    for kind in ("tick", "stop"):
        k = keys.key("d", kind, "robot")
        assert [h for h in LAYOUT.hosts if _may_put(acl, h, k)] == ["robot"]
        assert not any(_may_put(acl, h, keys.key("d", kind, h)) for h in LAYOUT.hosts[1:])
    # A peer relays for the clients attached to it: their keys from it are allowed ...
    assert _may_put(acl, "nav", "distarch/d/requests/nav")
    assert _may_put(acl, "robot", "distarch/d/requests/nav")
    assert _may_put(acl, "arm", "distarch/d/commands/nav2")
    # ... but a client relays nothing, and nobody puts another listener's keys.
    assert not _may_put(acl, "nav", "distarch/d/requests/nav2")
    assert not _may_put(acl, "arm", "distarch/d/hello/robot")
    assert not _may_put(acl, "nav", "distarch/d/requests/*")
    # Liveliness tokens: one's own (and a relay's clients').
    assert _rule(acl, "token:nav")["key_exprs"] == ["distarch/d/host/nav"]
    assert set(_rule(acl, "token:robot")["key_exprs"]) == {
        "distarch/d/host/robot", "distarch/d/host/nav", "distarch/d/host/nav2",
    }  # fmt: skip
    # Members may subscribe anywhere in the deployment, and are sent its traffic.
    assert _rule(acl, "listen")["key_exprs"] == ["distarch/d/**"]
    assert _rule(acl, "deliver")["flows"] == ["egress"]


def test_router_relays_everyone_and_usernames_and_operators() -> None:
    modes: dict[str, S.Mode] = {**MODES, "arm": "router"}
    acl = S.access_control(LAYOUT, modes, operators=["ops"], usernames=True)
    assert _may_put(acl, "arm", "distarch/d/tick/robot")
    assert not _may_put(acl, "robot", "distarch/d/awards/arm")
    assert _may_put(acl, "ops", "distarch/d/control/ops")
    assert _may_put(acl, "robot", "distarch/d/control/ops")  # relayed for the operator
    assert not _may_put(acl, "ops", "distarch/d/control/robot")
    named = {s["cert_common_names"][0]: s.get("usernames") for s in acl["subjects"]}
    assert named == {"robot": None, "arm": None, "nav": ["nav"], "nav2": ["nav2"], "ops": ["ops"]}
    with pytest.raises(ValueError, match="name of a host"):
        S.access_control(LAYOUT, MODES, operators=["nav"])


def test_session_pieces() -> None:
    assert S.tls_endpoint("tcp/127.0.0.1:7447") == "tls/127.0.0.1:7447"
    assert S.tls_endpoint("tls/robot.lan:7447") == "tls/robot.lan:7447"
    with pytest.raises(ValueError, match="tls/"):
        S.tls_endpoint("udp/127.0.0.1:7447")
    tls = S.tls_config(CREDS)
    assert tls["enable_mtls"] is True and tls["connect_certificate"] == "/c/h.pem"
    assert S.usrpwd_config("nav", CREDS) is None
    peer = S.security_extra(LAYOUT, "robot", CREDS, MODES)
    assert peer["transport/link/protocols"] == ["tls"]
    assert "access_control" in peer and "transport/auth/usrpwd" not in peer
    client = S.security_extra(
        LAYOUT, "nav", S.Credentials("/c/ca.pem", "/c/h.pem", "/c/h.key", password="pw"), MODES
    )
    assert "access_control" not in client
    assert client["transport/auth/usrpwd"] == {"user": "nav", "password": "pw"}
    assert S.security_extra(LAYOUT, "robot", CREDS, MODES, acl=False).keys() == {
        "transport/link/protocols",
        "transport/link/tls",
    }


def _within(want: Any, got: Any) -> bool:
    """``want`` is in ``got``: Zenoh reads back every field, unset ones as null."""
    if isinstance(want, dict):
        return isinstance(got, dict) and all(_within(v, got.get(k)) for k, v in want.items())
    if isinstance(want, list):
        return isinstance(got, list) and len(want) == len(got) and all(map(_within, want, got))
    return bool(want == got)


def test_zenoh_accepts_every_piece() -> None:
    """Each generated value is a valid Zenoh 1.x config entry (unknown keys are refused)."""
    creds = S.Credentials("/c/ca.pem", "/c/h.pem", "/c/h.key", password="pw", dictionary_file="/u")
    for host in LAYOUT.hosts:
        extra = S.security_extra(LAYOUT, host, creds, MODES, operators=["ops"])
        conf = build_config(ZenohSettings(mode=MODES[host], extra=extra))
        for path, value in extra.items():
            assert _within(value, json.loads(conf.get_json(path))), path
    bad = ZenohSettings(extra={"transport/link/tls/enable_mtl": True})
    with pytest.raises(Exception):  # noqa: B017 - zenoh raises its own ZError
        build_config(bad)


SECURED = """
name: d
zenoh:
  security: {root_ca: certs/ca.pem}
hosts:
  - name: robot
    devices: {type: corridor}
    mutexes: [motor, camera]
    zenoh: ROBOT
  - name: nav
    zenoh: NAV
    goals:
      - name: visit_red
        behavior: {type: corridor_go_to, params: {target: -5.0}}
"""


def _dep(robot: str = "{listen: [tls/127.0.0.1:7447]}", nav: str = "{}") -> str:
    return SECURED.replace("ROBOT", robot).replace("NAV", nav)


def test_deployment_checks() -> None:
    parse_deployment(_dep(nav="{connect: [tls/127.0.0.1:7447]}"))
    with pytest.raises(DeploymentError, match=r":11: hosts\[1\]\.zenoh\.listen: behavior host"):
        parse_deployment(_dep(nav="{listen: [tls/127.0.0.1:7448]}"))
    with pytest.raises(DeploymentError, match=r"hosts\[1\]\.zenoh\.mode: .* client"):
        parse_deployment(_dep(nav="{mode: peer}"))
    with pytest.raises(DeploymentError, match=r"hosts\[0\]\.zenoh\.listen\[0\]: .*use tls/"):
        parse_deployment(_dep(robot="{listen: [tcp/127.0.0.1:7447]}"))
    with pytest.raises(DeploymentError, match="deployment-wide"):
        parse_deployment(
            _dep()
            .replace("  security: {root_ca: certs/ca.pem}\n", "  lease_ms: 500\n")
            .replace("zenoh: {}", "zenoh: {security: {root_ca: x.pem}}")
        )
    with pytest.raises(DeploymentError, match="unknown key"):
        parse_deployment(_dep().replace("root_ca: certs/ca.pem", "root_ca: a, ca: b"))
    only_behaviors = """
name: d
zenoh: {security: {root_ca: ca.pem}}
hosts:
  - name: nav
    mutexes: [motor]
    goals:
      - name: g
        behavior: {type: corridor_go_to, params: {target: 1.0}}
"""
    with pytest.raises(DeploymentError, match="some host without goals must listen"):
        parse_deployment(only_behaviors)


def test_host_settings_under_distarch_run(tmp_path: Path, certs: Path) -> None:
    shutil.copy(ROOT / "deploy" / "secured" / "corridor.yaml", tmp_path / "corridor.yaml")
    plan = load_deployment(tmp_path / "corridor.yaml")
    eps = {h: f"tcp/127.0.0.1:{7000 + i}" for i, h in enumerate(plan.host_names)}
    with pytest.raises(ConfigError, match=r"robot: security root CA certificate .* missing"):
        zenoh_settings(plan, "robot", eps)
    shutil.copytree(certs, tmp_path / "certs")
    robot = zenoh_settings(plan, "robot", eps)
    assert (robot.mode, robot.listen, robot.connect) == ("peer", ("tls/127.0.0.1:7000",), ())
    assert robot.extra["access_control"]["default_permission"] == "deny"
    assert robot.extra["transport/link/tls"]["root_ca_certificate"] == str(
        (tmp_path / "certs" / "ca.pem").resolve()
    )
    nav = zenoh_settings(plan, "nav", eps)
    assert (nav.mode, nav.listen, nav.connect) == ("client", (), ("tls/127.0.0.1:7000",))
    assert "access_control" not in nav.extra
    assert nav.extra["transport/link/tls"]["connect_certificate"].endswith("certs/nav.pem")
    # Security off: the plain full mesh of before.
    plain = load_deployment(ROOT / "deploy" / "corridor.yaml")
    s = zenoh_settings(plain, "nav", eps)
    assert (s.mode, s.listen, s.extra) == ("peer", ("tcp/127.0.0.1:7001",), {})


def test_machines_example_reads_passwords(tmp_path: Path, certs: Path) -> None:
    shutil.copy(ROOT / "deploy" / "secured" / "corridor-machines.yaml", tmp_path / "m.yaml")
    shutil.copytree(certs, tmp_path / "certs")
    plan = load_deployment(tmp_path / "m.yaml")
    robot = zenoh_settings(plan, "robot", None)
    up = robot.extra["transport/auth/usrpwd"]
    assert up["user"] == "robot" and up["dictionary_file"].endswith("certs/users.txt")
    assert up["password"] == (certs / "robot.password").read_text()
    assert robot.listen == ("tls/0.0.0.0:7447",)
    subjects = robot.extra["access_control"]["subjects"]
    assert [s.get("usernames") for s in subjects] == [None, ["nav"], ["nav2"], ["vision"]]
    nav = zenoh_settings(plan, "nav", None)
    assert "dictionary_file" not in nav.extra["transport/auth/usrpwd"]
    assert nav.connect == ("tls/robot.local:7447",)
