"""The figures of a campaign (issue 14, items 8 and 9) from its scenario records.

Points: how many of the asked ``b`` gave a point; against the sampled-loop
prediction of the true panel, the bias of the relative error, the coverage
of the 95 % intervals and the share within 0.1 %. Estimates: detection rate
(damaged), false-alarm rate (healthy), location and level errors, with
damage covering the sensor/actuator node (the station) apart; the hit/miss
POD of :mod:`.pod` on the level (at the station: the stiffness loss of the
station node). Rates carry a Wilson 95 % interval.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

from ...core.validation import ConvergenceError
from .pod import fit_pod

#: Acceptance of issue 14, item 9: (figure, goal, at least?).
ACCEPTANCE = {
    "points_found": (0.995, True), "points_agree": (0.99, True),
    "interval_coverage": (0.93, True), "false_alarm_rate": (0.05, False),
    "station_detection_rate": (0.99, True), "station_level_within": (0.99, True),
}
#: The station's level must be found within this (issue 14, item 9).
STATION_LEVEL_TOLERANCE = 0.02


def rate(hits: int, n: int) -> dict:
    """``hits / n`` with its Wilson 95 % score interval (None when n = 0)."""
    if n == 0:
        return {"rate": None, "n": 0, "hits": 0, "low": None, "high": None}
    z = stats.norm.ppf(0.975)
    p = hits / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return {"rate": p, "n": n, "hits": hits, "low": max(0.0, centre - half),
            "high": min(1.0, centre + half)}


def point_statistics(records: list[dict]) -> dict:
    """Points found, and their errors against the prediction."""
    asked = sum(len(r["scenario"]["b_values"]) for r in records)
    points = [p for r in records for p in r["points"]]
    judged = [p for p in points if p.get("predicted") is not None]
    errors = np.array([p["relative_error"] for p in judged])
    out = {"asked": asked, "found": rate(len(points), asked),
           "unpredicted": len(points) - len(judged),
           # b values whose loop first crosses in a stiff mode (judged on the flutter mode's)
           "stiff_first": sum(1 for r in records for c in r.get("stiff_crossing", ()) if c),
           "coverage": rate(sum(p["covered"] for p in judged), len(judged)),
           "agree": rate(sum(p["agrees"] for p in judged), len(judged)),
           "confirmed": rate(sum(bool(p["confirmed"]) for p in points), len(points))}
    if errors.size:
        out.update(bias=float(errors.mean()),
                   bias_sem=float(errors.std(ddof=1) / math.sqrt(errors.size))
                   if errors.size > 1 else None,
                   median_error=float(np.median(errors)),
                   max_abs_error=float(np.abs(errors).max()))
    return out


def estimate_statistics(records: list[dict]) -> dict:
    """Detection, false alarms, and location/level errors."""
    def detected(r):
        return bool(r["estimate"] and r["estimate"]["detected"])

    damaged = [r for r in records if r["truth"]["damaged"]]
    healthy = [r for r in records if not r["truth"]["damaged"]]
    station = [r for r in damaged if r["truth"]["station_level"] > 0]
    off_station = [r for r in damaged if r["truth"]["station_level"] == 0]
    found = [r["estimate"] for r in damaged if detected(r)]
    station_errors = [r["estimate"]["station_level_error"] for r in station
                      if r["estimate"] and "station_level_error" in r["estimate"]]
    out = {"damaged": len(damaged), "healthy": len(healthy), "station": len(station),
           "estimate_failures": sum(1 for r in records if r["estimate_error"]),
           "detection_rate": rate(sum(map(detected, damaged)), len(damaged)),
           "false_alarm_rate": rate(sum(map(detected, healthy)), len(healthy)),
           "station_detection_rate": rate(sum(map(detected, station)), len(station)),
           "off_station_detection_rate": rate(sum(map(detected, off_station)),
                                              len(off_station)),
           "station_level_within": rate(
               sum(abs(e) <= STATION_LEVEL_TOLERANCE for e in station_errors), len(station)),
           "station_level_error": spread(station_errors),
           "location_error": spread([e["location_error"] for e in found]),
           "level_error": spread([e["level_error"] for e in found])}
    return out


def spread(values) -> dict:
    """Count, mean, median, 95th percentile and largest of ``|values|`` (``{"n": 0}``: none)."""
    v = np.asarray(values, dtype=float)
    if not v.size:
        return {"n": 0}
    return {"n": int(v.size), "mean": float(v.mean()), "median_abs": float(np.median(abs(v))),
            "p95_abs": float(np.quantile(abs(v), 0.95)), "max_abs": float(abs(v).max())}


def pod_statistics(records: list[dict], *, link: str = "logit", scale: str = "linear") -> dict:
    """POD fits: at the station (size: the station node's loss) and over every damaged one."""
    groups = {
        "station": [(r["truth"]["station_level"], r) for r in records
                    if r["truth"]["station_level"] > 0],
        "all_damaged": [(r["truth"]["max_level"], r) for r in records if r["truth"]["damaged"]],
    }
    out = {}
    for name, items in groups.items():
        sizes = [s for s, _ in items]
        hits = [bool(r["estimate"] and r["estimate"]["detected"]) for _, r in items]
        try:
            fit = fit_pod(sizes, hits, link=link, scale=scale).to_dict()
        except ConvergenceError as error:
            fit = {"status": "failed", "message": str(error)}
        out[name] = {**fit, "sizes": sizes, "hits": hits}
    return out


def summarize(records: list[dict], *, link: str = "logit", scale: str = "linear") -> dict:
    """Every figure of the campaign, overall and per control period; acceptance checks.

    A campaign with a plan (records with a ``map``) has the damage map's figures
    instead (:func:`.map_summary.summarize_map`).
    """
    if records and all("map" in r for r in records):
        from .map_summary import summarize_map
        return summarize_map(records)
    periods = sorted({r["scenario"]["control_period"] for r in records})
    cpu = [r["cpu_time"] for r in records]
    summary = {
        "scenarios": len(records),
        "points": point_statistics(records),
        "estimates": estimate_statistics(records),
        "pod": pod_statistics(records, link=link, scale=scale),
        "cpu_time": {"total": float(sum(cpu)), "per_scenario": float(np.mean(cpu)) if cpu
                     else None},
        "by_period": {str(h): {
            "scenarios": sum(r["scenario"]["control_period"] == h for r in records),
            "points": point_statistics([r for r in records
                                        if r["scenario"]["control_period"] == h]),
            "cpu_per_scenario": float(np.mean([r["cpu_time"] for r in records
                                               if r["scenario"]["control_period"] == h]))}
            for h in periods},
    }
    figures = {"points_found": summary["points"]["found"]["rate"],
               "points_agree": summary["points"]["agree"]["rate"],
               "interval_coverage": summary["points"]["coverage"]["rate"],
               **{k: summary["estimates"][k]["rate"] for k in
                  ("false_alarm_rate", "station_detection_rate", "station_level_within")}}
    summary["acceptance"] = {
        name: {"value": figures[name], "goal": goal, "at_least": at_least,
               "met": None if figures[name] is None else
               (figures[name] >= goal if at_least else figures[name] <= goal)}
        for name, (goal, at_least) in ACCEPTANCE.items()}
    return summary


def format_summary(summary: dict) -> str:
    """The summary as a short text table."""
    if summary.get("kind") == "map":
        from .map_summary import format_map_summary
        return format_map_summary(summary)

    def pct(r):
        return "-" if r["rate"] is None else \
            f"{r['rate']:.1%} ({r['hits']}/{r['n']}, 95% {r['low']:.1%}-{r['high']:.1%})"

    p, e = summary["points"], summary["estimates"]
    lines = [f"{summary['scenarios']} scenarios, CPU {summary['cpu_time']['total']:.0f} s "
             f"({(summary['cpu_time']['per_scenario'] or 0):.1f} s per scenario)",
             f"points found          {pct(p['found'])}",
             f"within 0.1 % of pred. {pct(p['agree'])}",
             f"95 % interval covers  {pct(p['coverage'])}",
             f"bias vs prediction    {p.get('bias', math.nan):+.4%}",
             f"stiff first crossing  {p.get('stiff_first', 0)} b values (judged on the "
             f"flutter mode)",
             f"detection (damaged)   {pct(e['detection_rate'])}",
             f"  at the station      {pct(e['station_detection_rate'])}",
             f"  elsewhere           {pct(e['off_station_detection_rate'])}",
             f"false alarms          {pct(e['false_alarm_rate'])}",
             f"station level +-0.02  {pct(e['station_level_within'])}"]
    for name, fit in summary["pod"].items():
        lines.append(f"POD {name:<17} {fit.get('message', fit.get('status'))}")
    for name, check in summary["acceptance"].items():
        verdict = {True: "met", False: "NOT met", None: "-"}[check["met"]]
        lines.append(f"acceptance {name:<24} {verdict}")
    return "\n".join(lines)
