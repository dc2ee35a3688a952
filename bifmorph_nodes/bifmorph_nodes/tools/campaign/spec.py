"""A campaign's spec: groups of scenarios, explicit or drawn at random, validated.

A spec (YAML or a dict) holds a campaign ``seed``, the ``b_grid`` every
``b`` is taken from, the simulated ``max_time`` allowed per scenario and a
list of ``groups``. A group is either ``random: N`` (N scenarios drawn by
:func:`draw_scenario` within the group's ranges) or ``scenarios: [...]``
(explicit ones). Scenario ``i`` (numbered over the groups in order) is drawn
from the generator seeded by ``(seed, i)``, so a scenario never depends on
how many others there are or where they run. Example:
``bifmorph_nodes/config/campaign_acceptance.yaml``.

Locations are drawn anywhere in (0, 1), not on the section grid (the region
lies inside the panel); a ``station_fraction`` of the damages is centred on
the sensor/actuator node instead, so that the station case, where the method
is meant to be sharp, has enough scenarios of its own.

A group may carry a ``plan`` (issue 15): the path of a ``bifmorph plan``
output file (relative to the spec's directory), or its scheduler entries
inline (``stations``, ``b_values``, ``kinds``, ``tolerances``,
``expected_a``). Its scenarios run that plan (:mod:`.map_scenario`) and are
judged by the damage map; their regions are one section wide and lie
anywhere unless the group says otherwise (``station_fraction``: centred on
one of the plan's stations). A spec's groups either all carry a plan or
none (the two summaries differ).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from ...core.interrogation.plan import plan_legs
from ...core.models.panel import (
    DEFAULT_SECTIONS,
    DamageRegion,
    PanelParameters,
    stiffness_ratio_profile,
)
from ...core.validation import (
    ParameterError,
    require_int,
    require_positive,
    require_range,
    require_real,
)

#: The b grid (issue 14: b in [-4, 4]); steps of 0.5 so that the identifier's
#: per-b cache of healthy quantities is shared by every scenario.
DEFAULT_B_GRID = {"low": -4.0, "high": 4.0, "step": 0.5}
#: b values per scenario (the acceptance campaign uses 2 at h = 0.0005, this default at
#: h = 0.001: 65 min on 2 cores, README, Campaigns).
DEFAULT_B_COUNT = 3
#: Simulated time allowed per scenario: a point takes ~100-300 time units.
DEFAULT_MAX_TIME = 3000.0
#: Sensor noise of the acceptance campaign: 0.1 % of the default design's
#: limit-cycle amplitude (~0.064, NOTES.md), or none.
DEFAULT_NOISE_CHOICES = (0.0, 6.4e-5)
#: Ranges of the random generator (issue 14): 0-2 damages, 1-4 sections, 0-30 %.
DEFAULT_DAMAGE_COUNT = (0, 2)
DEFAULT_WIDTH_SECTIONS = (1, 4)
DEFAULT_LEVEL = (0.0, 0.3)
#: Fraction of the random damages centred on the station node.
DEFAULT_STATION_FRACTION = 0.2
#: Keys of a group of random scenarios, and their defaults.
RANDOM_DEFAULTS = {
    "control_period": 0.0005, "b_count": DEFAULT_B_COUNT,
    "damage_count": list(DEFAULT_DAMAGE_COUNT), "width_sections": list(DEFAULT_WIDTH_SECTIONS),
    "level": list(DEFAULT_LEVEL), "noise": list(DEFAULT_NOISE_CHOICES),
    "station_fraction": DEFAULT_STATION_FRACTION,
}
#: ... and of a group with a plan (issue 15: 0-2 damages of 5-30 %, one section, anywhere).
PLAN_DEFAULTS = {**RANDOM_DEFAULTS, "width_sections": [1, 1], "level": [0.05, 0.3],
                 "station_fraction": 0.0}
#: Entries of an inline plan (the scheduler parameters ``bifmorph plan`` writes).
PLAN_KEYS = ("stations", "b_values", "kinds", "tolerances", "expected_a")
TOP_KEYS = ("seed", "b_grid", "max_time", "groups")
#: Extra cost of a noisy point over a noise-free one, per second of control period
#: (:attr:`Scenario.expected_cost`).
NOISY_POINT_COST = 6000.0
SCENARIO_KEYS = ("control_period", "b_values", "noise", "noise_seed", "damage")
DAMAGE_KEYS = ("location", "width_sections", "level")
#: The panel every scenario damages: the default design (x_s = x_a = 1/2, m = 80).
BASE_PANEL = PanelParameters()


@dataclass(frozen=True)
class Damage:
    """A damaged region: centre ``location``, ``width_sections`` sections of 1/m, ``level``."""

    location: float
    width_sections: int
    level: float

    def region(self, sections: int = DEFAULT_SECTIONS) -> DamageRegion:
        """The core's damage region (raises if it leaves the panel)."""
        return DamageRegion(self.location, self.width_sections / sections, self.level)


@dataclass(frozen=True)
class Scenario:
    """One interrogation: the true damage, the loop, the b design and the noise."""

    index: int
    control_period: float
    b_values: tuple[float, ...]
    noise: float
    noise_seed: int
    damage: tuple[Damage, ...]
    #: The plan's entries (:data:`PLAN_KEYS`; ``b_values`` is the plan's), or None.
    plan: dict | None = None

    def panel(self) -> PanelParameters:
        """The true (damaged) panel."""
        return PanelParameters(damage=tuple(d.region(BASE_PANEL.sections) for d in self.damage))

    @property
    def station_level(self) -> float:
        """Stiffness loss at the sensor/actuator node, ``1 - S_r(x_s)`` (0: not covered)."""
        ratio = stiffness_ratio_profile(np.array([BASE_PANEL.sensor_location]),
                                        self.panel().damage)
        return float(1.0 - ratio[0])

    @property
    def expected_cost(self) -> float:
        """CPU time relative to one noise-free point, to start the dearest first.

        Seed 5151's acceptance campaign: a noise-free point costs ~1.8 CPU-s at
        either h; a noisy one (long dwells, refinement probes) 3x that at
        h = 0.0005 and 7x at h = 0.001.
        """
        per_point = 1.0 + NOISY_POINT_COST * self.control_period if self.noise else 1.0
        return len(self.b_values) * per_point

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign spec; :meth:`scenarios` expands it."""

    seed: int
    b_grid: tuple[float, ...]
    max_time: float
    groups: tuple[dict, ...]
    normalized: dict

    @property
    def digest(self) -> str:
        """sha256 of the normalized spec: a resumed campaign must have the same."""
        text = json.dumps(self.normalized, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def scenarios(self) -> list[Scenario]:
        """Every scenario, numbered over the groups in order."""
        out: list[Scenario] = []
        for group in self.groups:
            if "random" in group:
                out += [draw_scenario(self.seed, len(out) + i, group, self.b_grid)
                        for i in range(group["random"])]
            else:
                out += [_explicit_scenario(len(out) + i, item, group.get("plan"))
                        for i, item in enumerate(group["scenarios"])]
        return out


def load_spec(source) -> CampaignSpec:
    """A spec from a YAML file path or a dict; errors name the key, the value and the rule."""
    base = Path.cwd()
    if not isinstance(source, dict):
        base = Path(source).parent
        source = _read_yaml("campaign spec", source)
    if not isinstance(source, dict):
        raise ParameterError(f"a campaign spec must be a mapping, got {source!r}")
    _require_keys("spec", source, TOP_KEYS)
    seed = require_int("seed", source.get("seed", 0), minimum=0)
    grid = _b_grid(source.get("b_grid", DEFAULT_B_GRID))
    max_time = require_positive("max_time", source.get("max_time", DEFAULT_MAX_TIME))
    groups = source.get("groups")
    if not isinstance(groups, list) or not groups:
        raise ParameterError(f"groups must be a non-empty list of groups, got {groups!r}")
    normalized_groups = tuple(_group(f"groups[{g}]", group, grid, base)
                              for g, group in enumerate(groups))
    if len({"plan" in group for group in normalized_groups}) > 1:
        raise ParameterError("groups must either all carry a plan or none (a plan's "
                             "campaign is summarized by its damage map)")
    normalized = {"seed": seed, "b_grid": list(grid), "max_time": max_time,
                  "groups": list(normalized_groups)}
    return CampaignSpec(seed, grid, max_time, normalized_groups, normalized)


def random_spec(count: int, control_period: float, *, seed: int = 0, **ranges) -> CampaignSpec:
    """A one-group spec of ``count`` random scenarios (``bifmorph campaign run --random``)."""
    group = {"random": count, "control_period": control_period, **ranges}
    return load_spec({"seed": seed, "groups": [group]})


def draw_scenario(seed: int, index: int, group: dict, b_grid) -> Scenario:
    """Scenario ``index`` of a random group, drawn from the generator of ``(seed, index)``."""
    rng = np.random.default_rng([seed, index])
    m = BASE_PANEL.sections
    plan = group.get("plan")
    # the nodes a station_fraction of the damages is centred on
    stations = sorted(set(plan["stations"])) if plan else [BASE_PANEL.sensor_location]
    damage = []
    for _ in range(int(rng.integers(group["damage_count"][0], group["damage_count"][1] + 1))):
        width = int(rng.integers(group["width_sections"][0], group["width_sections"][1] + 1))
        level = float(rng.uniform(*group["level"]))
        if rng.random() < group["station_fraction"]:
            location = stations[int(rng.integers(len(stations)))]
        else:
            half = width / (2 * m)
            location = float(rng.uniform(half, 1.0 - half))
        damage.append(Damage(location, width, level))
    if plan:
        b_values = plan["b_values"]
    else:
        b_values = np.sort(rng.choice(np.array(b_grid), size=group["b_count"], replace=False))
    noise = float(group["noise"][int(rng.integers(len(group["noise"])))])
    return Scenario(index, group["control_period"], tuple(float(b) for b in b_values), noise,
                    int(rng.integers(2 ** 31)), tuple(damage), plan)


# -- validation -----------------------------------------------------------------------------


def _require_keys(where: str, mapping: dict, allowed) -> None:
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise ParameterError(f"{where}: unknown key(s) {unknown}; allowed: {list(allowed)}")


def _b_grid(grid) -> tuple[float, ...]:
    if not isinstance(grid, dict):
        raise ParameterError(f"b_grid must be a mapping with low, high, step, got {grid!r}")
    _require_keys("b_grid", grid, ("low", "high", "step"))
    low = require_real("b_grid.low", grid.get("low", DEFAULT_B_GRID["low"]))
    high = require_real("b_grid.high", grid.get("high", DEFAULT_B_GRID["high"]))
    step = require_positive("b_grid.step", grid.get("step", DEFAULT_B_GRID["step"]))
    count = (high - low) / step
    if high < low or abs(count - round(count)) > 1e-9:
        raise ParameterError(f"b_grid must have high >= low and (high - low) a whole number of "
                             f"steps, got low={low:g}, high={high:g}, step={step:g}")
    # rounded so that a value written in a spec (e.g. -2.5) compares equal
    return tuple(round(low + k * step, 12) for k in range(round(count) + 1))


def _pair(name: str, value, check) -> list:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ParameterError(f"{name} must be [low, high], got {value!r}")
    low, high = check(f"{name}[0]", value[0]), check(f"{name}[1]", value[1])
    if high < low:
        raise ParameterError(f"{name} must have low <= high, got {list(value)!r}")
    return [low, high]


def _period(name: str, value) -> float:
    return require_range(name, value, 0.0, 0.01, low_open=True)


def _read_yaml(what: str, path) -> dict:
    import yaml
    try:
        with open(path) as file:
            return yaml.safe_load(file)
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"{what} {str(path)!r} cannot be read: {error}") from None


def _plan(where: str, plan, base: Path) -> dict:
    """A plan's entries (:data:`PLAN_KEYS`) from a ``bifmorph plan`` file or inline."""
    if isinstance(plan, str):
        path = Path(plan) if Path(plan).is_absolute() else base / plan
        content = _read_yaml(f"{where}.plan", path)
        plan = ((content or {}).get("scheduler") or {}).get("ros__parameters") \
            if isinstance(content, dict) else None
        if not isinstance(plan, dict):
            raise ParameterError(f"{where}.plan: {str(path)!r} has no scheduler.ros__parameters "
                                 "(not a `bifmorph plan` output file)")
        plan = {k: v for k, v in plan.items() if k in PLAN_KEYS}
    if not isinstance(plan, dict) or "b_values" not in plan:
        raise ParameterError(f"{where}.plan must be a `bifmorph plan` file or a mapping with "
                             f"b_values (and {list(PLAN_KEYS[:1] + PLAN_KEYS[2:])}), got {plan!r}")
    _require_keys(f"{where}.plan", plan, PLAN_KEYS)
    out = {key: list(plan.get(key, [])) for key in PLAN_KEYS}
    try:
        plan_legs(**out)  # every entry valid, each leg's b increasing
    except ParameterError as error:
        raise ParameterError(f"{where}.plan: {error}") from None
    return out


def _group(where: str, group, grid, base: Path) -> dict:
    if not isinstance(group, dict) or ("random" in group) == ("scenarios" in group):
        raise ParameterError(f"{where} must be a mapping with either 'random: N' or "
                             f"'scenarios: [...]', got {group!r}")
    plan = _plan(where, group["plan"], base) if "plan" in group else None
    with_plan = {"plan": plan} if plan else {}
    if "scenarios" in group:
        _require_keys(where, group, ("scenarios", "plan"))
        items = group["scenarios"]
        if not isinstance(items, list) or not items:
            raise ParameterError(f"{where}.scenarios must be a non-empty list, got {items!r}")
        return {"scenarios": [_scenario_dict(f"{where}.scenarios[{i}]", item, grid, plan)
                              for i, item in enumerate(items)], **with_plan}
    _require_keys(where, group, ("random", "plan", *RANDOM_DEFAULTS))
    g = {**(PLAN_DEFAULTS if plan else RANDOM_DEFAULTS), **group}
    out = {**with_plan, "random": require_int(f"{where}.random", g["random"], minimum=1),
           "control_period": _period(f"{where}.control_period", g["control_period"]),
           "b_count": require_int(f"{where}.b_count", g["b_count"], minimum=1,
                                  maximum=len(grid)),
           "damage_count": _pair(f"{where}.damage_count", g["damage_count"],
                                 lambda n, v: require_int(n, v, minimum=0, maximum=2)),
           "width_sections": _pair(f"{where}.width_sections", g["width_sections"],
                                   lambda n, v: require_int(n, v, minimum=1, maximum=8)),
           "level": _pair(f"{where}.level", g["level"],
                          lambda n, v: require_range(n, v, 0.0, 0.5)),
           "station_fraction": require_range(f"{where}.station_fraction",
                                             g["station_fraction"], 0.0, 1.0)}
    noise = g["noise"]
    if not isinstance(noise, list) or not noise:
        raise ParameterError(f"{where}.noise must be a non-empty list of standard deviations "
                             f"to choose from, got {noise!r}")
    out["noise"] = [require_positive(f"{where}.noise[{i}]", v, allow_zero=True)
                    for i, v in enumerate(noise)]
    return out


def _scenario_dict(where: str, item, grid, plan: dict | None = None) -> dict:
    if not isinstance(item, dict):
        raise ParameterError(f"{where} must be a mapping, got {item!r}")
    _require_keys(where, item, SCENARIO_KEYS)
    if plan:  # the plan's b values (its own validation)
        if "b_values" in item:
            raise ParameterError(f"{where}.b_values: a scenario of a group with a plan runs "
                                 "the plan's b values; leave it out")
        item = {**item, "b_values": None}
    b_values = item.get("b_values")
    if not plan and (not isinstance(b_values, list) or not b_values):
        raise ParameterError(f"{where}.b_values must be a non-empty list, got {b_values!r}")
    b_out = list(plan["b_values"]) if plan else []
    for i, b in enumerate([] if plan else b_values):
        b = require_real(f"{where}.b_values[{i}]", b)
        if not any(abs(b - v) <= 1e-9 for v in grid) or (b_out and b <= b_out[-1]):
            raise ParameterError(f"{where}.b_values[{i}] must be on the b grid "
                                 f"{grid[0]:g}..{grid[-1]:g} and increasing, got {b:g}")
        b_out.append(min(grid, key=lambda v, b=b: abs(v - b)))
    damage = item.get("damage", [])
    if not isinstance(damage, list) or len(damage) > 2:
        raise ParameterError(f"{where}.damage must be a list of 0-2 regions, got {damage!r}")
    regions = []
    for i, d in enumerate(damage):
        name = f"{where}.damage[{i}]"
        if not isinstance(d, dict) or set(d) != set(DAMAGE_KEYS):
            raise ParameterError(f"{name} must have exactly {list(DAMAGE_KEYS)}, got {d!r}")
        region = {"location": require_range(f"{name}.location", d["location"], 0.0, 1.0,
                                            low_open=True, high_open=True),
                  "width_sections": require_int(f"{name}.width_sections", d["width_sections"],
                                                minimum=1, maximum=8),
                  "level": require_range(f"{name}.level", d["level"], 0.0, 0.5)}
        try:
            Damage(**region).region()
        except ParameterError as error:
            raise ParameterError(f"{name}: {error}") from None
        regions.append(region)
    return {"control_period": _period(f"{where}.control_period",
                                      item.get("control_period", 0.0005)),
            "b_values": b_out,
            "noise": require_positive(f"{where}.noise", item.get("noise", 0.0), allow_zero=True),
            "noise_seed": require_int(f"{where}.noise_seed", item.get("noise_seed", 0),
                                      minimum=0),
            "damage": regions}


def _explicit_scenario(index: int, item: dict, plan: dict | None = None) -> Scenario:
    return Scenario(index, item["control_period"], tuple(item["b_values"]), item["noise"],
                    item["noise_seed"], tuple(Damage(**d) for d in item["damage"]), plan)

