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
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from . import keys
from . import messages as M
from .transport import Transport, wait_for_tokens

if TYPE_CHECKING:
    from .deployment import Plan

__all__ = [
    "Operator",
    "OperatorError",
    "endpoints_file",
    "find_endpoints",
    "goal_command",
    "run_goal_command",
    "write_endpoints",
]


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
    ):
        self.timeout = timeout
        """Seconds to wait for the clock, and for its reply."""
        self.transport = transport
        self.deployment = deployment
        self.clock = clock
        self.name = name or f"operator-{secrets.token_hex(4)}"
        self._waiting: dict[str, asyncio.Future[M.Reply]] = {}
        self._sub = transport.subscribe(keys.of_kind(deployment, "reply"), self._on_reply)

    def _on_reply(self, key: str, payload: bytes) -> None:
        try:
            msg = M.decode(payload)
        except M.MessageError:
            return
        if isinstance(msg, M.Reply):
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
        self.transport.publish(keys.key(self.deployment, "control", self.name), M.encode(msg))
        try:
            return await asyncio.wait_for(fut, timeout)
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
            "add", M.GoalChange(op="add", goal=name, host=host, spec=dict(spec), cycle=cycle)
        )

    async def remove(self, goal: str, *, cycle: int | None = None) -> M.Reply:
        """Take user goal ``goal`` away."""
        return await self.request("remove", M.GoalChange(op="remove", goal=goal, cycle=cycle))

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
) -> M.Reply:
    """``distarch goal``: one request to the running deployment over Zenoh."""
    from .zenoh_transport import ZenohSettings, ZenohTransport

    endpoints = tuple(connect or find_endpoints(plan))
    transport = ZenohTransport(ZenohSettings(mode="client", connect=endpoints), name="operator")
    await transport.start()
    try:
        operator = Operator(transport, plan.name, plan.clock, timeout=timeout)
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


def goal_command(plan: Plan, op: Literal["add", "remove", "list"], **kwargs: Any) -> M.Reply:
    """Blocking :func:`run_goal_command` (the CLI's entry point)."""
    return asyncio.run(run_goal_command(plan, op, **kwargs))
