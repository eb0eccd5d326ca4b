"""Zenoh's own security for a deployment spread over machines: the config pieces.

Pure functions (no I/O, no Zenoh) that build the JSON values a host's session
inserts through :attr:`ZenohSettings.extra
<distarch.runtime.zenoh_transport.ZenohSettings.extra>` when the deployment file
turns security on (``zenoh: {security: ...}``, see :mod:`distarch.runtime.deployment`):

* **TLS with mutual authentication** (``transport/link/tls``): every host has a
  certificate signed by the deployment's root CA whose common name is its host name;
  listeners demand the connecting side's certificate (``enable_mtls``, set on both
  sides), and ``transport/link/protocols: ["tls"]`` refuses every other link, so a
  plain ``tcp/`` connection never opens a session.
* optionally **user/password** (``transport/auth/usrpwd``): user = host name; the
  listening hosts check logins against a dictionary file.
* an **access-control policy** (``access_control``), built from the deployment's
  :class:`~distarch.runtime.layout.Layout`: default deny; each member (subject = its
  certificate's common name, and its user name when user/password is on) may put,
  on the nodes that carry the policy, only the keys its roles publish
  (:func:`published_keys`) and declare only its own liveliness token. Members may
  subscribe to, and be sent, anything of the deployment.

Access control filters hop by hop, on the node that carries it, against the
*neighbour* a message arrives from: a relay is trusted with what it relays.
Behavior hosts are therefore Zenoh clients with no listeners (nobody can reach
them but through a listening host), every listening host carries the policy, and
a listening neighbour is allowed the keys of the hosts it may relay for
(:func:`relayed_keys`): a peer relays for its clients, a router for everyone.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any, Literal

from . import keys
from .keys import Kind
from .layout import Layout
from .protocol.kinds import published_kinds

__all__ = [
    "ACL_MESSAGES",
    "Credentials",
    "Mode",
    "access_control",
    "allowed_kinds",
    "published_keys",
    "relayed_keys",
    "security_extra",
    "tls_config",
    "tls_endpoint",
    "usrpwd_config",
]

Mode = Literal["peer", "client", "router"]

ACL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
)
"""Every message type Zenoh 1.x access-control rules name (``messages``)."""

_LISTEN_MESSAGES = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query")
"""What any member may do on every key of the deployment (receive, watch membership)."""


@dataclass(frozen=True)
class Credentials:
    """One host's files: absolute paths (the launcher resolves them)."""

    root_ca: str
    """The deployment's root CA certificate (PEM): who is trusted."""
    certificate: str
    """This host's certificate (PEM), common name = host name; to listen and to connect."""
    private_key: str
    """This host's private key (PEM)."""
    verify_name: bool = True
    """Check the listener's certificate against the name/address in the endpoint."""
    password: str | None = None
    """User/password authentication: this host's password (user = host name)."""
    dictionary_file: str | None = None
    """User/password authentication on a listening host: ``user:password`` lines."""


def tls_endpoint(endpoint: str) -> str:
    """``tcp/ADDR`` -> ``tls/ADDR``; a ``tls/`` endpoint unchanged; anything else refused."""
    proto, sep, rest = endpoint.partition("/")
    if not sep or proto not in ("tcp", "tls"):
        raise ValueError(f"endpoint {endpoint!r}: with security on, endpoints are tls/HOST:PORT")
    return "tls/" + rest


def tls_config(creds: Credentials) -> dict[str, Any]:
    """The value of ``transport/link/tls``: mTLS, the same certificate both ways."""
    return {
        "root_ca_certificate": creds.root_ca,
        "listen_certificate": creds.certificate,
        "listen_private_key": creds.private_key,
        "connect_certificate": creds.certificate,
        "connect_private_key": creds.private_key,
        "enable_mtls": True,
        "verify_name_on_connect": creds.verify_name,
    }


def usrpwd_config(host: str, creds: Credentials) -> dict[str, Any] | None:
    """The value of ``transport/auth/usrpwd`` (``None`` without a password)."""
    if creds.password is None:
        return None
    out: dict[str, Any] = {"user": host, "password": creds.password}
    if creds.dictionary_file is not None:
        out["dictionary_file"] = creds.dictionary_file
    return out


def allowed_kinds(layout: Layout, host: str) -> tuple[Kind, ...]:
    """The message kinds ``host`` publishes under its own name: its roles' rows of the
    protocol's table (:func:`~distarch.runtime.protocol.kinds.published_kinds`)."""
    return published_kinds(layout, host)


def published_keys(layout: Layout, host: str) -> tuple[str, ...]:
    """The keys ``host`` may put: ``distarch/<dep>/<kind>/<host>`` for its kinds."""
    return tuple(keys.key(layout.deployment, k, host) for k in allowed_kinds(layout, host))


def _operator_keys(layout: Layout, name: str) -> tuple[str, ...]:
    return (keys.key(layout.deployment, Kind.CONTROL, name),)


def relayed_keys(
    layout: Layout, modes: Mapping[str, Mode], host: str, operators: Iterable[str] = ()
) -> tuple[str, ...]:
    """The keys a listening neighbour ``host`` may forward for others.

    A client relays nothing; a peer relays for the clients (and operators) that may
    attach to it; a router for every member.
    """
    mode = modes.get(host, "peer")
    if mode == "client":
        return ()
    out: list[str] = []
    for h in layout.hosts:
        if h != host and (mode == "router" or modes.get(h, "peer") == "client"):
            out += published_keys(layout, h)
    for op in operators:
        out += _operator_keys(layout, op)
    return tuple(out)


def _relayed_tokens(layout: Layout, modes: Mapping[str, Mode], host: str) -> tuple[str, ...]:
    mode = modes.get(host, "peer")
    if mode == "client":
        return ()
    return tuple(
        keys.host_token(layout.deployment, h)
        for h in layout.hosts
        if h != host and (mode == "router" or modes.get(h, "peer") == "client")
    )


def access_control(
    layout: Layout,
    modes: Mapping[str, Mode],
    *,
    operators: Iterable[str] = (),
    observers: Iterable[str] = (),
    usernames: bool = False,
) -> dict[str, Any]:
    """The value of ``access_control`` for every listening node of the deployment.

    ``modes``: each host's Zenoh mode (who relays for whom, :func:`relayed_keys`).
    ``operators``: certificate common names of people's ``distarch goal`` sessions;
    each may put ``control/<its name>``. ``usernames``: user/password authentication
    is on, so a client's subject requires its user name too (certificate *and* login
    must match). Listening hosts are named by certificate only: when one connects to
    another, the connecting side never learns the listener's user name.

    Rules (ingress: what arrives from the subject; egress: what is sent to it):

    * ``put``/``delete`` in: the subject's own keys, plus what it may relay;
    * ``liveliness_token`` in: its own ``host`` token, plus its clients' (relays);
    * subscribing, watching and querying liveliness in, anywhere in the deployment;
    * everything of the deployment out, to members only.

    ``observers``: certificate common names of viewers (``distarch view --as NAME``),
    no members: each may declare a subscriber on the clock's ``observe`` key and be
    sent its puts, and nothing else (it hears no other message, and may say none).

    Anything else, and anything from a party that is no member, is denied.
    """
    dep = layout.deployment
    everything = keys.deployment(dep)
    ops = tuple(dict.fromkeys(operators))
    for op in ops:
        keys.validate_name(op, "operator")
        if op in layout.hosts:
            raise ValueError(f"operator {op!r} has the name of a host")
    members = (*layout.hosts, *ops)
    views = tuple(dict.fromkeys(observers))
    for v in views:
        keys.validate_name(v, "observer")
        if v in members:
            raise ValueError(f"observer {v!r} has the name of a host or an operator")
    rules: list[dict[str, Any]] = [
        {
            "id": "listen",
            "messages": list(_LISTEN_MESSAGES),
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [everything],
        },
        {
            "id": "deliver",
            "messages": [
                "put",
                "delete",
                "declare_subscriber",
                "liveliness_token",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [everything],
        },
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for m in members:
        is_host = m in layout.hosts
        own = published_keys(layout, m) if is_host else _operator_keys(layout, m)
        puts = own + (relayed_keys(layout, modes, m, ops) if is_host else ())
        tokens = (keys.host_token(dep, m),) + (_relayed_tokens(layout, modes, m) if is_host else ())
        if not is_host:
            tokens = ()
        member_rules = ["listen", "deliver", f"put:{m}"]
        rules.append(
            {
                "id": f"put:{m}",
                "messages": ["put", "delete"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": list(puts),
            }
        )
        if tokens:
            rules.append(
                {
                    "id": f"token:{m}",
                    "messages": ["liveliness_token"],
                    "flows": ["ingress"],
                    "permission": "allow",
                    "key_exprs": list(tokens),
                }
            )
            member_rules.append(f"token:{m}")
        subject: dict[str, Any] = {"id": f"member:{m}", "cert_common_names": [m]}
        if usernames and (not is_host or modes.get(m, "peer") == "client"):
            # Only the accepting side learns the remote's user name: require it of
            # those that only ever connect (clients, operators), not of listeners.
            subject["usernames"] = [m]
        subjects.append(subject)
        policies.append({"id": f"policy:{m}", "rules": member_rules, "subjects": [f"member:{m}"]})
    if views:
        observe = keys.key(dep, Kind.OBSERVE, layout.clock)
        rules.append(
            {
                "id": "observe:subscribe",
                "messages": ["declare_subscriber"],
                "flows": ["ingress"],
                "permission": "allow",
                "key_exprs": [observe],
            }
        )
        rules.append(
            {
                "id": "observe:deliver",
                "messages": ["put"],
                "flows": ["egress"],
                "permission": "allow",
                "key_exprs": [observe],
            }
        )
        for v in views:
            subject = {"id": f"observer:{v}", "cert_common_names": [v]}
            if usernames:
                subject["usernames"] = [v]
            subjects.append(subject)
            policies.append(
                {
                    "id": f"policy:observer:{v}",
                    "rules": ["observe:subscribe", "observe:deliver"],
                    "subjects": [f"observer:{v}"],
                }
            )
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def security_extra(
    layout: Layout,
    host: str,
    creds: Credentials,
    modes: Mapping[str, Mode],
    *,
    acl: bool = True,
    operators: Iterable[str] = (),
    observers: Iterable[str] = (),
    connect_timeout_ms: int = 8000,
) -> dict[str, Any]:
    """Everything ``host``'s session inserts (``ZenohSettings.extra``) when secured.

    TLS only, with mTLS; user/password if ``creds`` has a password; the access-control
    policy if ``acl`` and ``host`` listens (is not a client). A client waits up to
    ``connect_timeout_ms`` for its listener at start-up (Zenoh's client default gives
    up at once, and under ``distarch run`` the listener may start a moment later).
    """
    out: dict[str, Any] = {
        "transport/link/protocols": ["tls"],
        "transport/link/tls": tls_config(creds),
    }
    up = usrpwd_config(host, creds)
    if up is not None:
        out["transport/auth/usrpwd"] = up
    mode = modes.get(host, "peer")
    if mode == "client":
        out["connect/timeout_ms"] = connect_timeout_ms
        out["connect/retry"] = {
            "period_init_ms": 50,
            "period_max_ms": 1000,
            "period_increase_factor": 2,
        }
    elif acl:
        out["access_control"] = access_control(
            layout,
            modes,
            operators=operators,
            observers=observers,
            usernames=creds.password is not None,
        )
    return out
