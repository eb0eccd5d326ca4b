"""The evaluation's figures: one family's records summed up, and the printed table.

Apart from :mod:`sim.evaluate` (which runs the worlds and judges each) so that the
figures a table shows can be read, and tested, on their own.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from typing import Any

__all__ = ["summarize", "table"]


def _pct(xs: Sequence[bool]) -> str:
    if not xs:
        return "-"
    return f"{100.0 * sum(xs) / len(xs):.1f} % ({sum(xs)}/{len(xs)})"


def summarize(records: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The figures of one family's records."""
    js = [r["judged"] for r in records]
    outs = [r["outcome"] for r in records]
    ratios = sorted(j["path_ratio"] for j in js if j["path_ratio"] is not None)
    geo = sorted(j["path_ratio_geo"] for j in js if j["path_ratio_geo"] is not None)
    strict = sorted(j["path_ratio_strict"] for j in js if j["path_ratio_strict"] is not None)
    sus = [o["sustained"] for o in outs]
    allsw = [o["switches"] for o in outs]
    s: dict[str, Any] = {
        "worlds": len(records),
        "completion": [j["completed"] for j in js],
        "closer_first": [j["closer_first"] for j in js if j["closer_first"] is not None],
        "order_agrees": [j["order_agrees"] for j in js],
        "sustained_median": statistics.median(sus) if sus else None,
        "sustained_max": max(sus, default=None),
        "sustained_over_3": sum(x > 3 for x in sus),
        "switches_median": statistics.median(allsw) if allsw else None,
        "switches_max": max(allsw, default=None),
        "path_median": statistics.median(ratios) if ratios else None,
        "path_p90": ratios[int(0.9 * (len(ratios) - 1))] if ratios else None,
        "path_geo_median": statistics.median(geo) if geo else None,
        "path_strict_median": statistics.median(strict) if strict else None,
        "wall_s": sum(o["wall_s"] for o in outs),
    }
    if records and records[0]["family"] == "B":
        s["critical_claim"] = [j["critical_claim"] for j in js]
    if records and records[0]["family"] == "C":
        s["discovered_first"] = [j["discovered_first"] for j in js
                                 if j["discovered_first"] is not None]
    return s


def table(by_family: dict[str, list[dict[str, Any]]], seed: int) -> str:
    """The printed table: one row per family."""
    head = ("| family | worlds | completed | closer first (clear cases) | order as the oracle "
            "| B: critical first, started in time | C: discovered goal first (in range) "
            "| sustained switches: median / max / > 3 | all switches: median / max "
            "| path / straight-line tour: median (p90) | path / shortest tour | path / strict "
            "bound | wall time |")
    lines = [f"seed set {seed}", "", head, "|" + " --- |" * 13]
    for fam, recs in by_family.items():
        s = summarize(recs)

        def f(x: float | None, nd: int = 2) -> str:
            return "-" if x is None else f"{x:.{nd}f}"

        lines.append(
            f"| {fam} | {s['worlds']} | {_pct(s['completion'])} | {_pct(s['closer_first'])} "
            f"| {_pct(s['order_agrees'])} | {_pct(s.get('critical_claim', []))} "
            f"| {_pct(s.get('discovered_first', []))} "
            f"| {f(s['sustained_median'], 1)} / {s['sustained_max']} / {s['sustained_over_3']} "
            f"| {f(s['switches_median'], 1)} / {s['switches_max']} "
            f"| {f(s['path_median'])} ({f(s['path_p90'])}) | {f(s['path_geo_median'])} "
            f"| {f(s['path_strict_median'])} "
            f"| {s['wall_s']:.1f} s |")
    return "\n".join(lines)
