"""The layers of the house, read from the imports.

Every ``import`` and ``from ... import`` of every module of ``distarch`` and ``sim``
is parsed with :mod:`ast` (the ones inside functions and ``TYPE_CHECKING`` blocks
too: a lazy import is still an arrow) and resolved to a module name. Each rule says
which arrows a layer may not have; a failure prints the offending arrows and the
graph between the layers, so the message shows where the house leaks.

Layers::

    core (activation, auction, goals, behavior, cycle, engine, devices, plugins, ...)
      <- behaviors
      <- runtime.protocol (pure: no asyncio, no Zenoh)
      <- runtime (asyncio, Zenoh, pydantic, msgpack)
      <- hosts (OS processes, the launcher)
      <- cli (every command)
    record: core and the runtime's messages, never hosts
    view: an observer on the runtime and the record, never a host
    sim, examples: device sets on the core, never imported by the runtime
"""

from __future__ import annotations

import ast
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: The core: the paper's mechanism as pure code (``distarch/*.py`` minus the modules
#: that are not the core: the CLI, the YAML file reader with its pydantic models and its
#: bounded PyYAML loader, ``distarch.testing``, which re-exports the runtime's pytest
#: fixtures, and ``distarch.progress``, the long commands' progress on a terminal).
CORE = frozenset(
    f"distarch.{m}"
    for m in (
        "activation", "auction", "behavior", "bids", "commands", "cycle", "devices",
        "engine", "errors", "goal", "goals", "plugins", "running", "variables",
    )
) | {"distarch"}  # fmt: skip
NOT_CORE = frozenset(
    {
        "distarch.cli",
        "distarch.yamlfile",
        "distarch.yamlloader",
        "distarch.testing",
        "distarch.progress",
    }
)


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(mod: str, is_pkg: bool, node: ast.ImportFrom) -> list[str]:
    if node.level == 0:
        base = node.module or ""
    else:
        pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
        pkg = pkg[: len(pkg) - (node.level - 1)]
        base = ".".join([*pkg, node.module] if node.module else pkg)
    # `from pkg import sub` may name a submodule: record both, the rules match prefixes.
    return [base] + [f"{base}.{a.name}" for a in node.names if a.name != "*"]


def imports_of(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names, relative ones resolved)."""
    mod = module_name(path)
    tree = ast.parse(path.read_text(), str(path))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            out.update(_resolve(mod, path.name == "__init__.py", node))
    return out


def _graph() -> dict[str, set[str]]:
    files = [*ROOT.joinpath("distarch").rglob("*.py"), *ROOT.joinpath("sim").rglob("*.py")]
    return {module_name(f): imports_of(f) for f in sorted(files)}


GRAPH = _graph()
MODULES = frozenset(GRAPH)


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def layer(name: str) -> str:
    """The layer a module of the project belongs to (``""`` for a third-party one)."""
    if name in CORE:
        return "core"
    for prefix in (
        "distarch.behaviors", "distarch.runtime.protocol", "distarch.runtime",
        "distarch.record", "distarch.view", "distarch.hosts", "distarch.examples",
        "distarch.cli",
        "distarch.yamlfile", "distarch.yamlloader", "distarch.testing", "distarch.progress",
        "sim",
    ):  # fmt: skip
        if _within(name, prefix):
            return prefix.removeprefix("distarch.")
    return ""


def house() -> str:
    """The graph between layers (``a -> b, c``), to read in a failure message."""
    edges: dict[str, set[str]] = defaultdict(set)
    for mod, deps in GRAPH.items():
        for d in deps:
            target = layer(d) if (d in MODULES or d.split(".")[0] in ("distarch", "sim")) else ""
            if target and target != layer(mod):
                edges[layer(mod)].add(target)
    return "\n".join(f"  {a} -> {', '.join(sorted(b))}" for a, b in sorted(edges.items()))


@dataclass(frozen=True)
class Rule:
    """Modules selected by ``applies`` may not import anything under ``banned``."""

    name: str
    applies: tuple[str, ...]
    banned: tuple[str, ...]
    exceptions: frozenset[tuple[str, str]] = frozenset()
    """(importer, imported) arrows allowed for a reason given where the rule is."""

    def modules(self) -> Iterable[str]:
        for mod in GRAPH:
            if mod in NOT_CORE and "core" in self.applies:
                continue
            if any(layer(mod) == a or _within(mod, a) for a in self.applies):
                yield mod

    def violations(self) -> list[str]:
        out = []
        for mod in self.modules():
            for dep in sorted(GRAPH[mod]):
                if any(_within(dep, b) for b in self.banned) and (mod, dep) not in self.exceptions:
                    out.append(f"{mod} -> {dep}")
        return sorted(set(out))


IO = ("asyncio", "zenoh", "pydantic", "msgpack", "socket", "selectors", "threading")

RULES = (
    Rule(
        "the core does no I/O and knows no runtime",
        ("core", "behaviors"),
        (
            "distarch.runtime",
            "distarch.record",
            "distarch.hosts",
            "distarch.cli",
            "distarch.examples",
            "distarch.yamlfile",
            "distarch.yamlloader",
            "distarch.testing",
            "distarch.progress",
            "sim",
            "yaml",
            *IO,
        ),
    ),
    Rule(
        "the protocol's decisions are pure",
        ("runtime.protocol",),
        ("distarch.hosts", "distarch.record", "sim", "distarch.examples", "time", *IO),
    ),
    Rule(
        "the runtime imports no host module, no simulator, no example",
        ("runtime",),
        ("distarch.hosts", "distarch.cli", "sim", "distarch.examples"),
    ),
    Rule(
        "the record imports no host module (it reads the reports, not the host)",
        ("record",),
        ("distarch.hosts", "distarch.cli", "distarch.runtime.host"),
    ),
    Rule(
        "the view is an observer: no host module, no host (it takes no part in a cycle)",
        ("view",),
        ("distarch.hosts", "distarch.cli", "distarch.runtime.host", "sim"),
    ),
    Rule(
        "nothing but the CLI and the launcher's process reach the view (an optional extra)",
        ("core", "behaviors", "runtime", "record", "sim"),
        ("distarch.view", "foxglove", "websockets"),
    ),
    Rule(
        "sim is a device set on the core: no runtime, no hosts",
        ("sim",),
        ("distarch.hosts", "distarch.cli", "distarch.runtime.host"),
    ),
)


@pytest.mark.parametrize("rule", RULES, ids=lambda r: r.name)
def test_the_layers(rule: Rule) -> None:
    assert list(rule.modules()), f"{rule.name}: the rule selects no module"
    bad = rule.violations()
    assert not bad, (
        f"{rule.name}:\n  " + "\n  ".join(bad) + "\n\nthe house as the imports draw it:\n" + house()
    )


def test_the_rules_see_lazy_imports() -> None:
    # The parser is what the rules stand on: an import inside a function counts.
    src = "def f():\n    from ..hosts import process\n    import zenoh\n"
    tree = ast.parse(src)
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found.update(_resolve("distarch.runtime._probe_", False, node))
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    assert {"distarch.hosts", "distarch.hosts.process", "zenoh"} <= found


def _defines_commands(path: Path) -> list[str]:
    """What in ``path`` builds argparse commands or rewrites a parser's internals."""
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in (
            "add_parser", "add_subparsers", "_actions", "_subparsers", "_name_parser_map",
        ):  # fmt: skip
            out.append(f"{module_name(path)}:{node.lineno}: .{node.attr}")
        if isinstance(node, ast.Attribute) and node.attr == "ArgumentParser":
            out.append(f"{module_name(path)}:{node.lineno}: ArgumentParser")
    return out


def test_every_command_is_defined_in_cli_py() -> None:
    cli = ROOT / "distarch" / "cli.py"
    assert _defines_commands(cli), "cli.py defines no command: the check sees nothing"
    elsewhere = [
        line
        for f in sorted(ROOT.joinpath("distarch").rglob("*.py"))
        if f != cli
        for line in _defines_commands(f)
    ]
    assert not elsewhere, "commands defined outside distarch/cli.py:\n  " + "\n  ".join(elsewhere)


def test_no_module_is_over_about_500_lines() -> None:
    # Tests and benchmarks aside, a module a newcomer opens should fit in one read.
    limit = 500
    long = {
        module_name(f): n
        for f in [*ROOT.joinpath("distarch").rglob("*.py"), *ROOT.joinpath("sim").rglob("*.py")]
        if (n := len(f.read_text().splitlines())) > limit
    }
    known = KNOWN_LONG
    assert set(long) <= set(known), f"modules over {limit} lines: {long}"
    grown = {m: n for m, n in long.items() if n > known[m]}
    assert not grown, f"modules over {limit} lines that grew: {grown} (were {known})"


#: Modules still over the limit, with the size they may not exceed (they only shrink):
#: none now; a module that must grow past it is split by meaning first.
KNOWN_LONG: dict[str, int] = {}
