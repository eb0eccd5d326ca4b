"""The activation level of a behavior at a mutex: paper eqs. (1), (2), (5) and (6).

This module is the arithmetic of the architecture and nothing else: no state, no
I/O. ``semantics.md`` fixes the reading implemented here::

    ratio_i    = V_b,i / M_i                   (0 when M_i = 0)
    F          = sum over reported i of (1 - ratio_i) = Np - sum ratio_i
    Y_c        = count_c / scalar  if count_c < res  else 1.0
    activation = (F + sum Y_c) / (Np + Nc)     (0 when Np + Nc = 0)

A state distance of ``-1`` means "cannot estimate" and drops the variable for the
cycle (it counts in neither ``Np`` nor the maxima). Sums run over variable names
in sorted order, so every process that evaluates the same inputs gets the same
float to the last bit.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from .errors import InvalidRequestError
from .variables import Vocabulary

__all__ = [
    "CANNOT_ESTIMATE",
    "DEFAULT_RES",
    "DEFAULT_SCALAR",
    "Activation",
    "Counter",
    "CounterSpec",
    "activation_level",
    "compute_activation",
    "maxima_of",
    "merge_maxima",
    "validate_activation",
    "validate_counters",
    "validate_distances",
]

_INF = math.inf

#: The distance a behavior reports for a variable it cannot estimate this cycle.
CANNOT_ESTIMATE = -1.0
#: The paper's counter scale: each count adds 0.01 before the division by Np + Nc.
DEFAULT_SCALAR = 100.0
#: The paper's counter saturation: from this count on, the counter's term is 1.0.
DEFAULT_RES = 100.0


@dataclass(frozen=True, slots=True)
class CounterSpec:
    """How a counter enters the activation: ``count / scalar`` until ``count >= res``.

    ``res`` may not exceed ``scalar``: otherwise ``count / scalar`` would pass 1.0
    before the counter saturates and the activation could leave [0, 1].
    """

    scalar: float = DEFAULT_SCALAR
    res: float = DEFAULT_RES

    def __post_init__(self) -> None:
        _check_scale("counter", "?", self.scalar, self.res)

    def at(self, count: int) -> Counter:
        """This spec with a count."""
        return _counter_at(count, self.scalar, self.res)


@dataclass(frozen=True, slots=True)
class Counter:
    """A state counter as a behavior reports it (paper section III-D.2)."""

    count: int
    scalar: float = DEFAULT_SCALAR
    res: float = DEFAULT_RES

    @property
    def term(self) -> float:
        """``Y(x)`` of paper eq. (5): ``count / scalar`` below ``res``, else 1.0."""
        if self.count >= self.res:
            return 1.0
        return self.count / self.scalar


@functools.lru_cache(maxsize=4096)
def _counter_at(count: int, scalar: float, res: float) -> Counter:
    # Counters are values: a mutex asks for the same denial counts cycle after cycle.
    return Counter(count, scalar, res)


@dataclass(slots=True)
class Activation:
    """An activation level with the terms that made it, for records and ``why``."""

    activation: float
    ratios: Mapping[str, float]
    counter_terms: Mapping[str, float]
    f: float
    y: float
    np: int
    nc: int


def _check_scale(kind: str, name: str, scalar: float, res: float) -> None:
    if not (math.isfinite(scalar) and scalar > 0):
        raise InvalidRequestError("?", f"{kind} {name!r}: scalar must be > 0, got {scalar!r}")
    if not (math.isfinite(res) and res > 0):
        raise InvalidRequestError("?", f"{kind} {name!r}: res must be > 0, got {res!r}")
    if res > scalar:
        raise InvalidRequestError(
            "?",
            f"{kind} {name!r}: res ({res}) must not exceed scalar ({scalar}), or count/scalar"
            " would pass 1 before the counter saturates",
        )


def validate_distances(
    behavior: str, distances: Mapping[str, float], vocabulary: Vocabulary | None = None
) -> dict[str, float]:
    """Check a behavior's state distances and return them as plain floats.

    Raises :class:`InvalidRequestError` naming the behavior, the variable and the
    value for NaN, infinity or a negative value other than ``-1``; and
    :class:`~distarch.errors.UnknownVariableError` for a name outside ``vocabulary``.
    """
    out: dict[str, float] = {}
    names = None if vocabulary is None else vocabulary.names
    for name, value in distances.items():
        if names is not None and name not in names:
            assert vocabulary is not None
            vocabulary.check(behavior, name)  # raises, unless the vocabulary is open
        if type(value) is float and 0.0 <= value < _INF:  # the usual case, at once
            out[name] = value
            continue
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InvalidRequestError(
                behavior, f"distance {name!r} must be a number, got {value!r}"
            )
        v = float(value)
        if not math.isfinite(v):
            raise InvalidRequestError(
                behavior, f"distance {name!r} is {v!r}; report -1 if it cannot be estimated"
            )
        if v < 0 and v != CANNOT_ESTIMATE:
            raise InvalidRequestError(
                behavior,
                f"distance {name!r} is {v!r}; distances are >= 0, or exactly -1 for"
                " 'cannot estimate'",
            )
        out[name] = v
    return out


def validate_counters(behavior: str, counters: Mapping[str, Counter]) -> dict[str, Counter]:
    """Check a behavior's counters: integer counts >= 0 and valid scales."""
    out: dict[str, Counter] = {}
    for name, c in counters.items():
        if not isinstance(c, Counter):
            raise InvalidRequestError(
                behavior, f"counter {name!r} must be a distarch.Counter, got {c!r}"
            )
        if isinstance(c.count, bool) or not isinstance(c.count, int) or c.count < 0:
            raise InvalidRequestError(
                behavior, f"counter {name!r} has count {c.count!r}; counts are integers >= 0"
            )
        try:
            _check_scale("counter", name, c.scalar, c.res)
        except InvalidRequestError as e:
            raise InvalidRequestError(behavior, str(e).removeprefix("behavior '?': ")) from None
        out[name] = c
    return out


def validate_activation(behavior: str, value: float) -> float:
    """Check a custom activation level: a finite number in [0, 1]."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidRequestError(behavior, f"activation must be a number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise InvalidRequestError(behavior, f"activation must be in [0, 1], got {v!r}")
    return v


def maxima_of(distance_maps: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """The maximum of every variable type over some requests' distances.

    Values of ``-1`` (cannot estimate) are ignored; a type that only ever had
    ``-1`` has no maximum.
    """
    out: dict[str, float] = {}
    for distances in distance_maps:
        for name, v in distances.items():
            if v < 0:
                continue
            old = out.get(name)
            if old is None or v > old:
                out[name] = v
    return out


def merge_maxima(maps: Iterable[Mapping[str, float]]) -> dict[str, float]:
    """Combine the maxima of several mutexes: the maximum per type (the exchange phase)."""
    out: dict[str, float] = {}
    for m in maps:
        for name, v in m.items():
            old = out.get(name)
            if old is None or v > old:
                out[name] = v
    return dict(sorted(out.items()))


def compute_activation(
    distances: Mapping[str, float],
    counters: Mapping[str, Counter],
    maxima: Mapping[str, float],
) -> Activation:
    """Paper eq. (6) as ``semantics.md`` reads it; inputs must be valid.

    ``maxima`` should hold a value for every variable reported with a value >= 0
    (it does when taken over a set of requests that includes this one); a missing
    one is taken as the behavior's own value, as if it had no rival on it.
    """
    # In the order given (requests carry their maps sorted by name); the sums are
    # exact (fsum), so the order cannot change a level.
    ratios: dict[str, float] = {}
    for name, v in distances.items():
        if v < 0:
            continue
        m = maxima.get(name, v)
        ratios[name] = 0.0 if m == 0 else v / m
    terms = {name: c.term for name, c in counters.items()}
    np_ = len(ratios)
    nc = len(terms)
    f = np_ - math.fsum(ratios.values())
    y = math.fsum(terms.values())
    level = 0.0 if np_ + nc == 0 else (f + y) / (np_ + nc)
    # Rounding can put a sum a hair outside [0, 1]; the equation cannot.
    level = min(1.0, max(0.0, level))
    return Activation(level, ratios, terms, f, y, np_, nc)


def activation_level(
    distances: Mapping[str, float],
    counters: Mapping[str, Counter],
    maxima: Mapping[str, float],
) -> float:
    """``compute_activation(distances, counters, maxima).activation``, to the last bit.

    The auction's hot path: the same arithmetic in the same order, without building
    the maps of terms (a :class:`~distarch.auction.Bid` derives those when a record
    or ``why`` asks for them).
    """
    nc = len(counters)
    if nc == 1:
        ((c),) = counters.values()
        y = 1.0 if c.count >= c.res else c.count / c.scalar
    elif nc:
        y = math.fsum([1.0 if c.count >= c.res else c.count / c.scalar for c in counters.values()])
    else:
        y = 0.0
    return level_of(distances, maxima, y, nc)


def level_of(
    distances: Mapping[str, float], maxima: Mapping[str, float], y: float, nc: int
) -> float:
    """Eq. (6) with the counters already summed: ``y`` = the sum of ``nc`` counter terms
    (``fsum``, or the one term itself). A sum of one ratio skips ``fsum``, which
    returns that term unchanged."""
    if len(distances) == 1:
        ((name, v),) = distances.items()
        if v < 0:
            if nc == 0:
                return 0.0
            level = y / nc
        else:
            m = maxima.get(name, v)
            level = (1 - (0.0 if m == 0 else v / m) + y) / (1 + nc)
    else:
        ratios = []
        for name, v in distances.items():
            if v < 0:
                continue
            m = maxima.get(name, v)
            ratios.append(0.0 if m == 0 else v / m)
        np_ = len(ratios)
        if np_ + nc == 0:
            return 0.0
        level = (np_ - (ratios[0] if np_ == 1 else math.fsum(ratios)) + y) / (np_ + nc)
    # Rounding can put a sum a hair outside [0, 1]; the equation cannot. (The sums
    # here are never -0.0, so this is min(1.0, max(0.0, level)) to the bit.)
    return level if 0.0 <= level <= 1.0 else 0.0 if level < 0.0 else 1.0
