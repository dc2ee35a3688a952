"""The figures of a damage-map campaign (issue 15, item 7) from its scenario records.

**Matching.** In each scenario the found damages are matched one-to-one to
the true ones: of all assignments whose pairs lie within
:data:`MATCH_RADIUS` in ``x``, the one with the most pairs, then the least
summed distance (at most 3 found x 2 true: every assignment is tried). A
true damage without a partner is *missed*; a found damage without one is
*false*.

**Figures** (each a rate with its Wilson 95 % interval, :func:`.summary.rate`):

- *calibration*: a true damage lies inside the locations its partner reports
  for it, consistent or split (within half a section of one of them: the
  candidates are the section nodes, and a one-section region covers the node
  nearest its centre); a missed damage is not inside. Goal >= 95 %. Also apart:
  inside the consistent locations alone, and how many candidates each set holds.
- *location*: every true damage of level >= :data:`LOCATED_LEVEL` has a
  partner within :data:`LOCATION_TOLERANCE` (one section when it sits on a
  station's node: within half a section of a station). Goal >= 90 %.
- *level*: every true damage's partner has a level within
  :data:`LEVEL_TOLERANCE` (a missed damage is estimated 0). Goal >= 90 %. Also apart:
  of single damages, of damages in pairs, of those farther than :data:`END_MARGIN`
  from an end; and the found levels whose 95 % interval (``+-`` :data:`LEVEL_Z` sds)
  holds the truth.
- *false damages*: found damages that match no true one, over all found
  damages; and healthy scenarios with any found damage. Goal <= 5 % each.

Also: points found and their agreement with the true panel's prediction,
map failures, CPU time, and the figures apart for noisy and noise-free scenarios.
"""
from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
from scipy import stats

from .spec import BASE_PANEL
from .summary import point_statistics, rate, spread

#: Width of one section: a one-section damage covers the node nearest its centre.
SECTION = 1.0 / BASE_PANEL.sections
#: A found damage is the partner of a true one only this close (twice the location goal).
MATCH_RADIUS = 0.1
#: Issue 15, item 7: damages of this level or more must be located ...
LOCATED_LEVEL = 0.10
#: ... within this (within one section when on a station's node) ...
LOCATION_TOLERANCE = 0.05
STATION_LOCATION_TOLERANCE = SECTION
#: ... and every level within this.
LEVEL_TOLERANCE = 0.03
#: Damages closer than this to a pinned end are counted apart: the bending strain energy
#: (w'')^2 vanishes at the end, so no station's boundary sees the stiffness there (the
#: acceptance runs' level misses of single damages all lay within 0.04 of an end, with
#: sds of 0.03-0.17).
END_MARGIN = 0.05
#: A found level's error inside this many of its sds: its 95 % interval holds the truth.
LEVEL_Z = float(stats.norm.ppf(0.975))
#: Acceptance of issue 15, item 7: (goal, at least?).
ACCEPTANCE = {
    "calibration": (0.95, True), "located": (0.90, True), "level_within": (0.90, True),
    "false_damage_rate": (0.05, False), "healthy_false_alarm_rate": (0.05, False),
}


def match_damages(true_locations, found_locations, radius: float = MATCH_RADIUS) -> dict:
    """``{true index: found index}`` of the best one-to-one matching (see the module notes)."""
    best, best_key = {}, (0, 0.0)
    n_true, n_found = len(true_locations), len(found_locations)
    for size in range(min(n_true, n_found), 0, -1):
        for trues in itertools.combinations(range(n_true), size):
            for founds in itertools.permutations(range(n_found), size):
                distances = [abs(true_locations[t] - found_locations[f])
                             for t, f in zip(trues, founds, strict=True)]
                if max(distances) > radius:
                    continue
                key = (size, -sum(distances))
                if key > best_key:
                    best, best_key = dict(zip(trues, founds, strict=True)), key
        if best:
            return best
    return best


def damage_outcomes(record: dict) -> tuple[list[dict], int]:
    """Per true damage of one scenario: its partner and the criteria; and its false damages."""
    truth = record["truth"]["damages"]
    found = (record.get("map") or {}).get("damages", [])
    stations = record["truth"]["stations"]
    pairs = match_damages([d["location"] for d in truth], [d["location"] for d in found])
    out = []
    for t, damage in enumerate(truth):
        partner = found[pairs[t]] if t in pairs else None
        on_node = any(abs(damage["location"] - s) <= SECTION / 2 for s in stations)
        tolerance = STATION_LOCATION_TOLERANCE if on_node else LOCATION_TOLERANCE
        error = None if partner is None else partner["location"] - damage["location"]
        level = 0.0 if partner is None else partner["level"]
        inside, inside_split = ((False, False) if partner is None else
                                (_covers(partner["consistent_locations"], damage["location"]),
                                 _covers(partner.get("split_locations", ()), damage["location"])))
        out.append({"location": damage["location"], "level": damage["level"],
                    "on_station_node": on_node, "found": partner is not None,
                    "found_location": None if partner is None else partner["location"],
                    "found_level": level,
                    "found_level_std": None if partner is None else partner["level_std"],
                    "location_error": error,
                    "located": error is not None and abs(error) <= tolerance,
                    "level_error": level - damage["level"],
                    "level_within": abs(level - damage["level"]) <= LEVEL_TOLERANCE,
                    "inside_consistent": inside, "inside_reported": inside or inside_split,
                    "alone": len(truth) == 1,
                    "near_end": min(damage["location"], 1.0 - damage["location"]) < END_MARGIN,
                    "noise": record["scenario"]["noise"]})
    return out, len(found) - len(pairs)


def _covers(locations, x: float) -> bool:
    return any(abs(x - c) <= SECTION / 2 for c in locations)


def map_statistics(records: list[dict]) -> dict:
    """The figures of the module notes over ``records``."""
    outcomes, false_found, found = [], 0, []
    healthy = [r for r in records if not r["truth"]["damaged"]]
    for record in records:
        items, false = damage_outcomes(record)
        outcomes += items
        false_found += false
        found += (record.get("map") or {}).get("damages", [])
    large = [o for o in outcomes if o["level"] >= LOCATED_LEVEL]
    errors = [o["location_error"] for o in large if o["location_error"] is not None]
    level_errors = [o["level_error"] for o in outcomes if o["found"]]
    misplaced = sorted(round(o["location"], 3) for o in large if not o["located"])
    return {
        "true_damages": len(outcomes), "healthy": len(healthy),
        "map_failures": sum(1 for r in records if r.get("map_error")),
        "found_true": rate(sum(o["found"] for o in outcomes), len(outcomes)),
        "calibration": rate(sum(o["inside_reported"] for o in outcomes), len(outcomes)),
        "calibration_of_found": rate(sum(o["inside_reported"] for o in outcomes if o["found"]),
                                     sum(o["found"] for o in outcomes)),
        "calibration_consistent_only": rate(sum(o["inside_consistent"] for o in outcomes),
                                            len(outcomes)),
        "consistent_candidates": spread([len(d["consistent_locations"]) for d in found]),
        "reported_candidates": spread([len(set(d["consistent_locations"])
                                           | set(d.get("split_locations", ()))) for d in found]),
        "located": rate(sum(o["located"] for o in large), len(large)),
        "level_within": rate(sum(o["level_within"] for o in outcomes), len(outcomes)),
        "level_within_large": rate(sum(o["level_within"] for o in large), len(large)),
        **{f"level_within_{part}": rate(sum(o["level_within"] for o in chosen), len(chosen))
           for part, chosen in (("alone", [o for o in outcomes if o["alone"]]),
                                ("pairs", [o for o in outcomes if not o["alone"]]),
                                ("inner", [o for o in outcomes if not o["near_end"]]))},
        "level_coverage": rate(sum(abs(o["level_error"]) <= LEVEL_Z * o["found_level_std"]
                                   for o in outcomes if o["found"]),
                               sum(o["found"] for o in outcomes)),
        "false_damage_rate": rate(false_found, len(found)),
        "healthy_false_alarm_rate": rate(
            sum(bool((r.get("map") or {}).get("damages")) for r in healthy), len(healthy)),
        "location_error": spread(errors), "level_error": spread(level_errors),
        "not_located": misplaced, "outcomes": outcomes,
    }


def summarize_map(records: list[dict]) -> dict:
    """Every figure of a plan campaign, overall and by sensor noise; acceptance checks."""
    figures = map_statistics(records)
    cpu = [r["cpu_time"] for r in records]
    noises = sorted({r["scenario"]["noise"] for r in records})
    summary = {
        "kind": "map", "scenarios": len(records), "points": point_statistics(records),
        "map": figures,
        "by_noise": {str(noise): {k: v for k, v in map_statistics(
            [r for r in records if r["scenario"]["noise"] == noise]).items()
            if k != "outcomes"} for noise in noises},
        "cpu_time": {"total": float(sum(cpu)),
                     "per_scenario": float(np.mean(cpu)) if cpu else None},
    }
    summary["acceptance"] = {
        name: {"value": figures[name]["rate"], "low": figures[name]["low"],
               "high": figures[name]["high"], "goal": goal, "at_least": at_least,
               "met": None if figures[name]["rate"] is None else
               (figures[name]["rate"] >= goal if at_least else figures[name]["rate"] <= goal)}
        for name, (goal, at_least) in ACCEPTANCE.items()}
    return summary


def format_map_summary(summary: dict) -> str:
    """The summary as a short text table."""
    def pct(r):
        return "-" if r["rate"] is None else \
            f"{r['rate']:.1%} ({r['hits']}/{r['n']}, 95% {r['low']:.1%}-{r['high']:.1%})"

    p, m = summary["points"], summary["map"]
    lines = [f"{summary['scenarios']} scenarios, CPU {summary['cpu_time']['total']:.0f} s "
             f"({(summary['cpu_time']['per_scenario'] or 0):.1f} s per scenario), "
             f"{m['true_damages']} true damages, {m['healthy']} healthy, "
             f"{m['map_failures']} map failures",
             f"points found                 {pct(p['found'])}",
             f"within 0.1 % of prediction   {pct(p['agree'])}",
             f"true damages found           {pct(m['found_true'])}",
             f"inside reported locations    {pct(m['calibration'])}",
             f"  of those found             {pct(m['calibration_of_found'])}",
             f"  consistent ones alone      {pct(m['calibration_consistent_only'])}",
             f"candidates per damage        {_median(m['consistent_candidates'])} consistent, "
             f"{_median(m['reported_candidates'])} with the split ones (median)",
             f"level >= 10 % located        {pct(m['located'])}",
             f"level within 0.03            {pct(m['level_within'])}",
             f"  of level >= 10 %           {pct(m['level_within_large'])}",
             f"  of single damages          {pct(m['level_within_alone'])}",
             f"  of damages in pairs        {pct(m['level_within_pairs'])}",
             f"{f'  of those > {END_MARGIN:g} from ends':<29}{pct(m['level_within_inner'])}",
             f"level inside its 95 % sd     {pct(m['level_coverage'])}",
             f"false damages (of found)     {pct(m['false_damage_rate'])}",
             f"healthy with a damage        {pct(m['healthy_false_alarm_rate'])}"]
    if m["not_located"]:
        lines.append("not located (level >= 10 %) at x = "
                     + ", ".join(f"{x:g}" for x in m["not_located"]))
    for name, check in summary["acceptance"].items():
        verdict = {True: "met", False: "NOT met", None: "-"}[check["met"]]
        lines.append(f"acceptance {name:<26} {verdict}")
    return "\n".join(lines)


def _median(spread_of: dict) -> str:
    return f"{spread_of['median_abs']:g}" if spread_of["n"] else "-"


def write_map_plots(summary: dict, directory) -> list:
    """``map_found_vs_true.png``: found against true location and level of every true
    damage (missed ones on the axis, in red); returns the files."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outcomes = summary["map"]["outcomes"]
    if not outcomes:
        return []
    found = [o for o in outcomes if o["found"]]
    missed = [o for o in outcomes if not o["found"]]
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.2))
    left.plot([0, 1], [0, 1], color="grey", lw=0.5)
    left.fill_between([0, 1], [-LOCATION_TOLERANCE, 1 - LOCATION_TOLERANCE],
                      [LOCATION_TOLERANCE, 1 + LOCATION_TOLERANCE], color="grey", alpha=0.15,
                      label=f"+-{LOCATION_TOLERANCE:g}")
    good = [o for o in found if o["located"] or o["level"] < LOCATED_LEVEL]
    bad = [o for o in found if not (o["located"] or o["level"] < LOCATED_LEVEL)]
    for items, style, label in ((good, "o", "found"), (bad, "s", "found, not located")):
        if items:
            left.scatter([o["location"] for o in items], [o["found_location"] for o in items],
                         s=12, marker=style, label=label)
    if missed:
        left.scatter([o["location"] for o in missed], [0.0] * len(missed), s=14, color="red",
                     marker="x", label="missed")
    left.set(xlabel="true location x", ylabel="found location x", xlim=(0, 1),
             ylim=(-0.03, 1.03))
    left.legend(fontsize=7)
    top = max(o["level"] for o in outcomes) * 1.1
    right.plot([0, top], [0, top], color="grey", lw=0.5)
    right.fill_between([0, top], [-LEVEL_TOLERANCE, top - LEVEL_TOLERANCE],
                       [LEVEL_TOLERANCE, top + LEVEL_TOLERANCE], color="grey", alpha=0.15,
                       label=f"+-{LEVEL_TOLERANCE:g}")
    if found:
        right.errorbar([o["level"] for o in found], [o["found_level"] for o in found],
                       yerr=[o["found_level_std"] for o in found], fmt="o", ms=3,
                       label="found (+- level std)")
    if missed:
        right.scatter([o["level"] for o in missed], [0.0] * len(missed), s=14, color="red",
                      marker="x", label="missed")
    right.set(xlabel="true level", ylabel="found level")
    right.legend(fontsize=7)
    acceptance = summary["acceptance"]
    fig.suptitle(", ".join(f"{name.replace('_', ' ')} {check['value']:.0%}"
                           for name, check in acceptance.items()
                           if check["value"] is not None and not math.isnan(check["value"])),
                 fontsize=8)
    fig.tight_layout()
    path = Path(directory) / "map_found_vs_true.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
