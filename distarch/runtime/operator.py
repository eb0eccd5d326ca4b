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
import secrets
from collections.abc import Mapping
from typing import Any, Literal

from . import keys
from . import messages as M
from .transport import Transport, wait_for_tokens

__all__ = ["Operator", "OperatorError"]


class OperatorError(RuntimeError):
    """The deployment could not be reached, or refused the request."""


class Operator:
    """Sends people's goal requests to a deployment's clock over ``transport``."""

    def __init__(self, transport: Transport, deployment: str, clock: str, name: str | None = None):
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
        timeout: float = 10.0,
    ) -> M.Reply:
        """Send one request and return the clock's reply.

        Raises :class:`OperatorError` if the clock is not found or does not answer.
        """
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
