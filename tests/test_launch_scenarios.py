"""Scenario resolution of the launch file, the launcher and the demo, without ros2launch.

The launch file is loaded with stand-ins for the ``launch`` and ``launch_ros``
modules (CI has neither), so that its OpaqueFunction runs for real on a
scenario name: a known one gives every node the defaults and the scenario
file, an unknown one raises before any node is described.
"""
from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path

import pytest

from bifmorph_nodes.core.models.panel import DamageRegion
from bifmorph_nodes.tools.launcher import default_node_set
from bifmorph_nodes.tools.scenarios import (
    UnknownScenarioError,
    installed_config_dir,
    known_scenarios,
    scenario_damage,
    scenario_files,
)

SOURCE = Path(__file__).resolve().parents[1] / "bifmorph_nodes"
LAUNCH_FILE = SOURCE / "launch" / "bifmorph.launch.py"
CONFIG = SOURCE / "config"
#: The scenario files shipped in config/ (independent of the code under test: listed by hand).
SHIPPED = ("healthy", "mid10", "mid20", "multiple", "quarter10")


def test_known_scenarios_are_healthy_and_the_shipped_files():
    assert known_scenarios(CONFIG) == SHIPPED
    assert known_scenarios(installed_config_dir()) == SHIPPED


def test_scenario_files_put_the_defaults_first():
    assert scenario_files("healthy", CONFIG) == [CONFIG / "bifmorph.yaml"]
    assert scenario_files("mid20", CONFIG) == [CONFIG / "bifmorph.yaml",
                                               CONFIG / "scenario_mid20.yaml"]


@pytest.mark.parametrize("bogus", ["bogus", "", "Mid10", "../config/scenario_mid10"])
def test_unknown_scenario_names_the_argument_the_value_and_the_valid_ones(bogus):
    with pytest.raises(UnknownScenarioError) as error:
        scenario_files(bogus, CONFIG, argument="--scenario")
    message = str(error.value)
    assert message.startswith(f"--scenario: unknown scenario {bogus!r}")
    assert "valid: healthy, mid10, mid20, multiple, quarter10" in message


def test_a_new_scenario_file_is_a_valid_scenario(tmp_path):
    (tmp_path / "scenario_edge.yaml").write_text(
        "plant:\n  ros__parameters:\n    damage_locations: [0.1, 0.7]\n"
        "    damage_widths: [0.025, 0.05]\n    damage_levels: [0.3, 0.0]\n")
    assert known_scenarios(tmp_path) == ("healthy", "edge")
    # the level-0 entry is no damage, as in the plant
    assert scenario_damage("edge", tmp_path) == (DamageRegion(0.1, 0.025, 0.3),)


def test_scenario_damage_reads_the_shipped_truth():
    # config/scenario_quarter10.yaml: 10 % over one section (1/80) at x = 1/4
    assert scenario_damage("quarter10", CONFIG) == (DamageRegion(0.25, 1 / 80, 0.1),)
    assert scenario_damage("healthy", CONFIG) == ()
    # config/scenario_multiple.yaml: the paper's multiple case, 20 % at 1/2 + 10 % at 1/4
    assert scenario_damage("multiple", CONFIG) == (DamageRegion(0.5, 1 / 80, 0.2),
                                                   DamageRegion(0.25, 1 / 80, 0.1))


# --- the launch file itself, with stand-ins for launch / launch_ros -----------------------

class _Configuration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _IfCondition(_Recorded):
    def evaluate(self, context):
        return self.args[0].perform(context).lower() == "true"


@pytest.fixture
def launch_file(monkeypatch):
    """The launch file's module, loaded against recording stand-ins."""
    fakes = {
        "launch": {"LaunchDescription": _Recorded},
        "launch.actions": {"DeclareLaunchArgument": _Recorded, "OpaqueFunction": _Recorded},
        "launch.conditions": {"IfCondition": _IfCondition},
        "launch.substitutions": {"LaunchConfiguration": _Configuration},
        "launch_ros": {},
        "launch_ros.actions": {"Node": _Recorded},
    }
    for name, attributes in fakes.items():
        monkeypatch.setitem(sys.modules, name, types.SimpleNamespace(**attributes))
    spec = importlib.util.spec_from_file_location("bifmorph_launch_under_test", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("recorder", ["true", "false"])
@pytest.mark.parametrize("scheduler", ["true", "false"])
def test_launch_file_gives_every_node_the_scenario_file(launch_file, recorder, scheduler):
    nodes = launch_file._nodes({"scenario": "mid10", "recorder": recorder,
                                "scheduler": scheduler})
    assert [n.kwargs["name"] for n in nodes] == list(launch_file.NODE_SET)
    config = installed_config_dir()
    files = [str(config / "bifmorph.yaml"), str(config / "scenario_mid10.yaml")]
    extras = {
        # the plant's sample 0 waits for the recorder when the launch starts one
        "plant": [{"wait_for_recorders": ["recorder" if recorder == "true" else ""]}],
        # the controller answers within the scheduler's lease when the launch starts one
        "controller": [{"wait_for_lease": scheduler == "true"}],
    }
    for node in nodes:
        assert node.kwargs["parameters"][:len(files)] == files
        assert node.kwargs["parameters"][len(files):] == extras.get(node.kwargs["name"], [])


def test_launch_file_stops_on_an_unknown_scenario(launch_file):
    description = launch_file.generate_launch_description()
    opaque = description.args[0][-1]
    with pytest.raises(UnknownScenarioError,
                       match=r"scenario: unknown scenario 'bogus'; "
                             r"valid: healthy, mid10, mid20, multiple, quarter10"):
        opaque.kwargs["function"]({"scenario": "bogus"})


def test_launch_gives_each_node_the_launchers_grace_before_escalating(launch_file):
    """launch's sigterm/sigkill timeouts (default 5 s) are the launcher's ``STOP_GRACE``,
    longer than the 4 s a node's exit alone took at load > 20."""
    from bifmorph_nodes.tools.launcher import STOP_GRACE
    declared = {a.args[0]: a.kwargs.get("default_value")
                for a in launch_file.generate_launch_description().args[0][:-1]}
    assert float(declared["sigterm_timeout"]) == float(declared["sigkill_timeout"]) \
        == STOP_GRACE >= 10.0


def test_launcher_refuses_an_unknown_scenario_before_starting_anything(capsys):
    from bifmorph_nodes.tools import launcher
    with pytest.raises(SystemExit) as exit_:
        launcher.main(["--scenario", "bogus"])
    assert exit_.value.code == 2
    assert "--scenario: unknown scenario 'bogus'; valid: healthy, mid10" in capsys.readouterr().err


@pytest.mark.parametrize("exclude, waits", [
    (None, True),
    (r"/rosout|/parameter_events|.*/plant/shape", True),
    (r"/rosout|/parameter_events|.*/sensor/sample|.*/actuator/command", False),
])
def test_the_plant_waits_only_for_a_recorder_that_records_the_loop(exclude, waits):
    """A recorder told to leave the loop's topics out never subscribes to them: a plant
    waiting for it would wait forever (the end-to-end tests record without samples)."""
    overrides = {} if exclude is None else {"recorder.exclude": exclude}
    plant = next(spec for spec in default_node_set(overrides=overrides)
                 if spec.executable == "plant")
    assert ("wait_for_recorders" in plant.params) == waits


@pytest.mark.parametrize("without, overrides, waits", [
    ((), {}, True),
    (("scheduler",), {}, False),
    ((), {"plant.mode": "real_time"}, False),
    ((), {"controller.wait_for_lease": False}, False),
])
def test_a_lockstep_controller_waits_for_the_schedulers_lease(without, overrides, waits):
    """Without a lease the controller answers every sample from the first and can run
    ahead of the scheduler's first gains (they then take effect late); without a
    scheduler, or in real time, no lease ever comes."""
    controller = next(spec for spec in default_node_set(without=without, overrides=overrides)
                      if spec.executable == "controller")
    assert controller.params.get("wait_for_lease", False) == waits
