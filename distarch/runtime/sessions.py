"""The Zenoh session each host of a deployment opens.

The runtime's, not the host processes': ``distarch host``, the launcher, the in-process
test harness and the benchmarks all open the same sessions, so that hosts in one
process and hosts in many agree on endpoints, lease and security.
"""

from __future__ import annotations

from collections.abc import Mapping

from distarch.errors import ConfigError
from distarch.yamlfile import read_text_file

from .deployment import Plan
from .layout import CycleMode
from .zenoh_transport import ZenohSettings

__all__ = ["zenoh_settings"]


def zenoh_settings(
    plan: Plan,
    host: str,
    endpoints: Mapping[str, str] | None,
    *,
    alone: bool = False,
    sharing: bool | None = None,
) -> ZenohSettings:
    """The Zenoh session of ``host``: the file's settings, or the launcher's endpoints.

    ``alone``: the host is the only one of this process's event loop (``distarch
    host``). Where the file leaves ``zenoh.receive`` unset, such a host in lockstep
    takes its messages on Zenoh's channels (its thread blocks on the channel of the
    phase it waits for: nothing else of the loop needs it meanwhile); a host that
    shares its loop (the test harness's, an embedding program's) keeps the loop's
    callbacks, since a block would stall the others, and so does a realtime host
    unless its file says ``channels`` (allowed: a block ends at the phase's deadline;
    measured, it gained no clear latency there, and a device set's own tasks on the
    loop would wait for the block; such a host must not share its event loop with
    other hosts, or this raises :class:`ConfigError`: they would hold each other past
    their deadlines). ``sharing``: whether other hosts run on this host's event loop
    (``None``: the opposite of ``alone``; the test harness's one host in the test's
    process shares it with the test only).

    With ``endpoints`` (host -> its listening endpoint, from ``distarch run``), a
    host with no listen/connect of its own listens on its endpoint and connects to
    the endpoints of the hosts listed before it: one link per pair, a full mesh.

    With security on (``zenoh: {security: ...}``, :mod:`distarch.runtime.security`)
    every endpoint is ``tls/``; behavior hosts are clients that listen nowhere and
    (under ``distarch run``) connect to the listening hosts, which mesh among
    themselves and carry the access-control policy. Raises :class:`ConfigError` if
    one of the host's security files is missing.
    """
    spec = plan.host(host).zenoh or plan.spec.zenoh
    realtime = plan.spec.cycle.mode is not CycleMode.LOCKSTEP
    receive = spec.receive or ("channels" if alone and not realtime else "loop")
    if receive == "channels" and realtime and (not alone if sharing is None else sharing):
        raise ConfigError(
            f"host {host}: receive: channels in realtime mode needs the host alone in its"
            " process (distarch host, distarch run): hosts that share an event loop would"
            " hold each other past their deadlines; use receive: loop"
        )
    listen = tuple(spec.listen)
    connect = tuple(spec.connect)
    sec = plan.security(host)
    # The launcher meshes every pair of hosts itself: no gossip, which after a frozen
    # peer came back now and then left a link carrying one direction only.
    meshed = bool(endpoints) and not listen and not connect
    gossip = spec.gossip if spec.gossip is not None else (False if meshed else None)
    if sec is None:
        if meshed:
            assert endpoints is not None
            names = plan.host_names
            listen = (endpoints[host],)
            connect = tuple(endpoints[h] for h in names[: names.index(host)] if h in endpoints)
        return ZenohSettings(
            mode=spec.mode,
            listen=listen,
            connect=connect,
            lease_ms=spec.lease_ms,
            gossip=gossip,
            receive=receive,
        )

    from . import security

    layout = plan.layout()
    modes: dict[str, security.Mode] = {
        h: "client" if h in layout.behavior_hosts else (plan.host(h).zenoh or plan.spec.zenoh).mode
        for h in plan.host_names
    }
    listeners = [h for h in plan.host_names if modes[h] != "client"]
    if endpoints and not listen and not connect:
        tls = {h: security.tls_endpoint(e) for h, e in endpoints.items()}
        if modes[host] == "client":
            connect = tuple(tls[h] for h in listeners if h in tls)
        else:
            listen = (tls[host],)
            connect = tuple(tls[h] for h in listeners[: listeners.index(host)] if h in tls)

    def path(template: str, what: str) -> str:
        p = plan.security_path(template, host)
        if not p.is_file():
            raise ConfigError(f"host {host}: security {what} {p} is missing")
        return str(p)

    password = dictionary = None
    if sec.usrpwd is not None:
        pw_file = path(sec.usrpwd.password, "password file")
        password = read_text_file(pw_file, limit=4096, what="password file").strip()
        if modes[host] != "client":
            dictionary = path(sec.usrpwd.dictionary, "user dictionary")
    creds = security.Credentials(
        root_ca=path(sec.root_ca, "root CA certificate"),
        certificate=path(sec.certificate, "certificate"),
        private_key=path(sec.private_key, "private key"),
        verify_name=sec.verify_name,
        password=password,
        dictionary_file=dictionary,
    )
    extra = security.security_extra(
        layout,
        host,
        creds,
        modes,
        acl=sec.access_control,
        operators=sec.operators,
        observers=sec.observers,
    )
    return ZenohSettings(
        mode=modes[host],
        listen=() if modes[host] == "client" else listen,
        connect=connect,
        lease_ms=spec.lease_ms,
        gossip=gossip,
        receive=receive,
        extra=extra,
    )
