"""ROS 2 command sources as challengers: a velocity topic in the motor's auction.

A person's joystick (``teleop_twist_joy``), Nav2's controller or any node that
publishes velocities is heard by the device set ``ros2`` (its ``inputs``) and becomes a
reading of its own (:class:`~distarch.ros2.values.VelocityInput`). The goal factory
``ros2_velocity`` (:func:`velocity_input`) enters it into the motor's auction under the
paper's rule instead of a fixed priority table (twist_mux's): its goal "carry out the
source's command" is met (nothing to do) while the source is silent or its newest
message is older than ``timeout``, as twist_mux's inputs time out; otherwise its
behavior requests the motor with the activation inputs that the deployment gives it:

* ``distances``: state distances it reports, by variable type (compared with the
  other behaviors' by the shared maxima: ``distance_m: 1.0`` makes it win over a
  go-to that is further than 1 m from its target, and lose to one that is nearer);
* ``counters``: fixed state counters (``{priority: {count: 50}}`` adds 0.5);
* ``denial``: the motor counts its consecutive denials (``{scalar: 100}``), so a
  persistent person wins in the end;
* or ``level``: a fixed activation level in [0, 1] instead of the equation.

While it owns the motor it passes the source's ``linear.x`` and ``angular.z`` through.
The behaviors here are pure: they read the snapshot, as every behavior does, so a run
record replays them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from distarch.activation import Counter, CounterSpec
from distarch.behavior import Behavior, Snapshot
from distarch.devices import VelocityCommand
from distarch.errors import ConfigError
from distarch.goals import Goal

from .values import VelocityInput

__all__ = [
    "FixedLevelVelocity",
    "InputIdle",
    "VelocityFromInput",
    "VelocityInputParams",
    "velocity_input",
]

_VarName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[A-Za-z0-9_.-]+$")]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CounterParams(_Model):
    """A counter: ``count`` (fixed), ``scalar`` and ``res`` as the paper's eq. (5)."""

    count: int = Field(default=0, ge=0, le=10**9)
    scalar: float = Field(default=100.0, gt=0.0, le=1e9)
    res: float = Field(default=100.0, gt=0.0, le=1e9)


class DenialParams(_Model):
    """The motor's count of this behavior's consecutive denials, scaled."""

    scalar: float = Field(default=100.0, gt=0.0, le=1e9)
    res: float = Field(default=100.0, gt=0.0, le=1e9)


class VelocityInputParams(_Model):
    """The params of goal factory ``ros2_velocity``."""

    input: _VarName
    """The input's name in the device set's ``inputs`` (the reading it reads)."""
    timeout: float = Field(default=0.5, gt=0.0, le=3600.0)
    """Seconds after its newest message that the source counts as silent."""
    distances: dict[_VarName, Annotated[float, Field(ge=0.0, le=1e9)]] = Field(
        default_factory=dict, max_length=64
    )
    counters: dict[_VarName, CounterParams] = Field(default_factory=dict, max_length=64)
    denial: DenialParams | None = None
    level: float | None = Field(default=None, ge=0.0, le=1.0)
    behavior: _VarName | None = None
    """The behavior's name (default: the goal's)."""

    @model_validator(mode="after")
    def _one_way(self) -> VelocityInputParams:
        equation = bool(self.distances or self.counters or self.denial)
        if self.level is not None and equation:
            raise ValueError("give a fixed level or distances/counters/denial, not both")
        if self.level is None and not equation:
            raise ValueError(
                "give the activation inputs: distances, counters, denial, or a fixed level"
            )
        return self


class InputIdle:
    """Condition: the source has nothing to carry out (never heard, or its newest
    message is older than ``timeout``): the goal is met and its behavior rests."""

    def __init__(self, input: str, timeout: float) -> None:
        self.input = input
        self.timeout = timeout

    def __call__(self, snap: Snapshot) -> bool:
        value = snap.get(self.input)
        return not isinstance(value, VelocityInput) or value.age > self.timeout


class VelocityFromInput(Behavior):
    """Requests the motor with fixed distances and counters; passes the source's
    velocity through while it owns the motor (the paper's equation)."""

    mutexes = ("motor",)

    def __init__(
        self,
        name: str,
        *,
        input: str,
        timeout: float,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        denial: CounterSpec | None,
    ) -> None:
        super().__init__(name)
        self.input = input
        self.timeout = timeout
        self.sensors = (input,)
        self._distances = dict(distances)
        self._counters = dict(counters)
        self.denial = denial

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        return self._distances

    def counters(self, snap: Snapshot) -> Mapping[str, Counter]:
        return self._counters

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        if "motor" not in owned:
            return {}
        value = snap.get(self.input)
        if not isinstance(value, VelocityInput) or value.age > self.timeout:
            return {"motor": VelocityCommand(0.0, 0.0)}  # gone silent within the cycle
        return {"motor": VelocityCommand(value.v, value.w)}


class FixedLevelVelocity(VelocityFromInput):
    """:class:`VelocityFromInput` with a fixed activation level instead of the equation."""

    def __init__(self, name: str, *, input: str, timeout: float, level: float) -> None:
        super().__init__(name, input=input, timeout=timeout, distances={}, counters={}, denial=None)
        self.level = level

    def activation(
        self,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        maxima: Mapping[str, float],
    ) -> float:
        return self.level


def velocity_input(name: str, **params: Any) -> Goal:
    """Goal factory ``ros2_velocity``: the goal ``name`` "carry out the source's
    command" (met while it is silent), served by a behavior that enters the source's
    velocity into the motor's auction (params: :class:`VelocityInputParams`).

    Raises:
        ConfigError: bad params, one line per problem.
    """
    try:
        p = VelocityInputParams.model_validate(params)
    except ValidationError as e:
        raise ConfigError(
            "; ".join(
                f"ros2_velocity {name!r}: {'.'.join(str(x) for x in err['loc']) or 'params'}:"
                f" {err['msg']}"
                for err in e.errors()
            )
        ) from None
    behavior_name = p.behavior or name
    behavior: Behavior
    if p.level is not None:
        behavior = FixedLevelVelocity(
            behavior_name, input=p.input, timeout=p.timeout, level=p.level
        )
    else:
        behavior = VelocityFromInput(
            behavior_name,
            input=p.input,
            timeout=p.timeout,
            distances=p.distances,
            counters={k: Counter(c.count, c.scalar, c.res) for k, c in p.counters.items()},
            denial=CounterSpec(p.denial.scalar, p.denial.res) if p.denial else None,
        )
    return Goal(name, behavior, InputIdle(p.input, p.timeout))
