"""distarch.progress: a status line redrawn on a terminal, plain lines elsewhere."""

from __future__ import annotations

import io

from distarch.progress import Progress, bar, choose_mode


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def test_the_mode_follows_the_stream_term_and_the_flag() -> None:
    assert choose_mode(FakeTTY(), environ={"TERM": "xterm"}) == "bar"
    assert choose_mode(FakeTTY(), environ={}) == "bar"
    assert choose_mode(FakeTTY(), environ={"TERM": "dumb"}) == "lines"
    assert choose_mode(io.StringIO(), environ={"TERM": "xterm"}) == "lines"
    assert choose_mode(FakeTTY(), enabled=False, environ={}) == "off"
    closed = io.StringIO()
    closed.close()  # isatty() raises ValueError
    assert choose_mode(closed, environ={}) == "lines"


def test_bar_cells() -> None:
    assert bar(0, 10, 10) == "[..........]"
    assert bar(5, 10, 10) == "[#####.....]"
    assert bar(12, 10, 10) == "[##########]"
    assert bar(3, 0, 4) == "[....]"


def test_on_a_terminal_one_line_is_redrawn_in_place() -> None:
    out, clock = FakeTTY(), Clock()
    p = Progress(out, clock=clock, columns=200)
    assert p.mode == "bar"
    p.status("experiment B", "cycle 0/600", "goals met 0/2", done=0, total=600)
    clock.t += 7.3
    p.status("experiment B", "cycle 212/600", "goals met 1/2", done=212, total=600)
    text = out.getvalue()
    assert "\n" not in text
    assert text.count("\r") == 2
    last = text.rsplit("\r", 1)[1]
    assert last == "experiment B  cycle 212/600  goals met 1/2  [#######.............]  7.3 s"
    p.close()
    assert out.getvalue().endswith("\r" + " " * len(last) + "\r")


def test_on_a_terminal_an_event_is_a_line_above_the_status_line() -> None:
    out, clock = FakeTTY(), Clock()
    p = Progress(out, clock=clock, columns=200)
    p.status("experiment A", "cycle 50/900", done=50, total=900)
    p.event("experiment A: visit_blue met at cycle 118")
    p.note("only in logs")
    # The status line is erased, the event written, the status line drawn again.
    screen = _screen(out.getvalue())
    assert screen[0] == "experiment A: visit_blue met at cycle 118"
    assert screen[1].startswith("experiment A  cycle 50/900  [#")
    assert "only in logs" not in out.getvalue()
    p.close()
    assert _screen(out.getvalue()) == ["experiment A: visit_blue met at cycle 118", ""]


def test_a_shorter_line_covers_what_was_left_of_a_longer_one() -> None:
    out, clock = FakeTTY(), Clock()
    p = Progress(out, clock=clock, columns=200)
    p.status("worlds", "a very long field indeed")
    clock.t += 1
    p.status("worlds", "short")
    assert _screen(out.getvalue()) == ["worlds  short  1.0 s"]


def test_the_bar_narrows_then_goes_then_the_line_is_cut_to_the_terminals_width() -> None:
    clock = Clock()
    fields = ("cycle 100/900", "goals met 1/3")
    head = "experiment C  cycle 100/900  goals met 1/3"  # 42 characters, then "  0.0 s"
    for columns, want in (
        (200, f"{head}  [##..................]  0.0 s"),
        (63, f"{head}  [#........]  0.0 s"),  # 62 characters: the bar narrowed
        (59, f"{head}  [.....]  0.0 s"),
        (58, f"{head}  0.0 s"),  # no room for 5 cells: no bar
        (30, head[:29]),
    ):
        out = FakeTTY()
        p = Progress(out, clock=clock, columns=columns)
        p.status("experiment C", *fields, done=100, total=900)
        assert out.getvalue() == "\r" + want, columns
        assert len(want) <= columns - 1


def test_a_stream_with_no_size_is_taken_as_80_columns() -> None:
    out = FakeTTY()  # fileno() raises: no terminal size to ask
    p = Progress(out, clock=Clock())
    p.status("worlds", "x" * 200)
    assert len(out.getvalue().lstrip("\r")) == 79


def test_redraws_are_throttled_by_the_clock() -> None:
    # Steps of 1/64 s and an interval of 8/64 s: exact in binary, no rounding at the edges.
    out, clock = FakeTTY(), Clock()
    p = Progress(out, clock=clock, interval=8 / 64, columns=200)
    for cycle in range(100):  # 100 statuses over 99/64 s: drawn at 0, 8, ... 96/64 s
        p.status("experiment A", f"cycle {cycle}/100", done=cycle, total=100)
        clock.t += 1 / 64
    assert out.getvalue().count("\r") == 13
    assert out.getvalue().rsplit("\r", 1)[1].startswith("experiment A  cycle 96/100")
    # tick() redraws the elapsed time once the interval has passed, not before.
    p.tick()  # 100/64 s: 4/64 since the last draw
    assert out.getvalue().count("\r") == 13
    clock.t += 4 / 64
    p.tick()
    assert out.getvalue().count("\r") == 14
    assert out.getvalue().rsplit("\r", 1)[1].endswith("  1.6 s")  # 104/64 s


def test_elsewhere_plain_lines_only_one_per_event() -> None:
    out, clock = io.StringIO(), Clock()
    p = Progress(out, clock=clock)
    assert p.mode == "lines"
    for cycle in range(300):
        p.status("experiment A", f"cycle {cycle}/300", done=cycle, total=300)
        clock.t += 1.0
        p.tick()
    p.event("experiment A: started")
    p.note("world a-s1-0000 done")
    p.event("experiment A: done")
    p.close()
    assert "\r" not in out.getvalue()
    assert out.getvalue().splitlines() == [
        "experiment A: started",
        "world a-s1-0000 done",
        "experiment A: done",
    ]


def test_off_writes_nothing() -> None:
    out = FakeTTY()
    p = Progress(out, enabled=False)
    p.status("x", "y", done=1, total=2)
    p.event("e")
    p.note("n")
    p.close()
    assert out.getvalue() == ""


def test_a_closed_stream_turns_it_off_without_an_error() -> None:
    out = FakeTTY()
    p = Progress(out, columns=80)
    out.close()
    p.event("nobody reads this")
    p.status("still", "working")
    assert p.mode == "off"


def _screen(text: str) -> list[str]:
    """What a terminal shows after ``text``: ``\\r`` returns to the line's start and
    overwrites, ``\\n`` starts the next line."""
    lines: list[list[str]] = [[]]
    col = 0
    for ch in text:
        if ch == "\n":
            lines.append([])
            col = 0
        elif ch == "\r":
            col = 0
        else:
            row = lines[-1]
            if col < len(row):
                row[col] = ch
            else:
                row.append(ch)
            col += 1
    return ["".join(r).rstrip() for r in lines]
