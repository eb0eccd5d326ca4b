"""Behaviors the runtime tests name in deployment files (as ``module:attribute``)."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Mapping

from distarch import Counter
from distarch.behavior import Snapshot
from distarch.examples.corridor import Corridor, GoTo1D


class Eager(GoTo1D):
    """A go-to whose custom activation grows as it nears its target (not eq. 6)."""

    def activation(
        self,
        distances: Mapping[str, float],
        counters: Mapping[str, Counter],
        maxima: Mapping[str, float],
    ) -> float:
        d = distances.get("distance_m", 0.0)
        return 1.0 / (1.0 + d)


class SlowGoTo(GoTo1D):
    """A go-to that takes ``delay`` seconds to compute its distances in cycles
    ``slow_from`` to ``slow_to`` (a deliberately slow behavior)."""

    def __init__(
        self,
        name: str,
        target: float,
        delay: float = 0.3,
        slow_from: int = 0,
        slow_to: int = -1,
        speed: float = 0.5,
    ) -> None:
        super().__init__(name, target, speed)
        self.delay = delay
        self.slow_from = slow_from
        self.slow_to = slow_to

    def distances(self, snap: Snapshot) -> Mapping[str, float]:
        if self.slow_from <= snap.cycle <= self.slow_to:
            time.sleep(self.delay)  # the fault under test: a behavior too slow for its deadline
        return super().distances(snap)


class WatchedCorridor(Corridor):
    """The corridor stub, noting when an actuator is sent to its safe state."""

    def __init__(self) -> None:
        super().__init__()
        self.safe: list[tuple[str, float]] = []
        self.applied_at: dict[str, float] = {}
        self.motor_safe = asyncio.Event()

    def apply(self, mutex: str, payload: object) -> None:
        super().apply(mutex, payload)
        self.applied_at[mutex] = time.monotonic()

    def idle(self, mutex: str) -> None:
        super().idle(mutex)
        self.safe.append((mutex, time.monotonic()))
        if mutex == "motor":
            self.motor_safe.set()


class StubReached:
    """Condition: the stub actuator of ``mutex`` (bench.stubs) is within ``tol`` of
    ``target``."""

    def __init__(self, mutex: str, target: float, tol: float = 0.05) -> None:
        self.mutex, self.target, self.tol = mutex, target, tol

    def __call__(self, snap: Snapshot) -> bool:
        from bench.stubs import StubReading, device_of

        x = snap.reading(device_of(self.mutex), StubReading).x
        return abs(x - self.target) <= self.tol


class LoggingCorridor(Corridor):
    """The corridor's devices, logging one warning when built (a host's log line)."""

    def __init__(self) -> None:
        super().__init__()
        import logging

        logging.getLogger("distarch.devices").warning("corridor devices built")


class ProcessCorridor(Corridor):
    """The corridor's devices, logging which process built them: its name and whether
    its command line is a ``distarch host`` one (a host started anew, not forked)."""

    def __init__(self) -> None:
        super().__init__()
        import logging
        from pathlib import Path

        comm = Path("/proc/self/comm").read_text().strip()
        anew = b"--host" in Path("/proc/self/cmdline").read_bytes().split(b"\0")
        logging.getLogger("distarch.devices").warning(
            "corridor devices built in %s, %s", comm, "started anew" if anew else "forked"
        )


def _stub_seek() -> type:
    from bench.stubs import StubSeek

    return StubSeek


class ClumsySeek(_stub_seek()):  # type: ignore[misc]
    """A stub seek whose act fails in every ``every``-th cycle (a fault in phase 5)."""

    def __init__(self, name: str, mutex: str, target: float, every: int = 4, **kw: float) -> None:
        super().__init__(name, mutex, target, **kw)
        self.every = every

    def act(self, snap: Snapshot, owned: frozenset[str]) -> Mapping[str, object]:
        if snap.cycle % self.every == 1:
            raise RuntimeError(f"clumsy at cycle {snap.cycle}")
        return super().act(snap, owned)  # type: ignore[no-any-return]
