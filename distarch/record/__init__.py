"""Run records: MCAP files written as a run goes, and what to do with them.

* :class:`RunRecorder` writes one (``distarch run`` does by default);
* :func:`read_record` reads one back, also when it was cut short by a crash;
* :func:`replay` re-runs every recorded auction through the core;
* :func:`why` explains one award; :func:`summarize` gives a run's numbers;
* :func:`plot_run` draws the path and timeline figures (paper Figs. 2-7).

Importing this package imports neither ``mcap`` nor ``matplotlib``; they are
loaded when a record is written, read or drawn.
"""

from __future__ import annotations

from .plot import behavior_colors, plot_path, plot_run, plot_timeline
from .reader import CycleRecord, Record, RecordError, read_record
from .replay import Difference, format_differences, replay
from .schema import FORMAT_VERSION, TOPICS
from .summary import MetGoal, Summary, format_summary, summarize
from .why import why
from .writer import RunRecorder, meta_from_plan, pose_of

__all__ = [
    "FORMAT_VERSION",
    "TOPICS",
    "CycleRecord",
    "Difference",
    "MetGoal",
    "Record",
    "RecordError",
    "RunRecorder",
    "Summary",
    "behavior_colors",
    "format_differences",
    "format_summary",
    "meta_from_plan",
    "plot_path",
    "plot_run",
    "plot_timeline",
    "pose_of",
    "read_record",
    "replay",
    "summarize",
    "why",
]
