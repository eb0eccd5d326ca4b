"""A person's line to a running deployment: add, remove and list goals.

The paper's robot takes goals from a person, not instruction sets. An
:class:`Operator` joins the deployment's Zenoh network (or memory bus), waits for
the clock host's liveliness token (its subscribers are declared before it, so a
request sent then is not lost), sends a ``control`` message and awaits the
clock's ``reply``. The clock schedules a change at a cycle boundary: the next
one, or the cycle named, so that in lockstep mode the change lands at the same
cycle every run.
"""

from __future__ import annotations

import asyncio
import json
import os
import secrets
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import ValidationError

from . import keys
from . import messages as M
from .signing import SignatureError, Signer, Verifier
from .transport import Transport, wait_for_tokens

if TYPE_CHECKING:
    from .deployment import Plan
    from .zenoh_transport import ZenohSettings

__all__ = [
    "Operator",
    "OperatorCredentials",
    "OperatorError",
    "endpoints_file",
    "find_endpoints",
    "goal_command",
    "operator_settings",
    "run_goal_command",
    "write_endpoints",
]


def _change(**fields: Any) -> M.GoalChange:
    """The change to send, or :class:`OperatorError` saying which field is wrong (a
    negative cycle, a name that is no name)."""
    try:
        return M.GoalChange(**fields)
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise OperatorError(f"bad goal change: {where}: {first['msg']}") from None


class OperatorError(RuntimeError):
    """The deployment could not be reached, or refused the request."""


class Operator:
    """Sends people's goal requests to a deployment's clock over ``transport``."""

    def __init__(
        self,
        transport: Transport,
        deployment: str,
        clock: str,
        name: str | None = None,
        *,
        timeout: float = 10.0,
        signer: Signer | None = None,
        verifier: Verifier | None = None,
    ):
        self.timeout = timeout
        """Seconds to wait for the clock, and for its reply."""
        self.transport = transport
        self.deployment = deployment
        self.clock = clock
        self.name = name or f"operator-{secrets.token_hex(4)}"
        self._signer = signer
        self._verifier = verifier
        self._waiting: dict[str, asyncio.Future[M.Reply]] = {}
        self._sub = transport.subscribe(keys.key(deployment, "reply", clock), self._on_reply)

    def _on_reply(self, key: str, payload: bytes) -> None:
        body = payload
        if self._verifier is not None:
            try:
                body = self._verifier.open(self.clock, key, payload)
            except SignatureError:
                return  # not the clock's
        try:
            msg = M.decode(body)
        except M.MessageError:
            return
        if isinstance(msg, M.Reply) and msg.host == self.clock:
            fut = self._waiting.pop(msg.request, None)
            if fut is not None and not fut.done():
                fut.set_result(msg)

    async def request(
        self,
        op: Literal["add", "remove", "list"],
        change: M.GoalChange | None = None,
        *,
        timeout: float | None = None,
    ) -> M.Reply:
        """Send one request and return the clock's reply.

        Raises :class:`OperatorError` if the clock is not found or does not answer.
        """
        timeout = self.timeout if timeout is None else timeout
        try:
            await wait_for_tokens(
                self.transport,
                keys.host_tokens(self.deployment),
                [keys.host_token(self.deployment, self.clock)],
                timeout,
            )
        except TimeoutError:
            raise OperatorError(
                f"no clock host {self.clock!r} of deployment {self.deployment!r} found within"
                f" {timeout} s (is it running, and are the endpoints right?)"
            ) from None
        rid = secrets.token_hex(6)
        fut: asyncio.Future[M.Reply] = asyncio.get_running_loop().create_future()
        self._waiting[rid] = fut
        msg = M.Control(v=M.PROTOCOL_VERSION, host=self.name, request=rid, op=op, change=change)
        key = keys.key(self.deployment, "control", self.name)
        body = M.encode(msg)
        payload = body if self._signer is None else self._signer.sign(key, body)
        try:
            async with asyncio.timeout(timeout):
                while True:
                    # Sent again while no reply comes (a link that drops when full may
                    # lose it): the clock makes the change once and answers each copy.
                    self.transport.publish(key, payload)
                    done, _ = await asyncio.wait({fut}, timeout=1.0)
                    if done:
                        return fut.result()
        except TimeoutError:
            raise OperatorError(f"the clock did not answer within {timeout} s") from None
        finally:
            self._waiting.pop(rid, None)

    async def add(
        self,
        spec: Mapping[str, Any],
        *,
        host: str | None = None,
        cycle: int | None = None,
    ) -> M.Reply:
        """Add the goal of deployment-file entry ``spec`` (it needs a ``name``)."""
        name = spec.get("name")
        if not isinstance(name, str):
            raise OperatorError("a goal spec needs a name")
        return await self.request(
            "add", _change(op="add", goal=name, host=host, spec=dict(spec), cycle=cycle)
        )

    async def remove(self, goal: str, *, cycle: int | None = None) -> M.Reply:
        """Take user goal ``goal`` away."""
        return await self.request("remove", _change(op="remove", goal=goal, cycle=cycle))

    async def list(self) -> M.Reply:
        """The goals the clock knows of, with their last state."""
        return await self.request("list")

    def close(self) -> None:
        """Stop listening for replies."""
        self._sub.close()


# -- finding a running deployment -------------------------------------------------------


def endpoints_file(deployment: str) -> Path:
    """Where ``distarch run`` leaves its hosts' endpoints for ``distarch goal``."""
    base = Path(os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir())
    return base / f"distarch-{keys.validate_name(deployment, 'deployment')}.endpoints.json"


def write_endpoints(deployment: str, endpoints: Mapping[str, str]) -> Path:
    """Record a launched deployment's endpoints (host -> endpoint)."""
    path = endpoints_file(deployment)
    path.write_text(json.dumps(dict(endpoints)))
    return path


def find_endpoints(plan: Plan) -> list[str]:
    """Endpoints to reach ``plan``'s running hosts: the launcher's file, or the
    ``listen`` endpoints the deployment file gives its hosts."""
    path = endpoints_file(plan.name)
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            data = {}
        if isinstance(data, dict) and data:
            return [str(v) for v in data.values()]
    listen = [e for h in plan.spec.hosts for e in ((h.zenoh.listen if h.zenoh else []) or [])]
    if not listen:
        raise OperatorError(
            f"no endpoints known for deployment {plan.name!r}: it is not running from"
            f" `distarch run` here ({path} is missing) and its file names no listen"
            " endpoints; give --connect ENDPOINT"
        )
    return listen


async def run_goal_command(
    plan: Plan,
    op: Literal["add", "remove", "list"],
    *,
    connect: list[str] | None = None,
    spec: Mapping[str, Any] | None = None,
    goal: str | None = None,
    host: str | None = None,
    cycle: int | None = None,
    timeout: float = 10.0,
    name: str | None = None,
    credentials: OperatorCredentials | None = None,
) -> M.Reply:
    """``distarch goal``: one request to the running deployment over Zenoh.

    With security or signing on, the operator is ``name`` (one of the file's
    ``operators``), with its files from ``credentials`` or else from the file's
    templates (``{host}`` = the operator's name).
    """
    from .trust import operator_signer, trust_of
    from .zenoh_transport import ZenohTransport

    creds = credentials or OperatorCredentials()
    trust = trust_of(plan)
    sec = plan.spec.zenoh.security
    if (trust is not None or sec is not None) and name is None:
        listed = trust.operators if trust is not None else tuple(sec.operators if sec else ())
        raise OperatorError(
            "this deployment is secured: give the operator's name (--as NAME; the file's"
            f" operators: {', '.join(listed) or 'none'})"
        )
    endpoints = tuple(connect or find_endpoints(plan))
    settings = operator_settings(plan, name or "operator", endpoints, creds, timeout)
    signer = operator_signer(plan, name, creds.signing_key) if name is not None else None
    verifier = trust.verifier((plan.clock,)) if trust is not None else None
    transport = ZenohTransport(settings, name="operator")
    await transport.start()
    try:
        operator = Operator(
            transport,
            plan.name,
            plan.clock,
            name,
            timeout=timeout,
            signer=signer,
            verifier=verifier,
        )
        try:
            if op == "add":
                assert spec is not None
                return await operator.add(spec, host=host, cycle=cycle)
            if op == "remove":
                assert goal is not None
                return await operator.remove(goal, cycle=cycle)
            return await operator.list()
        finally:
            operator.close()
    finally:
        await transport.close()


@dataclass(frozen=True)
class OperatorCredentials:
    """An operator's own files, where the deployment file's templates do not name them."""

    signing_key: str | None = None
    """The private key that signs its requests (default: the file's ``signing`` or
    TLS private key template, ``{host}`` = the operator's name)."""
    certificate: str | None = None
    """Its TLS certificate (common name = its name)."""
    private_key: str | None = None
    """Its TLS private key."""
    password: str | None = None
    """A file holding its user/password login's password."""


def operator_settings(
    plan: Plan,
    name: str,
    endpoints: tuple[str, ...],
    creds: OperatorCredentials,
    timeout: float = 10.0,
) -> ZenohSettings:
    """The Zenoh session of operator ``name``: a client of the given endpoints, over
    TLS with its own certificate when the deployment is secured. It keeps trying to
    reach them for ``timeout`` seconds (a run just launched may not listen yet)."""
    from . import security
    from .zenoh_transport import ZenohSettings

    sec = plan.spec.zenoh.security
    lease = plan.spec.zenoh.lease_ms
    wait_ms = max(1, int(timeout * 1000))
    if sec is None:
        return ZenohSettings(
            mode="client",
            connect=endpoints,
            lease_ms=lease,
            open_timeout=timeout + 5.0,
            extra={"connect/timeout_ms": wait_ms},
        )

    def path(given: str | None, template: str, what: str) -> str:
        p = Path(given) if given is not None else plan.security_path(template, name)
        if not p.is_file():
            raise OperatorError(f"operator {name}: {what} {p} is missing")
        return str(p)

    password = None
    if sec.usrpwd is not None:
        secret = Path(path(creds.password, sec.usrpwd.password, "password file"))
        password = secret.read_text().strip()
    c = security.Credentials(
        root_ca=path(None, sec.root_ca, "root CA certificate"),
        certificate=path(creds.certificate, sec.certificate, "certificate"),
        private_key=path(creds.private_key, sec.private_key, "private key"),
        verify_name=sec.verify_name,
        password=password,
    )
    layout = plan.layout()
    extra = security.security_extra(
        layout, name, c, {name: "client"}, acl=False, connect_timeout_ms=wait_ms
    )
    return ZenohSettings(
        mode="client",
        connect=tuple(security.tls_endpoint(e) for e in endpoints),
        lease_ms=lease,
        open_timeout=timeout + 5.0,
        extra=extra,
    )


def goal_command(plan: Plan, op: Literal["add", "remove", "list"], **kwargs: Any) -> M.Reply:
    """Blocking :func:`run_goal_command` (the CLI's entry point)."""
    return asyncio.run(run_goal_command(plan, op, **kwargs))
