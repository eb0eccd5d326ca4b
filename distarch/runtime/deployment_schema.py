"""The deployment file's schema: one pydantic model per entry, unknown keys refused.

:class:`Deployment` is the whole file; its hosts (:class:`HostSpec`), their goals
(:class:`GoalSpec`, read again when a person adds a goal over the network), the
cycle's settings (:class:`CycleSpec`) and the Zenoh session with its security
(:class:`ZenohSpec`, :class:`SecuritySpec`, :class:`SigningSpec`). What a file means,
and what is checked beyond its types, is :mod:`distarch.runtime.deployment`'s; these
models are declarations only, kept apart so that module reads as the loading and the
plan. Every name is re-exported there (``deployment.GoalSpec``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from distarch.engine import ActMode, MaximaMode

from .layout import CycleMode

__all__ = [
    "CycleSpec",
    "Deployment",
    "DiscoverySpec",
    "GoalSpec",
    "HostSpec",
    "ModuleName",
    "Name",
    "SecuritySpec",
    "SigningSpec",
    "ThingSpec",
    "UsrPwdSpec",
    "ZenohSpec",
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


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _no_nan(value: Any, where: str = "") -> None:
    """Refuse a NaN anywhere in ``value`` (params are free-form, so ``allow_inf_nan``
    does not reach them): a goal at ``x: .nan`` was "met" at once (``max(0, nan - r)``
    is 0) and held the motor for the rest of the run. An infinity is left to the
    type's constructor: some take one (``max_range: .inf``, a default of the library),
    a target's position does not."""
    if isinstance(value, float) and math.isnan(value):
        raise ValueError(f"{where or 'a number'}: must be a number, not NaN")
    if isinstance(value, dict):
        for k, v in value.items():
            _no_nan(v, f"{where}.{k}" if where else str(k))
    elif isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _no_nan(v, f"{where}[{i}]")


def _finite_params(params: dict[str, Any]) -> dict[str, Any]:
    _no_nan(params)
    return params


class ThingSpec(_Model):
    """A registered type and its keyword arguments."""

    type: str
    params: Annotated[dict[str, Any], AfterValidator(_finite_params)] = {}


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
    params: Annotated[dict[str, Any], AfterValidator(_finite_params)] = {}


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
    receive: Literal["loop", "channels"] | None = None
    """How a host takes its messages. ``loop``: Zenoh's thread hands each burst to
    the event loop. ``channels``: no Python on Zenoh's threads; a host waiting for a
    phase blocks on that kind's Zenoh channel (in realtime only a host alone in its
    process, and a block ends by the phase's deadline or, on a device host, by its
    watchdog's next look) (bench/README.md, "Taking
    messages on the host's thread": about a quarter less CPU per cycle, 1.2-1.6x the
    cycles/s in the paper's order); anything else the host awaits (start-up, control)
    gets its messages within 10 ms, and the process's other tasks wait up to about
    0.1 s while a phase waits for a late host (docs/deployments.md). Unset: ``channels``
    for a lockstep host alone in its process (``distarch host``, so ``distarch run``),
    ``loop`` in realtime (no clear gain measured there) and wherever hosts share a
    process's event loop (the test
    harness, your own asyncio program): see :func:`~distarch.runtime.sessions.zenoh_settings`."""
    gossip: bool | None = None
    """Zenoh's gossip scouting (peers tell each other of the peers they know and connect
    to them). ``None``: off where the hosts are meshed by their endpoints (under
    ``distarch run`` every pair is connected), Zenoh's default (on) where the file
    gives endpoints, so that peers that all connect to one host find each other and
    link up: each pair of peers that exchange messages needs a direct link, so of two
    such peers at least one must listen (``distarch check`` says which pair does not).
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
