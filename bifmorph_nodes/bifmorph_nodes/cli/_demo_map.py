"""The planned multi-station part of ``bifmorph demo``: a damage map of the whole panel.

After the paper's single-station runs, the demo runs a planned interrogation
(``config/plan_demo.yaml``, written by ``bifmorph plan``, or ``--plan FILE``)
of the paper's multiple-damage case and of 10 % at x = 1/4 alone, every node
its own process, and prints each damage the detector's map found (level and
location with their standard deviations, the locations consistent with the
points) beside the truth, with a verdict that says when a true damage was
missed or misplaced and when a found one is false.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..core.validation import ParameterError
from ..tools.scenarios import installed_config_dir, scenario_damage, scenario_file

#: The shipped plan (``bifmorph plan``'s output; its header says the command).
DEMO_PLAN = "plan_demo.yaml"
#: Scenarios of the map part: 10 % at x = 1/4 alone, and the paper's multiple case.
MAP_SCENARIOS = ("quarter10", "multiple")
#: A found damage within this distance of a true one locates it (issue 15 item 7's
#: acceptance: within +-0.05).
LOCATION_MATCH = 0.05
#: Nodes and parameters a plan file may set (what ``bifmorph plan`` writes).
PLAN_NODES = ("plant", "scheduler")
#: Scheduler parameters every plan names (one entry each per point).
PLAN_ENTRIES = ("stations", "b_values", "kinds")


def map_run_name(scenario: str) -> str:
    """The output directory (and summary key) of a scenario's map run."""
    return f"map_{scenario}"


def read_plan(path: Path, *, argument: str = "--plan") -> dict:
    """A plan parameter file as launcher overrides ``{"node.parameter": value}``.

    Raises
    ------
    ParameterError
        For a file that is missing, not YAML, names another node than the plant and
        the scheduler, or lacks the scheduler's ``stations``, ``b_values`` or ``kinds``.
    """
    try:
        content = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"{argument}: cannot read plan {str(path)!r}: {error}") from None
    if not isinstance(content, dict) or set(content) - set(PLAN_NODES):
        raise ParameterError(f"{argument}: {str(path)!r} is not a plan: sections "
                             f"{sorted(content) if isinstance(content, dict) else content!r}"
                             f" (allowed: {', '.join(PLAN_NODES)}, as bifmorph plan writes)")
    overrides = {}
    for node, section in content.items():
        parameters = section.get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(parameters, dict):
            raise ParameterError(f"{argument}: {str(path)!r}: section {node!r} has no "
                                 "ros__parameters mapping (as bifmorph plan writes)")
        overrides.update({f"{node}.{name}": value for name, value in parameters.items()})
    missing = [name for name in PLAN_ENTRIES if f"scheduler.{name}" not in overrides]
    if missing:
        raise ParameterError(f"{argument}: plan {str(path)!r} has no scheduler "
                             f"{', '.join(missing)} (bifmorph plan writes them)")
    return overrides


def default_plan() -> Path:
    """The shipped plan, :data:`DEMO_PLAN` in the installed config directory."""
    return installed_config_dir() / DEMO_PLAN


def map_truths(scenarios) -> dict[str, tuple]:
    """Scenario -> its true damage regions (shipped ``config/scenario_<name>.yaml``)."""
    config = installed_config_dir()
    return {name: scenario_damage(name, config) for name in scenarios}


def truth_overrides(truth) -> dict:
    """Monitor parameters that draw ``truth`` (damage regions) on its damage-map view."""
    if not truth:
        return {}
    return {"monitor.truth_locations": [r.location for r in truth],
            "monitor.truth_levels": [r.level for r in truth]}


def check_scenario(name: str) -> str:
    scenario_file(name, installed_config_dir(), argument="--map-scenario")
    return name


@dataclass(frozen=True)
class Verdict:
    """How one true damage, or one found damage that matches none, came out."""

    truth: dict | None
    found: dict | None
    verdict: str

    def to_dict(self) -> dict:
        return {"truth": self.truth, "found": self.found, "verdict": self.verdict}


def judge(truth: list[dict], damages: list[dict]) -> list[Verdict]:
    """Pair the true damages with the found ones, nearest first, and say how each went.

    A true damage is ``found`` when a found damage lies within :data:`LOCATION_MATCH`,
    ``misplaced`` when the nearest unpaired one lies farther, ``not found`` when none
    is left; a found damage paired with no true one is ``false damage``.
    """
    pairs = sorted(((abs(t["location"] - d["location"]), i, j)
                    for i, t in enumerate(truth) for j, d in enumerate(damages)))
    paired_truth, paired_found, verdicts = {}, set(), {}
    for distance, i, j in pairs:
        if i in paired_truth or j in paired_found:
            continue
        paired_truth[i] = j
        paired_found.add(j)
        verdicts[i] = "found" if distance <= LOCATION_MATCH else "misplaced"
    out = [Verdict(t, damages[paired_truth[i]] if i in paired_truth else None,
                   verdicts.get(i, "not found")) for i, t in enumerate(truth)]
    out += [Verdict(None, d, "false damage") for j, d in enumerate(damages)
            if j not in paired_found]
    return out


def map_entry(result, truth) -> dict:
    """The summary entry of one map run: the session's result, the truth, the verdicts
    (each true damage also says whether its candidate is among the consistent locations)."""
    truth_rows = [{"location": r.location, "width": r.width, "level": r.level} for r in truth]
    damage_map = result.damage_map
    entry = {**result.to_dict(), "truth": truth_rows, "failure": map_run_failure(result)}
    damages = damage_map["damages"] if damage_map and not entry["failure"] else []
    entry["verdicts"] = [v.to_dict() for v in judge(truth_rows, damages)]
    for v in entry["verdicts"]:
        if v["truth"] and v["found"]:
            v["truth_consistent"] = truth_consistent(v["truth"]["location"], v["found"],
                                                     damage_map["locations"])
    return entry


def truth_consistent(location: float, found: dict, candidates) -> bool:
    """Whether the candidate nearest ``location`` is among ``found``'s consistent ones."""
    nearest = min(candidates, key=lambda x: abs(x - location))
    spacing = min((abs(a - b) for a, b in zip(candidates, candidates[1:], strict=False)),
                  default=1.0)
    return any(abs(x - nearest) < spacing / 2 for x in found["consistent_locations"])


def map_run_failure(result) -> str:
    """Why a map run gave no map of every point ('' when it did)."""
    if result.timed_out:
        return "timed out"
    if result.phase != "done":
        return f"the plan ended '{result.phase}' after {len(result.points)} points"
    if result.damage_map is None:
        return "the detector published no damage map"
    if result.map_failure:
        return f"the damage map failed: {result.map_failure}"
    if not result.mapped:
        return "the damage map does not cover every point"
    return ""


def _pm(value: float, sd: float, digits: int = 3) -> str:
    if not math.isfinite(value):
        return "-"
    return f"{value:.{digits}f}±{sd:.{digits}f}" if math.isfinite(sd) else f"{value:.{digits}f}"


def _consistent(locations) -> str:
    if not locations:
        return "-"
    low, high = min(locations), max(locations)
    return f"{low:.3f}" if len(locations) == 1 else f"{low:.3f}..{high:.3f} ({len(locations)})"


def format_maps(summary: dict) -> str:
    """The map part's table: every true and found damage, with the verdict."""
    plan = summary["plan"]
    lines = ["", f"Damage maps (planned interrogation {plan['file']}: {plan['points']} points "
             f"at stations {', '.join(f'{x:g}' for x in plan['stations'])})", "",
             f"{'scenario':<10} {'truth':<13} {'found level':<13} {'location':<13} "
             f"{'consistent locations':<22} verdict"]
    for entry in summary["maps"].values():
        scenario = entry["scenario"]
        if entry["failure"]:
            lines.append(f"{scenario:<10} FAILED: {entry['failure']}")
            continue
        for v in entry["verdicts"]:
            t, d = v["truth"], v["found"]
            truth = f"{t['level']:.0%} at {t['location']:g}" if t else "none"
            level = _pm(d["level"], d["level_std"]) if d else "-"
            location = _pm(d["location"], d["location_std"]) if d else "-"
            consistent = _consistent(d["consistent_locations"]) if d else "-"
            verdict = v["verdict"]
            if t and d and verdict != "not found":
                verdict += (f" (dx {d['location'] - t['location']:+.3f}, "
                            f"dlevel {d['level'] - t['level']:+.3f})")
                if not v["truth_consistent"]:
                    verdict += "; truth outside the consistent locations"
            lines.append(f"{scenario:<10} {truth:<13} {level:<13} {location:<13} "
                         f"{consistent:<22} {verdict}")
        if not entry["verdicts"]:
            lines.append(f"{scenario:<10} {'none':<13} {'-':<13} {'-':<13} {'-':<22} "
                         "no damage found: right")
        m = entry["damage_map"]
        regions = ", ".join(f"[{a:.3f}, {b:.3f}]" for a, b in m["identifiable_regions"])
        confidence = "; LOW CONFIDENCE (see the summary in summary.json)" \
            if m["low_confidence"] else ""
        lines.append(f"{'':<10} map of {m['points_used']} points, run {entry['wall_time']:.0f} s"
                     f"; identifiable x in {regions or 'nowhere'}{confidence}")
    return "\n".join(lines)
