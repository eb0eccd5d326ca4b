"""Small behaviors and worlds for the core's tests."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from distarch import Behavior, Counter, CounterSpec, Snapshot


@dataclass
class Scripted(Behavior):
    """A behavior whose distances and failures a test sets, and which records its calls."""

    bname: str
    mutexes: tuple[str, ...] = ("motor",)
    dist: dict[str, float] = field(default_factory=lambda: {"distance_m": 1.0})
    own_counters: dict[str, Counter] = field(default_factory=dict)
    raise_in: str | None = None
    denial_spec: CounterSpec | None = None
    calls: list[tuple[str, int, frozenset[str]]] = field(default_factory=list)
    dist_fn: Callable[[Snapshot], dict[str, float]] | None = None

    def __post_init__(self) -> None:
        Behavior.__init__(self, self.bname)
        self.denial = self.denial_spec

    def _maybe_raise(self, hook: str) -> None:
        if self.raise_in == hook:
            raise RuntimeError(f"boom in {hook}")

    def initialise(self, snap: Snapshot) -> None:
        self.calls.append(("initialise", snap.cycle, frozenset()))

    def terminate(self, snap: Snapshot) -> None:
        self.calls.append(("terminate", snap.cycle, frozenset()))

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        self._maybe_raise("distances")
        return self.dist_fn(snap) if self.dist_fn else self.dist

    def counters(self, snap: Snapshot) -> Mapping[str, Counter]:
        return self.own_counters

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, Any]:
        self.calls.append(("act", snap.cycle, owned))
        self._maybe_raise("act")
        return {m: f"{self.name}@{snap.cycle}" for m in owned}

    def acted(self) -> list[tuple[int, frozenset[str]]]:
        return [(c, o) for h, c, o in self.calls if h == "act"]

    __hash__ = object.__hash__


def snap(cycle: int, **readings: object) -> Snapshot:
    return Snapshot(cycle, cycle * 0.1, readings)


class Flag:
    """A condition a test flips."""

    def __init__(self, value: bool = False) -> None:
        self.value = value

    def __call__(self, s: Snapshot) -> bool:
        return self.value
