"""Commands for actuators, and the gate that applies only the owner's.

A behavior returns commands from its ``act`` hook; the goal set stamps each with
the cycle and, for the one behavior that holds the mutex's ownership this cycle
(the winner, or the prerequisite it delegated to), with ``via`` = the award's
winner. The actuator's host applies a command only when its cycle and ``via``
match that cycle's award, and rejects (and counts) the rest.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable
from dataclasses import dataclass

__all__ = ["Command", "RejectReason", "Rejection", "gate", "select_offered"]


@dataclass(slots=True, unsafe_hash=True)
class Command:
    """A command a behavior sent for the actuator behind ``mutex`` in ``cycle``.

    A value: do not change one (not frozen only because a frozen dataclass costs
    five times as much to build, and commands are built every cycle).
    """

    cycle: int
    mutex: str
    behavior: str
    via: str | None
    """The award winner whose ownership the command uses; ``None`` if it claims none."""
    payload: object


class RejectReason(enum.StrEnum):
    """Why an actuator refused a command."""

    NOT_OWNER = "not_owner"
    """The sender does not hold this cycle's award for the mutex."""
    NO_AWARD = "no_award"
    """The mutex awarded nobody this cycle."""
    WRONG_CYCLE = "wrong_cycle"
    """The command is for another cycle than the award."""
    DUPLICATE = "duplicate"
    """The owner already sent a command for this mutex this cycle."""
    UNKNOWN_MUTEX = "unknown_mutex"
    """No actuator of that name is here."""


@dataclass(frozen=True)
class Rejection:
    """A refused command and the reason."""

    command: Command
    reason: RejectReason


def _gate_order(c: Command) -> tuple[str, str]:
    return (c.behavior, c.via or "")


def gate(
    cycle: int, mutex: str, winner: str | None, commands: Iterable[Command]
) -> tuple[Command | None, list[Rejection]]:
    """Pick the one command of ``mutex`` the actuator applies this cycle.

    Commands are considered in (behavior, via) order, never arrival order, so the
    outcome does not depend on the network.
    """
    applied: Command | None = None
    rejected: list[Rejection] = []
    if not isinstance(commands, list) or len(commands) > 1:
        commands = sorted(commands, key=_gate_order)
    for c in commands:
        if c.mutex != mutex:
            rejected.append(Rejection(c, RejectReason.UNKNOWN_MUTEX))
        elif c.cycle != cycle:
            rejected.append(Rejection(c, RejectReason.WRONG_CYCLE))
        elif winner is None:
            rejected.append(Rejection(c, RejectReason.NO_AWARD))
        elif c.via != winner:
            rejected.append(Rejection(c, RejectReason.NOT_OWNER))
        elif applied is not None:
            rejected.append(Rejection(c, RejectReason.DUPLICATE))
        else:
            applied = c
    return applied, rejected


def select_offered(
    cycle: int, mutex: str, winner: str | None, commands: Iterable[Command]
) -> tuple[Command | None, list[Rejection]]:
    """:func:`gate` for commands offered with the requests (``act: with_requests``).

    Every requester offers the command it would send if it won; the offers made
    for another requester than the winner (or for nobody's award) are not
    rejections, they are dropped. Commands that claim no award (``via`` is
    ``None``: the behavior does not request the mutex) go through :func:`gate`
    and are rejected and counted as usual.
    """
    kept = [c for c in commands if c.via is None or c.via == winner]
    return gate(cycle, mutex, winner, kept)
