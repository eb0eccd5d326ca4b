"""The deployment file: which host runs what, the cycle settings, the Zenoh settings.

A deployment is a YAML file validated by the pydantic models below (unknown keys
refused; every error names the file, the line and the key). ``distarch check``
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
imported); a goal change sent over the network may name registered types only.

A goal whose tree is long to spell out (a go-to with its smart-wander prerequisite,
both toward the same target) may name a **goal factory** instead of a behavior: a
callable ``factory(name=<goal name>, **params) -> Goal`` that builds the whole tree
(``distarch.behaviors.GOALS``: ``visit_target``, ``camera_tracking``)::

    goals:
      - name: visit_blue
        factory: {type: visit_target, params: {target: blue, x: 5.0, y: 6.0}}

Such a goal gives only ``name`` and ``factory``; ``distarch check`` prints the tree
it builds.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from distarch.behavior import Behavior
from distarch.engine import ActMode, Engine, MaximaMode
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

Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")]
ModuleName = Annotated[
    str,
    Field(
        min_length=1,
        max_length=200,
        pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$",
    ),
]
#: A goal entry sent over the network is at most this deep and this large.
MAX_SPEC_DEPTH = 32
MAX_SPEC_NODES = 10_000


class DeploymentError(FileConfigError):
    """A deployment file that cannot run; one line per problem with its line number."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ThingSpec(_Model):
    """A registered type and its keyword arguments."""

    type: str
    params: dict[str, Any] = {}


class GoalSpec(_Model):
    """A goal, the behavior it links to, and its sub-goals."""

    name: Name
    behavior: ThingSpec | None = None
    condition: ThingSpec | None = None
    """``None``: a standing goal, never met (a camera sweep, say)."""
    latch: bool = False
    """Once met, stays met (a target visited stays visited)."""
    prerequisites: list[GoalSpec] = []
    corequisites: list[GoalSpec] = []
    behavior_name: Name | None = None
    """The behavior's name in records (default: the goal's name)."""
    factory: ThingSpec | None = None
    """A goal factory (kind ``goal``) that builds this goal's whole tree; then give
    nothing but ``name``."""


class DiscoverySpec(_Model):
    """A discovery rule that adds user goals found in the environment."""

    name: Name
    type: str
    params: dict[str, Any] = {}


class UsrPwdSpec(_Model):
    """User/password authentication on top of TLS (user = host name)."""

    dictionary: str
    """``user:password`` lines, checked by the listening hosts (``{host}`` allowed)."""
    password: str
    """A file holding this host's password (``{host}`` is replaced by its name)."""


class SecuritySpec(_Model):
    """Zenoh's own security for a deployment over machines (see :mod:`.security`).

    Paths are relative to the deployment file; ``{host}`` is replaced by the host's
    name, so one entry names every host's files. Each machine needs the CA
    certificate and its own certificate and key only.
    """

    root_ca: str
    """The root CA certificate (PEM) that signed every host's certificate."""
    certificate: str = "certs/{host}.pem"
    """A host's certificate (PEM); its common name must be the host's name."""
    private_key: str = "certs/{host}.key"
    """A host's private key (PEM)."""
    verify_name: bool = True
    """Clients check the listener's certificate against the endpoint's name/address."""
    usrpwd: UsrPwdSpec | None = None
    """Also demand a user name and password (optional)."""
    access_control: bool = True
    """Listening hosts carry the policy generated from the deployment's layout."""
    operators: list[Name] = []
    """Certificate common names of people's sessions allowed to send goal changes."""
    observers: list[Name] = []
    """Certificate common names of viewers (``distarch view --as NAME``), allowed to
    receive the clock's ``observe`` key only."""


class SigningSpec(_Model):
    """Every message signed by its sender (see :mod:`distarch.runtime.signing`).

    On by default whenever ``zenoh.security`` is set (each host then signs with its
    TLS private key and is checked against its certificate); give this entry to sign
    without TLS, or to use other keys. Paths are relative to the deployment file;
    ``{host}`` is replaced by the host's (or operator's) name.
    """

    enabled: bool = True
    private_key: str | None = None
    """A host's private key (PEM, Ed25519 or EC P-256); default: the TLS private key."""
    public_key: str | None = None
    """Every host's and operator's public key or certificate (PEM); default: the TLS
    certificate."""
    operators: list[Name] = []
    """Names of people's ``distarch goal`` sessions whose signed goal changes the clock
    accepts (besides ``zenoh.security.operators``)."""


class ZenohSpec(_Model):
    """A host's Zenoh session. Empty ``listen``/``connect`` under ``distarch run``:
    the launcher gives each host a free loopback port and connects them all."""

    mode: Literal["peer", "client", "router"] = "peer"
    listen: list[str] = []
    connect: list[str] = []
    lease_ms: Annotated[int, Field(gt=0, le=3_600_000)] = 500
    gossip: bool | None = None
    """Zenoh's gossip scouting (peers tell each other of the peers they know and connect
    to them). ``None``: off where the hosts are meshed by their endpoints (under
    ``distarch run`` every pair is connected), Zenoh's default (on) where the file
    gives endpoints, so that peers that all connect to one host find each other.
    Measured: with gossip on, a peer frozen past the lease and thawed left a link that
    carried one direction only in about one run in twenty; with it off, none in 90."""
    security: SecuritySpec | None = None
    """TLS with mutual authentication, optional user/password, access control. Set it
    in the deployment's ``zenoh``; a host's own ``zenoh`` inherits it (and may give
    its own paths), it cannot turn it off."""


class HostSpec(_Model):
    """One host (an OS process) and its roles."""

    name: Name
    simulator: bool = False
    """Runs the deployment's ``world`` (and so its devices)."""
    devices: ThingSpec | None = None
    """A non-simulated device set (stub devices, a real robot's drivers)."""
    mutexes: list[Name] = []
    """Mutexes whose auctions run here."""
    guards: list[Name] | None = None
    """Mutexes whose actuators are driven here (default: its mutexes, if it has devices)."""
    clock: bool = False
    """Opens each cycle (default: the simulator host, else the first host with devices)."""
    goals: list[GoalSpec] = []
    discovery: list[DiscoverySpec] = []
    zenoh: ZenohSpec | None = None


class CycleSpec(_Model):
    """Pacing and limits (see :class:`~distarch.runtime.layout.CycleSettings`)."""

    mode: CycleMode = CycleMode.LOCKSTEP
    step: Annotated[float, Field(gt=0, le=3600)] = 0.1
    period: Annotated[float, Field(ge=1e-4, le=3600)] = 0.1
    deadline: Annotated[float, Field(gt=0, lt=1)] = 0.5
    phase_timeout: Annotated[float, Field(gt=0, le=86400)] = 5.0
    startup_timeout: Annotated[float, Field(gt=0, le=86400)] = 60.0
    max_cycles: Annotated[int, Field(gt=0, le=10**9)] | None = 5000
    until: Literal["goals_met", "never"] = "goals_met"
    max_missed: Annotated[int, Field(gt=0, le=10**6)] = 3
    """Realtime: consecutive cycles a host may miss before it is declared gone."""
    command_max_age: Annotated[float, Field(gt=0, le=86400)] | None = None
    """Realtime: the watchdog's limit, s: an actuator with no applied command for this
    long goes to its safe state (default: two periods)."""
    act: ActMode = ActMode.AFTER_AWARD
    """``after_award`` (the paper's order) or ``with_requests`` (commands offered with
    the requests: two messages fewer per cycle; see :class:`~distarch.engine.ActMode`)."""
    manual: bool = False
    """Cycles start only when a test steps them (``distarch.testing``)."""


class Deployment(_Model):
    """A whole deployment file."""

    name: Name
    world: str | None = None
    """The simulator's world file, relative to the deployment file."""
    maxima: MaximaMode = MaximaMode.GLOBAL
    vocabulary: list[str] = []
    """Variable types beyond the standard ones."""
    plugins: list[ModuleName] = []
    """Modules to import when the file is loaded (the choice of whoever runs it), whose
    attributes the file may then name as ``module:attribute``."""
    cycle: CycleSpec = CycleSpec()
    zenoh: ZenohSpec = ZenohSpec()
    """Defaults for every host's session."""
    signing: SigningSpec | None = None
    """Signed messages (default: on when ``zenoh.security`` is set, else off)."""
    hosts: list[HostSpec]


def schema() -> dict[str, Any]:
    """The JSON schema of deployment files (for editors and docs)."""
    return Deployment.model_json_schema()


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


def load_deployment(path: str | Path) -> Plan:
    """Read, validate and check a deployment file; the :class:`Plan` every host shares."""
    p = Path(path)
    text = read_text_file(p, error=DeploymentError, what="deployment file")
    return parse_deployment(text, str(p), base=p.parent)


def parse_deployment(text: str, source: str = "<deployment>", base: Path | None = None) -> Plan:
    """Validate and check the YAML ``text`` of a deployment.

    Imports the modules of its ``plugins:`` list (see :mod:`distarch.plugins`).
    """
    dep, lines = parse_yaml_model(
        text, Deployment, source, error=DeploymentError, what="deployment file"
    )
    reg = installed()
    for i, module in enumerate(dep.plugins):
        try:
            reg = reg.with_modules([module])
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

    def _issue(self, loc: Loc, message: str) -> ConfigIssue:
        return ConfigIssue(loc, message, line_of(loc, self.lines))

    # -- checks --------------------------------------------------------------------------
    def check(self) -> list[ConfigIssue]:
        """Every problem that would stop the deployment, with its place in the file."""
        issues = list(self._static_checks())
        if issues:
            return issues
        # Build every goal and rule once: constructors reject bad params here, not later
        # (whatever they raise is one line naming the goal and its line).
        for i, h in enumerate(self.spec.hosts):
            for k, g in enumerate(h.goals):
                try:
                    self.build_goal(g)
                except ConfigError as e:
                    issues.append(self._issue(("hosts", i, "goals", k), str(e)))
            for k, r in enumerate(h.discovery):
                try:
                    self._rule(r)
                except ConfigError as e:
                    issues.append(self._issue(("hosts", i, "discovery", k), str(e)))
        if not issues:
            issues.extend(self._device_checks())
        return issues

    def _device_checks(self) -> Iterator[ConfigIssue]:
        """Each host's devices checked by their type's own ``check`` (the simulator
        opens and checks its world file), without building them."""
        for i, h in enumerate(self.spec.hosts):
            found = self._device_factory(h)
            if found is None:
                continue
            factory, params = found
            check = getattr(factory, "check", None)
            if check is None:
                continue
            loc: Loc = ("world",) if h.simulator else ("hosts", i, "devices")
            try:
                _call(f"devices {self._device_type(h)!r}", check, **params)
            except FileConfigError as e:
                # The world file's own problems, each with its own file and line.
                for line in str(e).splitlines():
                    yield self._issue(loc, line)
            except ConfigError as e:
                yield self._issue(loc, str(e))

    def _static_checks(self) -> Iterator[ConfigIssue]:
        d = self.spec
        seen: dict[str, int] = {}
        for i, h in enumerate(d.hosts):
            if h.name in seen:
                yield self._issue(
                    ("hosts", i, "name"),
                    f"host {h.name!r} is named twice (also hosts[{seen[h.name]}])",
                )
            seen.setdefault(h.name, i)
        if not d.hosts:
            yield self._issue(("hosts",), "a deployment needs at least one host")
            return
        where: dict[str, str] = {}
        for i, h in enumerate(d.hosts):
            for j, m in enumerate(h.mutexes):
                if m in where:
                    yield self._issue(
                        ("hosts", i, "mutexes", j), f"mutex {m!r} already runs on host {where[m]!r}"
                    )
                where.setdefault(m, h.name)
            if h.simulator and h.devices is not None:
                yield self._issue(
                    ("hosts", i, "devices"), "a simulator host has the world's devices"
                )
            if h.simulator and d.world is None:
                yield self._issue(
                    ("hosts", i, "simulator"), "simulator host, but no world: set world"
                )
            for j, m in enumerate(h.guards or []):
                if m not in where and m not in {x for hh in d.hosts for x in hh.mutexes}:
                    yield self._issue(("hosts", i, "guards", j), f"mutex {m!r} runs on no host")
        if d.world is not None and not any(h.simulator for h in d.hosts):
            yield self._issue(("world",), "a world is given but no host has simulator: true")
        clocks = [h.name for h in d.hosts if h.clock]
        if len(clocks) > 1:
            yield self._issue(("hosts",), f"only one host may be the clock, got {clocks}")
        try:
            _ = self.clock
        except ConfigError as e:
            yield self._issue(("hosts",), str(e))
        for i, h in enumerate(d.hosts):
            yield from self._check_goals(("hosts", i, "goals"), h.goals, where)
            for j, r in enumerate(h.discovery):
                try:
                    self.registry.resolve("discovery", r.type)
                except ConfigError as e:
                    yield self._issue(("hosts", i, "discovery", j, "type"), str(e))
            if h.devices is not None or h.simulator:
                try:
                    self.registry.resolve("devices", self._device_type(h))
                except ConfigError as e:
                    loc: Loc = ("hosts", i, "devices", "type") if h.devices else ("hosts", i)
                    yield self._issue(loc, str(e))
        yield from self._security_checks()

    def _check_goals(
        self, loc: Loc, goals: list[GoalSpec], mutexes: dict[str, str]
    ) -> Iterator[ConfigIssue]:
        for k, g in enumerate(goals):
            gl = (*loc, k)
            if g.factory is not None:
                yield from self._check_factory(gl, g, mutexes)
                continue
            if g.behavior is None:
                yield self._issue(
                    gl, f"goal {g.name!r} has no behavior: add behavior: {{type: ...}}"
                )
                continue
            try:
                cls = self.registry.resolve("behavior", g.behavior.type)
            except ConfigError as e:
                yield self._issue((*gl, "behavior", "type"), str(e))
                continue
            needs = getattr(cls, "mutexes", ())
            for m in needs if isinstance(needs, tuple) else ():
                if m not in mutexes:
                    yield self._issue(
                        (*gl, "behavior"),
                        f"behavior {g.behavior.type!r} needs mutex {m!r}, which no host runs",
                    )
            if g.condition is not None:
                try:
                    self.registry.resolve("condition", g.condition.type)
                except ConfigError as e:
                    yield self._issue((*gl, "condition", "type"), str(e))
            yield from self._check_goals((*gl, "prerequisites"), g.prerequisites, mutexes)
            yield from self._check_goals((*gl, "corequisites"), g.corequisites, mutexes)

    def _check_factory(
        self, loc: Loc, g: GoalSpec, mutexes: dict[str, str]
    ) -> Iterator[ConfigIssue]:
        assert g.factory is not None
        extra = sorted(
            k
            for k in (
                "behavior",
                "condition",
                "latch",
                "prerequisites",
                "corequisites",
                "behavior_name",
            )
            if k in g.model_fields_set
        )
        if extra:
            yield self._issue(
                (*loc, extra[0]),
                f"goal {g.name!r} has a factory, which builds its whole tree: drop "
                + ", ".join(extra),
            )
            return
        try:
            goal = self.build_goal(g)
        except ParamsError as e:
            yield self._issue((*loc, "factory", "params"), str(e))
            return
        except ConfigError as e:
            yield self._issue((*loc, "factory"), str(e))
            return
        for sub in goal.walk():
            for m in sub.behavior.mutexes:
                if m not in mutexes:
                    yield self._issue(
                        (*loc, "factory"),
                        f"behavior {sub.behavior.name!r} of goal {sub.name!r} needs mutex"
                        f" {m!r}, which no host runs",
                    )

    def _security_checks(self) -> Iterator[ConfigIssue]:
        """With security on: behavior hosts are clients that listen nowhere, endpoints
        are ``tls/``, and some host listens for them."""
        d = self.spec
        if d.zenoh.security is None:
            for i, h in enumerate(d.hosts):
                if h.zenoh is not None and h.zenoh.security is not None:
                    yield self._issue(
                        ("hosts", i, "zenoh", "security"),
                        "security is deployment-wide: set it in the deployment's zenoh",
                    )
            return
        behavior = {h.name for h in d.hosts if h.goals or h.discovery}
        for field in ("listen", "connect"):
            for j, e in enumerate(getattr(d.zenoh, field)):
                if not e.startswith("tls/"):
                    yield self._issue(
                        ("zenoh", field, j), f"endpoint {e!r}: with security on, use tls/"
                    )
        for i, h in enumerate(d.hosts):
            z = h.zenoh or d.zenoh
            loc: Loc = ("hosts", i, "zenoh") if h.zenoh is not None else ("zenoh",)
            if h.name in behavior and z.listen:
                yield self._issue(
                    (*loc, "listen"),
                    f"behavior host {h.name!r} may not listen with security on: it is a"
                    " client of a listening host (access control is enforced there)",
                )
            explicit = h.zenoh is not None and "mode" in z.model_fields_set
            if h.name in behavior and explicit and z.mode != "client":
                yield self._issue(
                    (*loc, "mode"),
                    f"behavior host {h.name!r} is a client with security on, not {z.mode}",
                )
            if h.zenoh is None:
                continue
            for field in ("listen", "connect"):
                for j, e in enumerate(getattr(z, field)):
                    if not e.startswith("tls/"):
                        yield self._issue(
                            (*loc, field, j), f"endpoint {e!r}: with security on, use tls/"
                        )
        if all(h.name in behavior for h in d.hosts) and not any(
            (h.zenoh or d.zenoh).connect for h in d.hosts
        ):
            yield self._issue(
                ("hosts",),
                "with security on, behavior hosts are clients: some host without goals must"
                " listen for them (or give their connect endpoints, e.g. a router)",
            )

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
