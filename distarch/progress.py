"""Progress of long commands (``distarch experiments``, ``python -m sim.evaluate``).

On a terminal, one status line redrawn in place (``\\r``, at most :attr:`Progress.interval`
apart), e.g. ``experiment B  cycle 200/900  goals met 1/2  [####................]  3.2 s``,
with the work's milestones printed as lines above it. Anywhere else (a pipe, a CI log,
``TERM=dumb``) plain lines only, one per milestone and per unit done, never a carriage
return, so that a log reads top to bottom. The bar uses no colour or other escape
sequence, so ``NO_COLOR`` is honoured as it stands. Not part of the core: it writes to
a stream. The commands write it on standard error, leaving standard output to what
they print for other programs (tables, results).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from types import TracebackType
from typing import Literal, TextIO

__all__ = ["BAR_WIDTH", "Mode", "Progress", "bar", "choose_mode"]

Mode = Literal["bar", "lines", "off"]


def choose_mode(
    stream: TextIO, *, enabled: bool = True, environ: Mapping[str, str] | None = None
) -> Mode:
    """``"bar"`` on a terminal (not ``TERM=dumb``), ``"lines"`` elsewhere, ``"off"``
    when not ``enabled`` (``--no-progress``)."""
    if not enabled:
        return "off"
    env = os.environ if environ is None else environ
    try:
        tty = stream.isatty()
    except (AttributeError, ValueError, OSError):  # closed, or not a file
        tty = False
    return "bar" if tty and env.get("TERM", "") != "dumb" else "lines"


#: The bar's cells, on a terminal wide enough.
BAR_WIDTH = 20


def bar(done: int, total: int, width: int = BAR_WIDTH) -> str:
    """``[#####...............]``: ``done`` of ``total`` as ``width`` cells."""
    n = 0 if total <= 0 else max(0, min(width, done * width // total))
    return "[" + "#" * n + "." * (width - n) + "]"


class Progress:
    """A status line on a terminal, plain lines elsewhere (see the module).

    ``status`` says where the work is (drawn on a terminal only, throttled);
    ``event`` prints a milestone (in both modes); ``note`` a line for logs only
    (a unit done, which the status line shows on a terminal). ``clock`` and
    ``columns`` are for tests.
    """

    def __init__(
        self,
        stream: TextIO,
        *,
        enabled: bool = True,
        mode: Mode | None = None,
        clock: Callable[[], float] = time.monotonic,
        interval: float = 0.1,
        columns: int | None = None,
    ) -> None:
        self.stream = stream
        self.mode: Mode = mode if mode is not None else choose_mode(stream, enabled=enabled)
        self.clock = clock
        self.interval = interval
        self._columns = columns
        self._label = ""
        self._since = clock()
        self._fields: tuple[str, ...] = ()
        self._fraction: tuple[int, int] | None = None
        self._drawn = 0  # the width of the status line on the screen (0: none)
        self._last: float | None = None  # when it was last drawn

    # -- what the commands call ---------------------------------------------------------

    def status(
        self, label: str, *fields: str, done: int | None = None, total: int | None = None
    ) -> None:
        """The work is at ``label`` (a unit: ``experiment B``), ``fields`` (``cycle
        200/900``), ``done`` of ``total`` (the bar). Elapsed time counts from the
        first status of this label."""
        if label != self._label:
            self._label, self._since = label, self.clock()
        self._fields = fields
        self._fraction = None if done is None or total is None else (done, total)
        self.tick()

    def tick(self) -> None:
        """Redraw the status line (its elapsed time) if :attr:`interval` has passed."""
        if self.mode != "bar" or not self._label:
            return
        now = self.clock()
        if self._last is not None and now - self._last < self.interval:
            return
        self._draw(now)

    def event(self, text: str) -> None:
        """A milestone (an experiment started, a goal met): a line in either mode."""
        if self.mode == "off":
            return
        self._erase()
        self._write(text + "\n")
        if self.mode == "bar" and self._label:
            self._draw(self.clock())

    def note(self, text: str) -> None:
        """A line for logs only (a unit done): on a terminal the status line says it."""
        if self.mode == "lines":
            self._write(text + "\n")

    def close(self) -> None:
        """Take the status line off the screen (what was printed above it stays)."""
        self._erase()
        self._label = ""

    def elapsed(self) -> float:
        """Seconds since the current label's first status."""
        return self.clock() - self._since

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # -- drawing --------------------------------------------------------------------------

    def line(self, now: float | None = None) -> str:
        """The status line as drawn (no ``\\r``), cut to the terminal's width: the bar
        narrows first (to 5 cells, then goes), then the line's end is cut."""
        room = max(10, self._width() - 1)
        t = (self.clock() if now is None else now) - self._since
        head = "  ".join(p for p in (self._label, *self._fields) if p)
        tail = f"{t:.1f} s"
        if self._fraction is not None:
            cells = min(BAR_WIDTH, room - len(head) - len(tail) - 6)  # 2 gaps, 2 brackets
            if cells >= 5:
                return f"{head}  {bar(*self._fraction, cells)}  {tail}"
        return f"{head}  {tail}"[:room]

    def _width(self) -> int:
        if self._columns is not None:
            return self._columns
        try:
            columns = os.get_terminal_size(self.stream.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
        return columns if columns > 0 else 80  # a pseudo-terminal may say 0

    def _draw(self, now: float) -> None:
        text = self.line(now)
        pad = " " * max(0, self._drawn - len(text))  # what is left of a longer line
        self._write("\r" + text + pad)
        self._drawn, self._last = len(text), now

    def _erase(self) -> None:
        if self._drawn:
            self._write("\r" + " " * self._drawn + "\r")
            self._drawn = 0
            self._last = None  # the next status draws at once

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # the stream went away: the work goes on, silent
            self.mode = "off"
            self._drawn = 0
