"""What is wrong with a deployment file, found before anything runs.

:meth:`Plan.check <distarch.runtime.deployment.Plan.check>` runs these: names and
mutexes given twice, a simulator without a world, the clock, every registered type
the file names, each goal tree (built once, so a constructor refuses bad params
here), each host's devices checked by their type's own ``check``, and the rules of
a deployment with security on. Each problem is a :class:`ConfigIssue` with its place
in the file. Kept apart from ``deployment.py``, which loads a file and builds a
host's parts from it; this module only reads the plan.
"""

from __future__ import annotations

from collections.abc import Iterator

from distarch.errors import ConfigError
from distarch.goal import Goal
from distarch.yamlfile import ConfigIssue, FileConfigError, Loc, format_loc, line_of

from .deployment import ParamsError, Plan, _call
from .deployment_schema import GoalSpec

__all__ = ["check"]


def _issue(plan: Plan, loc: Loc, message: str) -> ConfigIssue:
    return ConfigIssue(loc, message, line_of(loc, plan.lines))


def check(plan: Plan) -> list[ConfigIssue]:
    """Every problem that would stop the deployment, with its place in the file."""
    issues = list(_static_checks(plan))
    if issues:
        return issues
    # Build every goal and rule once: constructors reject bad params here, not later
    # (whatever they raise is one line naming the goal and its line).
    built: list[tuple[Loc, str, Goal]] = []
    for i, h in enumerate(plan.spec.hosts):
        for k, g in enumerate(h.goals):
            try:
                built.append((("hosts", i, "goals", k), h.name, plan.build_goal(g)))
            except ConfigError as e:
                issues.append(_issue(plan, ("hosts", i, "goals", k), str(e)))
        for k, r in enumerate(h.discovery):
            try:
                plan._rule(r)
            except ConfigError as e:
                issues.append(_issue(plan, ("hosts", i, "discovery", k), str(e)))
    issues.extend(_name_checks(plan, built))
    if not issues:
        issues.extend(_device_checks(plan))
    return issues


def _name_checks(plan: Plan, built: list[tuple[Loc, str, Goal]]) -> Iterator[ConfigIssue]:
    """Goal and behavior names given twice in the deployment, on one host or two.

    A goal's name is how the clock counts it met, and a behavior's name is how a mutex
    tells its requests from the others' (a behavior requests a mutex once a cycle): two
    of either, anywhere in the file, would be one goal met and unmet, or a mutex that
    refuses the run. A goal tree that holds one goal object twice is fine."""
    seen: dict[tuple[str, str], tuple[int, Loc, str]] = {}  # (kind, name) -> first
    for loc, host, tree in built:
        for kind, name, obj in tree.names():
            first = seen.setdefault((kind, name), (id(obj), loc, host))
            if first[0] == id(obj):
                continue
            where = "this goal's tree" if first[1] == loc else format_loc(first[1])
            hint = "" if kind == "goal" else " (give one a behavior_name)"
            yield _issue(
                plan,
                loc,
                f"{kind} name {name!r} is used twice: here and in {where} (host"
                f" {first[2]!r}){hint}",
            )
        yield from _needs(plan, loc, tree)
    rules: dict[tuple[str, str], Loc] = {}
    for i, h in enumerate(plan.spec.hosts):
        for k, r in enumerate(h.discovery):
            key = (r.type, repr(sorted(r.params.items())))
            first_rule = rules.setdefault(key, ("hosts", i, "discovery", k))
            if first_rule != ("hosts", i, "discovery", k):
                where = format_loc(first_rule)
                yield _issue(
                    plan,
                    ("hosts", i, "discovery", k),
                    f"discovery rule {r.name!r} is the same rule as {where}: both would add"
                    " the same goals",
                )


def _device_checks(plan: Plan) -> Iterator[ConfigIssue]:
    """Each host's devices checked by their type's own ``check`` (the simulator
    opens and checks its world file), without building them."""
    for i, h in enumerate(plan.spec.hosts):
        found = plan._device_factory(h)
        if found is None:
            continue
        factory, params = found
        own_check = getattr(factory, "check", None)
        if own_check is None:
            continue
        loc: Loc = ("world",) if h.simulator else ("hosts", i, "devices")
        try:
            _call(f"devices {plan._device_type(h)!r}", own_check, **params)
        except FileConfigError as e:
            # The world file's own problems, each with its own file and line.
            for line in str(e).splitlines():
                yield _issue(plan, loc, line)
        except ConfigError as e:
            yield _issue(plan, loc, str(e))


def _static_checks(plan: Plan) -> Iterator[ConfigIssue]:
    d = plan.spec
    seen: dict[str, int] = {}
    for i, h in enumerate(d.hosts):
        if h.name in seen:
            yield _issue(
                plan,
                ("hosts", i, "name"),
                f"host {h.name!r} is named twice (also hosts[{seen[h.name]}])",
            )
        seen.setdefault(h.name, i)
    if not d.hosts:
        yield _issue(plan, ("hosts",), "a deployment needs at least one host")
        return
    where: dict[str, str] = {}
    for i, h in enumerate(d.hosts):
        for j, m in enumerate(h.mutexes):
            if m in where:
                yield _issue(
                    plan,
                    ("hosts", i, "mutexes", j),
                    f"mutex {m!r} already runs on host {where[m]!r}",
                )
            where.setdefault(m, h.name)
        if h.simulator and h.devices is not None:
            yield _issue(plan, ("hosts", i, "devices"), "a simulator host has the world's devices")
        if h.simulator and d.world is None:
            yield _issue(plan, ("hosts", i, "simulator"), "simulator host, but no world: set world")
        for j, m in enumerate(h.guards or []):
            if m not in where and m not in {x for hh in d.hosts for x in hh.mutexes}:
                yield _issue(plan, ("hosts", i, "guards", j), f"mutex {m!r} runs on no host")
        if h.guards and not (h.simulator or h.devices is not None):
            yield _issue(
                plan,
                ("hosts", i, "guards"),
                f"host {h.name!r} guards {', '.join(h.guards)} but has no devices to drive"
                " them: list the guards on the host whose devices drive the actuators",
            )
    if d.world is not None and not any(h.simulator for h in d.hosts):
        yield _issue(plan, ("world",), "a world is given but no host has simulator: true")
    sims = [i for i, h in enumerate(d.hosts) if h.simulator]
    for i in sims[1:]:
        yield _issue(
            plan,
            ("hosts", i, "simulator"),
            f"only one host runs the world (also hosts[{sims[0]}]): two would be two robots",
        )
    yield from _drive_checks(plan, where)
    yield from _endpoint_checks(plan)
    yield from _reach_checks(plan)
    clocks = [h.name for h in d.hosts if h.clock]
    if len(clocks) > 1:
        yield _issue(plan, ("hosts",), f"only one host may be the clock, got {clocks}")
    try:
        _ = plan.clock
    except ConfigError as e:
        yield _issue(plan, ("hosts",), str(e))
    for i, h in enumerate(d.hosts):
        yield from _check_goals(plan, ("hosts", i, "goals"), h.goals, where)
        for j, r in enumerate(h.discovery):
            try:
                plan.registry.resolve("discovery", r.type)
            except ConfigError as e:
                yield _issue(plan, ("hosts", i, "discovery", j, "type"), str(e))
        if h.devices is not None or h.simulator:
            try:
                plan.registry.resolve("devices", plan._device_type(h))
            except ConfigError as e:
                loc: Loc = ("hosts", i, "devices", "type") if h.devices else ("hosts", i)
                yield _issue(plan, loc, str(e))
    yield from _security_checks(plan)


def _reach_checks(plan: Plan) -> Iterator[ConfigIssue]:
    """Two peers that must hear each other, both with endpoints of their own in the
    file, neither listening: in peer mode Zenoh routes over direct links only, and
    gossip can tell each of the other but neither can open a link to the other (one
    that listens nowhere accepts none). Start-up would wait for them and time out."""
    d = plan.spec
    if d.zenoh.security is not None or any((h.zenoh or d.zenoh).mode != "peer" for h in d.hosts):
        return  # clients and routers route for each other; secured files are checked above
    own = {
        h.name: i
        for i, h in enumerate(d.hosts)
        if h.zenoh is not None and (h.zenoh.listen or h.zenoh.connect)
    }
    # A connect endpoint that is no host's listen endpoint may be a Zenoh router (which
    # forwards between the peers connected to it): such a host is not judged here.
    listened = {e for h in d.hosts if h.zenoh is not None for e in h.zenoh.listen}
    deaf = {
        name
        for name, i in own.items()
        if not (d.hosts[i].zenoh or d.zenoh).listen
        and set((d.hosts[i].zenoh or d.zenoh).connect) <= listened
    }
    if len(deaf) < 2:
        return
    try:
        lay = plan.layout()
    except ConfigError:
        return
    said: set[frozenset[str]] = set()
    for a in sorted(deaf):
        for b in sorted(lay.audience(a) & deaf):
            pair = frozenset((a, b))
            if b == a or pair in said:
                continue
            said.add(pair)
            yield _issue(
                plan,
                ("hosts", own[b], "zenoh"),
                f"hosts {a!r} and {b!r} must hear each other, but neither listens: in peer"
                " mode each pair needs a direct link, so give one of them a listen"
                " endpoint (or connect them through a Zenoh router in client mode)",
            )


def _endpoint_checks(plan: Plan) -> Iterator[ConfigIssue]:
    """Two hosts listening on one address and port: one of them cannot bind it
    (``distarch run`` would take it for a port another program took, and try again).
    A wildcard address (``0.0.0.0``, ``[::]``) is left alone: hosts on two machines
    may each listen on it."""
    first: dict[str, int] = {}
    for i, h in enumerate(plan.spec.hosts):
        if h.zenoh is None:
            continue
        for j, e in enumerate(h.zenoh.listen):
            address = e.split("/", 1)[-1].rsplit(":", 1)[0]
            if address in ("0.0.0.0", "[::]", "::", ""):
                continue
            if e in first:
                yield _issue(
                    plan,
                    ("hosts", i, "zenoh", "listen", j),
                    f"host {h.name!r} listens on {e}, as host"
                    f" {plan.spec.hosts[first[e]].name!r} does: one of them could not bind it",
                )
            first.setdefault(e, i)


def _needs(plan: Plan, loc: Loc, tree: Goal) -> Iterator[ConfigIssue]:
    """The mutexes a built goal tree's behaviors need (their own, which a behavior may
    set in its constructor), against those the deployment runs."""
    have = set(plan.mutexes)
    for g in tree.walk():
        for m in g.behavior.mutexes:
            if m not in have:
                yield _issue(
                    plan,
                    loc,
                    f"behavior {g.behavior.name!r} of goal {g.name!r} needs mutex {m!r}, which"
                    f" no host runs (mutexes: {', '.join(sorted(have)) or 'none'})",
                )


def _drive_checks(plan: Plan, where: dict[str, str]) -> Iterator[ConfigIssue]:
    """Every mutex drives one actuator: some host's devices drive it (a host with
    devices drives its own mutexes, or those it lists in ``guards``), and only one; a
    device type that says which mutexes it can drive (``drives``) is held to that."""
    d = plan.spec
    driver: dict[str, int] = {}
    for i, h in enumerate(d.hosts):
        if not (h.simulator or h.devices is not None):
            continue
        guards = plan.guards(h)
        field = "guards" if h.guards is not None else "mutexes"
        for j, m in enumerate(guards):
            loc: Loc = ("hosts", i, field, j)
            if m in driver:
                yield _issue(
                    plan,
                    loc,
                    f"mutex {m!r} is driven by hosts {d.hosts[driver[m]].name!r} and {h.name!r}:"
                    " one actuator, one driver (set guards on one of them)",
                )
            driver.setdefault(m, i)
        try:
            factory = plan.registry.resolve("devices", plan._device_type(h))
        except ConfigError:
            continue  # said where the type is resolved
        drives = getattr(factory, "drives", None)
        if isinstance(drives, tuple | list | frozenset | set):
            for j, m in enumerate(guards):
                if m not in drives:
                    yield _issue(
                        plan,
                        ("hosts", i, field, j),
                        f"host {h.name!r}'s devices ({plan._device_type(h)!r}) drive no actuator"
                        f" behind mutex {m!r} (they drive: {', '.join(drives)})",
                    )
    for m, host in where.items():
        if m not in driver:
            i = next(k for k, h in enumerate(d.hosts) if h.name == host)
            j = d.hosts[i].mutexes.index(m)
            yield _issue(
                plan,
                ("hosts", i, "mutexes", j),
                f"mutex {m!r} is driven by no host's devices: its winner's commands would go"
                " nowhere (run it on the host with the devices, or list it in that host's"
                " guards)",
            )


def _check_goals(
    plan: Plan, loc: Loc, goals: list[GoalSpec], mutexes: dict[str, str]
) -> Iterator[ConfigIssue]:
    for k, g in enumerate(goals):
        gl = (*loc, k)
        if g.factory is not None:
            yield from _check_factory(plan, gl, g, mutexes)
            continue
        if g.behavior is None:
            yield _issue(plan, gl, f"goal {g.name!r} has no behavior: add behavior: {{type: ...}}")
            continue
        try:
            cls = plan.registry.resolve("behavior", g.behavior.type)
        except ConfigError as e:
            yield _issue(plan, (*gl, "behavior", "type"), str(e))
            continue
        needs = getattr(cls, "mutexes", ())
        for m in needs if isinstance(needs, tuple) else ():
            if m not in mutexes:
                yield _issue(
                    plan,
                    (*gl, "behavior"),
                    f"behavior {g.behavior.type!r} needs mutex {m!r}, which no host runs",
                )
        if g.condition is not None:
            try:
                plan.registry.resolve("condition", g.condition.type)
            except ConfigError as e:
                yield _issue(plan, (*gl, "condition", "type"), str(e))
        yield from _check_goals(plan, (*gl, "prerequisites"), g.prerequisites, mutexes)
        yield from _check_goals(plan, (*gl, "corequisites"), g.corequisites, mutexes)


def _check_factory(
    plan: Plan, loc: Loc, g: GoalSpec, mutexes: dict[str, str]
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
        yield _issue(
            plan,
            (*loc, extra[0]),
            f"goal {g.name!r} has a factory, which builds its whole tree: drop " + ", ".join(extra),
        )
        return
    try:
        goal = plan.build_goal(g)
    except ParamsError as e:
        yield _issue(plan, (*loc, "factory", "params"), str(e))
        return
    except ConfigError as e:
        yield _issue(plan, (*loc, "factory"), str(e))
        return
    for sub in goal.walk():
        for m in sub.behavior.mutexes:
            if m not in mutexes:
                yield _issue(
                    plan,
                    (*loc, "factory"),
                    f"behavior {sub.behavior.name!r} of goal {sub.name!r} needs mutex"
                    f" {m!r}, which no host runs",
                )


def _security_checks(plan: Plan) -> Iterator[ConfigIssue]:
    """With security on: behavior hosts are clients that listen nowhere, endpoints
    are ``tls/``, and some host listens for them."""
    d = plan.spec
    if d.zenoh.security is None:
        for i, h in enumerate(d.hosts):
            if h.zenoh is not None and h.zenoh.security is not None:
                yield _issue(
                    plan,
                    ("hosts", i, "zenoh", "security"),
                    "security is deployment-wide: set it in the deployment's zenoh",
                )
        return
    behavior = {h.name for h in d.hosts if h.goals or h.discovery}
    for field in ("listen", "connect"):
        for j, e in enumerate(getattr(d.zenoh, field)):
            if not e.startswith("tls/"):
                yield _issue(
                    plan, ("zenoh", field, j), f"endpoint {e!r}: with security on, use tls/"
                )
    for i, h in enumerate(d.hosts):
        z = h.zenoh or d.zenoh
        loc: Loc = ("hosts", i, "zenoh") if h.zenoh is not None else ("zenoh",)
        if h.name in behavior and z.listen:
            yield _issue(
                plan,
                (*loc, "listen"),
                f"behavior host {h.name!r} may not listen with security on: it is a"
                " client of a listening host (access control is enforced there)",
            )
        explicit = h.zenoh is not None and "mode" in z.model_fields_set
        if h.name in behavior and explicit and z.mode != "client":
            yield _issue(
                plan,
                (*loc, "mode"),
                f"behavior host {h.name!r} is a client with security on, not {z.mode}",
            )
        if h.zenoh is None:
            continue
        for field in ("listen", "connect"):
            for j, e in enumerate(getattr(z, field)):
                if not e.startswith("tls/"):
                    yield _issue(
                        plan, (*loc, field, j), f"endpoint {e!r}: with security on, use tls/"
                    )
    if all(h.name in behavior for h in d.hosts) and not any(
        (h.zenoh or d.zenoh).connect for h in d.hosts
    ):
        yield _issue(
            plan,
            ("hosts",),
            "with security on, behavior hosts are clients: some host without goals must"
            " listen for them (or give their connect endpoints, e.g. a router)",
        )
