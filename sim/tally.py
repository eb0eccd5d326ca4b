"""What ``python -m sim.evaluate`` tells of its progress (:mod:`distarch.progress`): on
a terminal a status line (worlds done, per family, completed), elsewhere a line per
world done and per family done. It reads the worlds' records (:mod:`sim.evaluate`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from distarch.progress import Progress

__all__ = ["Tally"]


class Tally:
    """The worlds done, told to ``progress`` (none: nothing is told)."""

    def __init__(self, progress: Progress | None, families: Sequence[str], worlds: int) -> None:
        self.progress, self.families, self.worlds = progress, families, worlds
        self.total = len(families) * worlds
        self.done: dict[str, int] = dict.fromkeys(families, 0)
        self.completed_in: dict[str, int] = dict.fromkeys(families, 0)
        self.completed = 0

    def _status(self) -> None:
        if self.progress is None:
            return
        n = sum(self.done.values())
        per = "  ".join(f"{f} {self.done[f]}/{self.worlds}" for f in self.families)
        self.progress.status(
            "worlds",
            f"{n}/{self.total}",
            per,
            f"completed {self.completed}/{n}",
            done=n,
            total=self.total,
        )

    def start(self, seed: int, jobs: int) -> None:
        if self.progress is not None:
            self.progress.event(
                f"evaluating {self.total} worlds ({', '.join(self.families)}:"
                f" {self.worlds} each, seed set {seed}) on {jobs} processes"
            )
            self._status()

    def tick(self) -> None:
        if self.progress is not None:
            self.progress.tick()

    def world(self, rec: dict[str, Any]) -> None:
        fam, out = rec["family"], rec["outcome"]
        self.done[fam] += 1
        ok = bool(rec["judged"]["completed"])
        self.completed += ok
        self.completed_in[fam] += ok
        if self.progress is None:
            return
        n = sum(self.done.values())
        met = len(out["order"])
        want = max(met, len(rec["expect"]["order"]))
        self.progress.note(
            f"world {rec['name']}: {'completed' if out['finished'] else 'NOT completed'},"
            f" goals met {met}/{want} ({' > '.join(out['order']) or 'none'}),"
            f" t={out['sim_s']:.1f} s simulated, {out['wall_s']:.1f} s;"
            f" {fam} {self.done[fam]}/{self.worlds}, {n}/{self.total} done,"
            f" {self.completed} completed"
        )
        if self.done[fam] == self.worlds:
            self.progress.event(
                f"family {fam}: {self.worlds} worlds done, {self.completed_in[fam]} completed"
            )
        self._status()
