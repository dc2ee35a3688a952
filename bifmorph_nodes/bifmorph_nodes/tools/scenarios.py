"""Damage scenarios of the node set: which exist, their parameter files, their truth.

A scenario is ``healthy`` (the defaults ``config/bifmorph.yaml`` alone) or a
``config/scenario_<name>.yaml`` laid over them. The launch file, the
launcher and ``bifmorph demo`` resolve names here, so that an unknown name
stops every one of them with the same message and the list of valid names
(instead of ros2launch's warning "Parameter file path is not a file" and a
healthy run). Pure Python: no rclpy, no launch packages.
"""
from __future__ import annotations

from pathlib import Path

import yaml

from ..core.models.panel import DamageRegion
from ..core.validation import ParameterError

#: The scenario without a scenario file.
HEALTHY = "healthy"
#: Defaults every node reads first.
DEFAULTS_FILE = "bifmorph.yaml"
#: ``config/scenario_<name>.yaml`` holds scenario ``<name>``.
SCENARIO_PREFIX = "scenario_"


class UnknownScenarioError(ParameterError):
    """A scenario name with no ``config/scenario_<name>.yaml``."""


def installed_config_dir() -> Path:
    """``share/bifmorph_nodes/config`` of the installed package (through the ament index)."""
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory("bifmorph_nodes")) / "config"


def known_scenarios(config_dir: Path) -> tuple[str, ...]:
    """``healthy`` and every ``scenario_<name>.yaml`` of ``config_dir``, sorted."""
    names = sorted(p.stem.removeprefix(SCENARIO_PREFIX)
                   for p in Path(config_dir).glob(f"{SCENARIO_PREFIX}*.yaml"))
    return (HEALTHY, *names)


def scenario_file(scenario: str, config_dir: Path, *, argument: str = "scenario"
                  ) -> Path | None:
    """The scenario's file in ``config_dir``, None for ``healthy``.

    Raises
    ------
    UnknownScenarioError
        For a name without a file; the message names ``argument`` (the
        flag or launch argument that carried it), the value and the valid names.
    """
    if scenario == HEALTHY:
        return None
    path = Path(config_dir) / f"{SCENARIO_PREFIX}{scenario}.yaml"
    if not path.is_file():
        raise UnknownScenarioError(
            f"{argument}: unknown scenario {scenario!r}; valid: "
            f"{', '.join(known_scenarios(config_dir))} (files {SCENARIO_PREFIX}<name>.yaml "
            f"in {config_dir})")
    return path


def scenario_files(scenario: str, config_dir: Path, *, argument: str = "scenario"
                   ) -> list[Path]:
    """Parameter files of ``scenario``, in the order they apply: defaults, then scenario.

    Raises
    ------
    UnknownScenarioError
        See :func:`scenario_file`.
    """
    extra = scenario_file(scenario, config_dir, argument=argument)
    return [Path(config_dir) / DEFAULTS_FILE, *([extra] if extra else [])]


def scenario_damage(scenario: str, config_dir: Path, *, argument: str = "scenario"
                    ) -> tuple[DamageRegion, ...]:
    """The damage the scenario gives the plant (its ``damage_*`` lists; none if healthy).

    Raises
    ------
    UnknownScenarioError
        See :func:`scenario_file`.
    ParameterError
        For lists of different lengths or a region the core rejects.
    """
    path = scenario_file(scenario, config_dir, argument=argument)
    if path is None:
        return ()
    from ..nodes.plant import damage_from_lists
    plant = (yaml.safe_load(path.read_text()) or {}).get("plant", {}).get("ros__parameters", {})
    try:
        return damage_from_lists(*(plant.get(f"damage_{name}", [])
                                   for name in ("locations", "widths", "levels")))
    except ParameterError as error:
        raise ParameterError(f"{path}: {error}") from None
