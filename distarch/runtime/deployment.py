"""The deployment file: which host runs what, the cycle settings, the Zenoh settings.

A deployment is a YAML file validated by pydantic models (unknown keys refused;
every error names the file, the line and the key). ``distarch check``
prints its plan; ``distarch run`` launches every host of it on this machine;
``distarch host --host NAME`` runs one host, on whichever machine the file puts it.

Example (``deploy/corridor.yaml``)::

    name: corridor
    cycle: {mode: lockstep, step: 0.5, max_cycles: 200}
    hosts:
      - name: robot                       # devices, their mutexes, and the clock
        devices: {type: corridor}
        mutexes: [motor, camera]
      - name: nav                         # a behavior host
        goals:
          - name: visit_blue
            condition: {type: corridor_at, params: {x: 3.0}}
            latch: true
            behavior: {type: corridor_go_to, params: {target: 3.0}}

Types (``behavior``, ``condition``, ``discovery``, ``devices``, ``goal``) name entries
of the registry (:mod:`distarch.plugins`): entry points of the installed packages
(distarch's own included). A file may also list **plugins**, modules that the person
running it chooses to import, and name their attributes as ``module:attribute``::

    plugins: [mypkg.dock]            # imported when the file is loaded (also by check)
    hosts:
      - name: nav
        goals:
          - name: dock
            behavior: {type: "mypkg.dock:GoToDock"}

A ``module:attribute`` whose module is not on that list is refused (nothing is
imported); a goal change sent over the network may name registered types only. A
listed module found nowhere on Python's path but beside the file (``mydock.py`` in the
file's folder) is imported from there.

A goal whose tree is long to spell out (a go-to with its smart-wander prerequisite,
both toward the same target) may name a **goal factory** instead of a behavior: a
callable ``factory(name=<goal name>, **params) -> Goal`` that builds the whole tree
(``distarch.behaviors.GOALS``: ``visit_target``, ``camera_tracking``)::

    goals:
      - name: visit_blue
        factory: {type: visit_target, params: {target: blue, x: 5.0, y: 6.0}}

Such a goal gives only ``name`` and ``factory``; ``distarch check`` prints the tree
it builds.

This module loads a file into a :class:`Plan`: the layout every host shares, and the
builders of each host's parts. The file's models are in
:mod:`~distarch.runtime.deployment_schema` (re-exported here), and what is checked
beyond their types in :mod:`~distarch.runtime.deployment_checks`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from distarch.behavior import Behavior
from distarch.engine import Engine
from distarch.errors import ConfigError, DistarchError
from distarch.goals import DiscoveryRule, Goal, GoalSet
from distarch.plugins import KINDS, PluginError, Registry, installed
from distarch.variables import Vocabulary
from distarch.yamlfile import (
    ConfigIssue,
    FileConfigError,
    Loc,
    line_of,
    parse_yaml_model,
    read_text_file,
)

# The file's models, declared in deployment_schema.py, all re-exported from here (the
# names not in __all__ as ``X as X``).
from .deployment_schema import CycleSpec as CycleSpec
from .deployment_schema import (
    Deployment,
    DiscoverySpec,
    GoalSpec,
    HostSpec,
    SecuritySpec,
    SigningSpec,
    UsrPwdSpec,
    ZenohSpec,
    schema,
)
from .deployment_schema import ModuleName as ModuleName
from .deployment_schema import Name as Name
from .deployment_schema import ThingSpec as ThingSpec
from .layout import CycleMode, CycleSettings, DeviceSet, Layout

__all__ = [
    "Deployment",
    "DeploymentError",
    "GoalSpec",
    "HostSpec",
    "Plan",
    "SecuritySpec",
    "SigningSpec",
    "UsrPwdSpec",
    "ZenohSpec",
    "load_deployment",
    "parse_deployment",
    "registry",
    "schema",
]

#: A goal entry sent over the network is at most this deep and this large.
MAX_SPEC_DEPTH = 32
MAX_SPEC_NODES = 10_000


class DeploymentError(FileConfigError):
    """A deployment file that cannot run; one line per problem with its line number."""


# -- registries -------------------------------------------------------------------------


def registry() -> dict[str, dict[str, Callable[..., Any]]]:
    """Every registered type by kind, loaded: the installed entry points
    (:mod:`distarch.plugins`; a plugin that fails to load raises :class:`PluginError`)."""
    reg = installed()
    return {kind: reg.table(kind) for kind in KINDS}


def _one_line(text: str) -> str:
    return " ".join(text.split())


class ParamsError(ConfigError):
    """A constructor or factory refused its ``params`` (whatever it raised)."""


def _call(what: str, factory: Callable[..., Any], /, **kwargs: Any) -> Any:
    """``factory(**kwargs)``; anything it raises becomes one :class:`ConfigError` line."""
    try:
        return factory(**kwargs)
    except DistarchError:
        raise
    except Exception as e:  # a constructor refusing its params may raise anything
        raise ParamsError(_one_line(f"bad params for {what}: {type(e).__name__}: {e}")) from None


def _spec_size(spec: Any) -> str | None:
    """Why ``spec`` (plain data) is too deep or too large for a goal entry, or ``None``."""
    stack: list[tuple[Any, int]] = [(spec, 1)]
    nodes = 0
    while stack:
        item, depth = stack.pop()
        nodes += 1
        if depth > MAX_SPEC_DEPTH:
            return f"nested more than {MAX_SPEC_DEPTH} levels deep"
        if nodes > MAX_SPEC_NODES:
            return f"more than {MAX_SPEC_NODES} values"
        if isinstance(item, Mapping):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list | tuple):
            stack.extend((v, depth + 1) for v in item)
    return None


# -- loading and checking ---------------------------------------------------------------


def read_spec(path: str | Path) -> tuple[Deployment, dict[Loc, int]]:
    """A deployment file read and validated (and its lines by key), no plugin imported."""
    p = Path(path)
    return _spec(read_text_file(p, error=DeploymentError, what="deployment file"), str(p))


def _spec(text: str, source: str) -> tuple[Deployment, dict[Loc, int]]:
    return parse_yaml_model(text, Deployment, source, error=DeploymentError, what="deployment file")


def load_deployment(path: str | Path) -> Plan:
    """Read, validate and check a deployment file; the :class:`Plan` every host shares."""
    p = Path(path)
    return _plan(*read_spec(p), str(p), p.parent)


def parse_deployment(text: str, source: str = "<deployment>", base: Path | None = None) -> Plan:
    """Validate and check the YAML ``text`` of a deployment.

    Imports the modules of its ``plugins:`` list (see :mod:`distarch.plugins`).
    """
    return _plan(*_spec(text, source), source, base)


def _plan(dep: Deployment, lines: dict[Loc, int], source: str, base: Path | None) -> Plan:
    reg = installed()
    for i, module in enumerate(dep.plugins):
        try:
            reg = reg.with_modules([module], beside=(base or Path(".")).resolve())
        except PluginError as e:
            raise DeploymentError(
                [ConfigIssue(("plugins", i), str(e), line_of(("plugins", i), lines))], source
            ) from None
    plan = Plan(dep, lines, source, base or Path("."), reg)
    issues = list(plan.check())
    if issues:
        raise DeploymentError(issues, source)
    return plan


@dataclass
class Plan:
    """A checked deployment: the :class:`Layout`, and builders for each host's parts."""

    spec: Deployment
    lines: dict[Loc, int]
    source: str
    base: Path
    registry: Registry = dataclasses.field(default_factory=installed)
    """The types this deployment may name: entry points and its ``plugins:`` modules."""

    def check(self) -> list[ConfigIssue]:
        """Every problem that would stop the deployment, with its place in the file
        (see :mod:`~distarch.runtime.deployment_checks`)."""
        from .deployment_checks import check

        return check(self)

    def security(self, host: str) -> SecuritySpec | None:
        """The security settings of ``host`` (``None``: security is off)."""
        base = self.spec.zenoh.security
        own = self.host(host).zenoh
        if base is None:
            return None
        return own.security if own is not None and own.security is not None else base

    def security_path(self, template: str, host: str) -> Path:
        """A security file of ``host``: ``{host}`` replaced, relative to the file."""
        p = Path(template.replace("{host}", host)).expanduser()
        return p if p.is_absolute() else (self.base / p).resolve()

    # -- the shared layout ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    def host(self, name: str) -> HostSpec:
        """The spec of host ``name``."""
        for h in self.spec.hosts:
            if h.name == name:
                return h
        raise ConfigError(
            f"no host {name!r} in {self.source} (hosts: {', '.join(self.host_names)})"
        )

    @property
    def host_names(self) -> tuple[str, ...]:
        return tuple(h.name for h in self.spec.hosts)

    @property
    def clock(self) -> str:
        """The host that opens each cycle."""
        for h in self.spec.hosts:
            if h.clock:
                return h.name
        for h in self.spec.hosts:
            if h.simulator:
                return h.name
        for h in self.spec.hosts:
            if h.devices is not None:
                return h.name
        for h in self.spec.hosts:
            if h.mutexes:
                return h.name
        raise ConfigError("no host can be the clock: give one host devices, mutexes or clock: true")

    def guards(self, h: HostSpec) -> tuple[str, ...]:
        if h.guards is not None:
            return tuple(h.guards)
        return tuple(h.mutexes) if (h.simulator or h.devices is not None) else ()

    def layout(self) -> Layout:
        """The :class:`Layout` every host of this deployment shares."""
        d = self.spec
        c = d.cycle
        return Layout(
            deployment=d.name,
            hosts=self.host_names,
            behavior_hosts=tuple(h.name for h in d.hosts if h.goals or h.discovery),
            mutex_hosts={h.name: tuple(h.mutexes) for h in d.hosts if h.mutexes},
            device_hosts={
                h.name: self.guards(h) for h in d.hosts if h.simulator or h.devices is not None
            },
            clock=self.clock,
            maxima=d.maxima,
            cycle=CycleSettings(
                mode=c.mode,
                step=c.step,
                period=c.period,
                deadline=c.deadline,
                phase_timeout=c.phase_timeout,
                startup_timeout=c.startup_timeout,
                max_cycles=c.max_cycles,
                until_goals_met=c.until == "goals_met",
                max_missed=c.max_missed,
                command_max_age=c.command_max_age,
                act=c.act,
                manual=c.manual,
            ),
        )

    @property
    def vocabulary(self) -> Vocabulary:
        return Vocabulary.standard().extended(self.spec.vocabulary)

    @property
    def mutexes(self) -> tuple[str, ...]:
        return tuple(m for h in self.spec.hosts for m in h.mutexes)

    # -- building a host's parts ---------------------------------------------------------
    def _positions(self) -> dict[tuple[str, str], int]:
        """Deployment order of every user goal and discovery rule, across hosts."""
        out: dict[tuple[str, str], int] = {}
        for h in self.spec.hosts:
            for g in h.goals:
                out[(h.name, g.name)] = len(out)
            for r in h.discovery:
                out[(h.name, "rule:" + r.name)] = len(out)
        return out

    def build_goal(self, spec: GoalSpec, *, trusted: bool = True) -> Goal:
        """A goal, its behavior and sub-goals, from their spec (fresh objects).

        ``trusted=False`` for a spec from the network: registered types only (see
        :meth:`distarch.plugins.Registry.resolve`). Raises :class:`ConfigError` (one
        line naming the goal) whatever a constructor raises.
        """
        reg = self.registry
        if spec.factory is not None:
            f = spec.factory
            made = _call(
                f"goal {spec.name!r} (goal factory {f.type!r})",
                reg.resolve("goal", f.type, trusted=trusted),
                name=spec.name,
                **f.params,
            )
            if not isinstance(made, Goal) or made.name != spec.name:
                raise ConfigError(
                    f"goal factory {f.type!r} did not build a Goal named {spec.name!r}"
                )
            return made
        if spec.behavior is None:
            raise ConfigError(f"goal {spec.name!r} has no behavior")
        b = spec.behavior
        behavior = _call(
            f"goal {spec.name!r} (behavior {b.type!r})",
            reg.resolve("behavior", b.type, trusted=trusted),
            name=spec.behavior_name or spec.name,
            **b.params,
        )
        if not isinstance(behavior, Behavior):
            raise ConfigError(f"behavior type {b.type!r} did not build a Behavior")
        condition = None
        if spec.condition is not None:
            c = spec.condition
            condition = _call(
                f"goal {spec.name!r} (condition {c.type!r})",
                reg.resolve("condition", c.type, trusted=trusted),
                **c.params,
            )
            if not callable(condition):
                raise ConfigError(f"condition type {c.type!r} did not build a condition")
        try:
            return Goal(
                spec.name,
                behavior,
                condition,
                prerequisites=[self.build_goal(p, trusted=trusted) for p in spec.prerequisites],
                corequisites=[self.build_goal(c, trusted=trusted) for c in spec.corequisites],
                latch=spec.latch,
            )
        except (TypeError, ValueError) as e:
            raise ConfigError(_one_line(f"goal {spec.name!r}: {e}")) from None

    def goal_names(self) -> dict[str, str]:
        """Every goal and behavior name of the file's goal trees (``goal:<name>``,
        ``behavior:<name>``: two namespaces, as in a goal set) -> the user goal that
        holds it (the clock refuses a goal added later that would take one)."""
        out: dict[str, str] = {}
        for h in self.spec.hosts:
            for g in h.goals:
                try:
                    tree = self.build_goal(g)
                except ConfigError:
                    continue  # the file's check says so
                for kind, name, _ in tree.names():
                    out.setdefault(f"{kind}:{name}", g.name)
        return out

    def goal_builder(self, spec: Mapping[str, Any]) -> Goal:
        """A goal from a goal entry given as data (a person's ``distarch goal add``,
        received over the network): registered types only, nothing imported."""
        too_big = _spec_size(spec)
        if too_big is not None:
            raise ConfigError(f"goal spec: {too_big}")
        try:
            parsed = GoalSpec.model_validate(dict(spec))
        except ValidationError as e:
            first = e.errors()[0]
            loc = ".".join(str(x) for x in first["loc"])
            raise ConfigError(_one_line(f"goal spec {loc}: {first['msg']}")) from None
        return self.build_goal(parsed, trusted=False)

    def goal_set(self, host: str) -> GoalSet | None:
        """The goal set of ``host`` (``None`` if it runs no goals)."""
        h = self.host(host)
        if not h.goals and not h.discovery:
            return None
        gs = GoalSet(vocabulary=self.vocabulary, mutexes=self.mutexes)
        self._fill(gs, h)
        return gs

    def _fill(self, gs: GoalSet, h: HostSpec) -> None:
        pos = self._positions()
        for g in h.goals:
            gs.add_goal(self.build_goal(g), position=pos[(h.name, g.name)])
        for r in h.discovery:
            gs.add_rule(self._rule(r), position=pos[(h.name, "rule:" + r.name)])

    def _rule(self, r: DiscoverySpec) -> DiscoveryRule:
        factory = self.registry.resolve("discovery", r.type)
        rule = _call(f"discovery rule {r.name!r} ({r.type!r})", factory, name=r.name, **r.params)
        if not isinstance(rule, DiscoveryRule):
            raise ConfigError(f"discovery type {r.type!r} did not build a DiscoveryRule")
        return rule

    @staticmethod
    def _device_type(h: HostSpec) -> str:
        return "sim" if h.simulator else (h.devices.type if h.devices is not None else "")

    def _device_factory(self, h: HostSpec) -> tuple[Callable[..., Any], dict[str, Any]] | None:
        """The device-set factory of host ``h`` and its params, or ``None``.

        A ``simulator: true`` host is the registered device set ``sim`` with the
        deployment's world (relative to the file) and the cycle's step.
        """
        if h.simulator:
            assert self.spec.world is not None
            lay = self.layout().cycle
            step = lay.step if lay.mode is CycleMode.LOCKSTEP else lay.period
            params: dict[str, Any] = {"world": self.base / self.spec.world, "step": step}
            return self.registry.resolve("devices", "sim"), params
        if h.devices is not None:
            return self.registry.resolve("devices", h.devices.type), dict(h.devices.params)
        return None

    def device_set(self, host: str) -> DeviceSet | None:
        """The devices of ``host``: the simulated world, a device type, or ``None``."""
        h = self.host(host)
        found = self._device_factory(h)
        if found is None:
            return None
        factory, params = found
        made: DeviceSet = _call(f"devices {self._device_type(h)!r}", factory, **params)
        return made

    def world_devices(self) -> DeviceSet:
        """The simulator's world as a device set (the registered device set ``sim``)."""
        for h in self.spec.hosts:
            if h.simulator:
                made = self.device_set(h.name)
                assert made is not None
                return made
        raise ConfigError(f"{self.source}: no host has simulator: true")

    def engine(self) -> tuple[Engine, list[DeviceSet]]:
        """The in-process reference: one engine with every host's goals, and the devices."""
        eng = Engine(
            mutexes=self.mutexes,
            maxima=self.spec.maxima,
            act=self.spec.cycle.act,
            vocabulary=self.vocabulary,
        )
        for h in self.spec.hosts:
            self._fill(eng.goals, h)
        devices = [d for d in (self.device_set(h) for h in self.host_names) if d is not None]
        return eng, devices

    def describe(self) -> str:
        """The plan in words: which host runs what, which mutex lives where."""
        from .describe import describe

        return describe(self)
