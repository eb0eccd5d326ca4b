"""The registry (distarch.plugins): entry points, a file's plugins: list, and goal
changes from the network that may name registered types only, importing nothing."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from distarch.errors import ConfigError
from distarch.plugins import GROUPS, KINDS, PluginError, installed
from distarch.runtime.deployment import DeploymentError, parse_deployment, registry
from distarch.testing import start_deployment

ROOT = Path(__file__).resolve().parents[2]
CORRIDOR = ROOT / "deploy" / "corridor.yaml"

HEAD = """\
name: t
hosts:
  - name: robot
    devices: {type: corridor}
    mutexes: [motor, camera]
  - name: nav
    goals:
      - name: visit
"""


def with_goal(goal: str, plugins: str = "") -> str:
    return plugins + HEAD + textwrap.indent(textwrap.dedent(goal), " " * 8)


def write_module(directory: Path, name: str, body: str) -> None:
    (directory / f"{name}.py").write_text(textwrap.dedent(body))


CANARY = """\
from pathlib import Path
from distarch.examples.corridor import GoTo1D
Path(__file__).with_suffix(".imported").touch()

class Dock(GoTo1D):
    pass
"""


# -- the built-ins --------------------------------------------------------------------


def test_distarch_registers_its_own_types_as_entry_points() -> None:
    from distarch import behaviors
    from distarch.examples import corridor
    from distarch.ros2 import behaviors as ros2_behaviors
    from distarch.ros2 import devices as ros2_devices

    reg = installed()
    expected = {
        "behavior": {
            **behaviors.BEHAVIORS,
            "corridor_go_to": corridor.GoTo1D,
            "corridor_sweep": corridor.SweepCamera,
        },
        "condition": {**behaviors.CONDITIONS, "corridor_at": corridor.at},
        "discovery": dict(behaviors.DISCOVERY),
        "goal": {**behaviors.GOALS, "ros2_velocity": ros2_behaviors.velocity_input},
    }
    for kind, table in expected.items():
        # Every table entry is registered under the same name, and nothing else of ours.
        ours = {
            n for n in reg.names(kind)  # type: ignore[arg-type]
            if reg.entries[kind][n].point.value.startswith("distarch.")  # type: ignore[index]
        }
        assert ours == set(table), kind
        for name, obj in table.items():
            assert reg.resolve(kind, name) is obj  # type: ignore[arg-type]
    assert reg.entries["devices"]["sim"].point.value == "sim.plugin:SIMULATOR"
    assert reg.resolve("devices", "corridor") is corridor.Corridor
    assert reg.resolve("devices", "ros2") is ros2_devices.ROS2
    assert set(registry()) == set(KINDS)
    assert registry()["behavior"]["go_to_target"] is behaviors.GoToTarget


def test_entry_points_are_loaded_only_when_named() -> None:
    code = (
        "import sys\n"
        "from distarch.runtime.deployment import load_deployment\n"
        f"load_deployment({str(CORRIDOR)!r})\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in"
        " ('sim', 'pymunk', 'numpy') or m == 'distarch.behaviors'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_an_unknown_type_names_what_is_registered() -> None:
    with pytest.raises(DeploymentError) as e:
        parse_deployment(with_goal("behavior: {type: nope}"), "dep.yaml")
    line = str(e.value)
    assert line.startswith("dep.yaml:9: hosts[1].goals[0].behavior.type: unknown behavior type")
    assert "corridor_go_to" in line and "go_to_target" in line and "\n" not in line


# -- module:attribute and the plugins: list -------------------------------------------


def test_module_attr_needs_the_module_on_the_plugins_list(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_module(tmp_path, "canary_dock", CANARY)
    monkeypatch.syspath_prepend(str(tmp_path))
    text = with_goal("behavior: {type: 'canary_dock:Dock', params: {target: 2.0}}")
    with pytest.raises(DeploymentError) as e:
        parse_deployment(text, "dep.yaml")
    assert "add it to the file's plugins list (plugins: [canary_dock])" in str(e.value)
    assert "canary_dock" not in sys.modules
    assert not (tmp_path / "canary_dock.imported").exists()

    plan = parse_deployment("plugins: [canary_dock]\n" + text, "dep.yaml")
    assert (tmp_path / "canary_dock.imported").exists()  # the choice of who runs the file
    goals = plan.goal_set("nav")
    assert goals is not None and type(goals.behavior("visit")).__name__ == "Dock"


def test_a_plugin_module_beside_the_file_is_found_without_pythonpath(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A user writes mydock.py next to the deployment file and lists it in plugins:;
    # it used to be "No module named" unless its folder was on PYTHONPATH.
    monkeypatch.setattr(sys, "path", list(sys.path))  # the folder is appended: undone
    write_module(tmp_path, "beside_dock", CANARY)
    text = with_goal("behavior: {type: 'beside_dock:Dock', params: {target: 2.0}}")
    with pytest.raises(DeploymentError, match="No module named 'beside_dock'"):
        parse_deployment("plugins: [beside_dock]\n" + text, "dep.yaml")  # no folder given
    plan = parse_deployment("plugins: [beside_dock]\n" + text, "dep.yaml", base=tmp_path)
    assert (tmp_path / "beside_dock.imported").exists()
    assert sys.path[-1] == str(tmp_path.resolve())  # last: an installed module still wins
    goals = plan.goal_set("nav")
    assert goals is not None and type(goals.behavior("visit")).__name__ == "Dock"
    sys.modules.pop("beside_dock", None)


@pytest.mark.parametrize(
    ("plugins", "message"),
    [
        ("plugins: [no_such_module_xyz]\n",
         "dep.yaml:1: plugins[0]: plugin module 'no_such_module_xyz' cannot be imported:"
         " ModuleNotFoundError: No module named 'no_such_module_xyz'"),
        ("plugins: [broken_at_import]\n",
         "dep.yaml:1: plugins[0]: plugin module 'broken_at_import' cannot be imported:"
         " ZeroDivisionError: division by zero"),
        ("plugins: ['../etc/passwd']\n", "dep.yaml:1: plugins[0]: String should match pattern"),
        ("plugins: [os]\n", "module 'os' has no 'nothing_here'"),
    ],
)
def test_bad_plugins_are_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, plugins: str, message: str
) -> None:
    write_module(tmp_path, "broken_at_import", "x = 1 / 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(DeploymentError) as e:
        parse_deployment(with_goal("behavior: {type: 'os:nothing_here'}", plugins), "dep.yaml")
    assert message in str(e.value)
    assert len(str(e.value).splitlines()) == 1


# -- entry points of another distribution ---------------------------------------------


def fake_distribution(site: Path) -> None:
    """``dockpkg``, installed as a .dist-info directory (what pip writes) with entry
    points in two groups, one of them broken."""
    write_module(site, "dockpkg", CANARY)
    write_module(site, "dockpkg_broken", "raise RuntimeError('driver not found')\n")
    info = site / "dockpkg-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: dockpkg\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        f"[{GROUPS['behavior']}]\ngo_to_dock = dockpkg:Dock\n"
        f"[{GROUPS['devices']}]\nbroken_robot = dockpkg_broken:Robot\n"
    )


def test_an_entry_point_of_another_package_is_a_type(tmp_path: Path) -> None:
    site = tmp_path / "site"
    site.mkdir()
    fake_distribution(site)
    good = tmp_path / "good.yaml"
    good.write_text(with_goal("behavior: {type: go_to_dock, params: {target: 2.0}}"))
    broken = tmp_path / "broken.yaml"
    broken.write_text(with_goal("behavior: {type: go_to_dock, params: {target: 2.0}}").replace(
        "devices: {type: corridor}", "devices: {type: broken_robot}"
    ))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    cli = [sys.executable, "-m", "distarch.cli", "check"]
    ok = subprocess.run([*cli, str(good)], capture_output=True, text=True, env=env, timeout=60)
    assert ok.returncode == 0, ok.stderr
    assert "goal visit -> go_to_dock" in ok.stdout
    assert (site / "dockpkg.imported").exists()
    # The broken entry point was never loaded for the good file; named, it is one line.
    bad = subprocess.run([*cli, str(broken)], capture_output=True, text=True, env=env, timeout=60)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip() == (
        f"distarch check: {broken}:4: hosts[0].devices.type: devices type 'broken_robot':"
        " its plugin fails to load (entry point broken_robot = 'dockpkg_broken:Robot' in"
        " distarch.devices of dockpkg 0.1): RuntimeError: driver not found"
    )


# -- goal changes from the network ----------------------------------------------------

STDLIB = [
    ("condition", "os:system"),
    ("condition", "subprocess:call"),
    ("behavior", "this:s"),  # `import this` prints the Zen of Python: a visible import
    ("goal", "antigravity:geohash"),  # ... and this one would open a web browser
]


def spec_naming(kind: str, target: str, marker: Path) -> dict[str, object]:
    params = {"args": f"touch {marker}", "shell": True} if "subprocess" in target else {
        "command": f"touch {marker}"
    }
    base: dict[str, object] = {"name": "evil"}
    if kind == "goal":
        base["factory"] = {"type": target, "params": params}
    else:
        base["behavior"] = {"type": "corridor_go_to", "params": {"target": 1.0}}
        base[kind] = {"type": target, "params": params}
    return base


def test_a_goal_change_naming_module_attr_is_refused_and_imports_nothing(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    code = textwrap.dedent(f"""
        import sys
        from distarch.errors import ConfigError
        from distarch.runtime.deployment import load_deployment
        from tests.core.test_plugins import STDLIB, spec_naming
        from pathlib import Path
        plan = load_deployment({str(CORRIDOR)!r})
        before = set(sys.modules)
        for kind, target in STDLIB:
            try:
                plan.goal_builder(spec_naming(kind, target, Path({str(marker)!r})))
            except ConfigError as e:
                print("refused:", e)
        print("new modules:", sorted(set(sys.modules) - before))
    """)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
        env={**os.environ, "BROWSER": "false"},
    )
    lines = out.stdout.splitlines()
    assert lines[-1] == "new modules: []"
    refused = [line for line in lines if line.startswith("refused:")]
    assert len(refused) == len(STDLIB)
    for (kind, target), line in zip(STDLIB, refused, strict=True):
        assert f"{kind} type {target!r}: a goal change may name only registered types" in line
        assert "module:attribute is refused here and nothing was imported" in line
    assert "Beautiful is better" not in out.stdout
    assert not marker.exists()


@pytest.mark.asyncio
async def test_the_clock_refuses_such_a_goal_change(tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    async with start_deployment(CORRIDOR, transport="memory") as dep:
        await dep.step(2)
        for kind, target in STDLIB[:2]:
            reply = await dep.add_goal(spec_naming(kind, target, marker), host="nav")
            assert not reply.ok
            assert "may name only registered types" in reply.detail
        await dep.step(2)
        assert "evil" not in {g.goal for g in (await dep.operator.list()).goals}
    assert not marker.exists()


def test_a_goal_change_within_bounds() -> None:
    plan = parse_deployment(CORRIDOR.read_text(), str(CORRIDOR))
    spec: dict[str, object] = {"name": "g0", "behavior": {"type": "corridor_go_to"}}
    deep = spec
    for i in range(40):
        sub: dict[str, object] = {"name": f"g{i + 1}", "behavior": {"type": "corridor_go_to"}}
        deep["prerequisites"] = [sub]
        deep = sub
    with pytest.raises(ConfigError, match="goal spec: nested more than 32 levels deep"):
        plan.goal_builder(spec)
    wide = {"name": "w", "behavior": {"type": "corridor_sweep", "params": {"x": [0] * 20_000}}}
    with pytest.raises(ConfigError, match="goal spec: more than 10000 values"):
        plan.goal_builder(wide)
    # What a constructor raises (a TypeError here) is one ConfigError line naming the goal.
    odd = {"name": "o", "behavior": {"type": "corridor_go_to", "params": {"tagret": 1.0}}}
    with pytest.raises(ConfigError, match="bad params for goal 'o'") as e:
        plan.goal_builder(odd)
    assert "\n" not in str(e.value)


def test_plugin_error_is_a_config_error() -> None:
    assert issubclass(PluginError, ConfigError)
    with pytest.raises(PluginError, match="not a module name"):
        installed().with_modules(["a b"])
