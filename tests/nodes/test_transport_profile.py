"""The Fast DDS profile the nodes bring (``config/fastdds.xml``, ros/node_main.py).

Its effect, a stalled recorder that gets the run's end back before the loop's
writers go, is tested end to end in tests/test_clock_and_start.py; here: the
file is what Fast DDS reads, and a user's own file wins.
"""
from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pytest

from bifmorph_nodes.ros import node_main
from bifmorph_nodes.tools.launcher import config_path

NAMESPACE = {"fastdds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


@pytest.fixture
def no_profile_file(monkeypatch):
    for name in node_main.PROFILES_FILE_ENV:
        # set first, so monkeypatch records it and its teardown also removes what
        # use_package_transport_profile sets
        monkeypatch.setenv(name, "")
        monkeypatch.delenv(name)


def test_the_installed_profile_sets_a_default_writer_heartbeat_well_under_fast_dds_3_s():
    root = ElementTree.parse(config_path("fastdds.xml")).getroot()
    writers = root.findall("fastdds:data_writer", NAMESPACE)
    assert [w.get("is_default_profile") for w in writers] == ["true"]
    period = writers[0].find("fastdds:times/fastdds:heartbeatPeriod", NAMESPACE)
    seconds = int(period.find("fastdds:sec", NAMESPACE).text) + \
        int(period.find("fastdds:nanosec", NAMESPACE).text) * 1e-9
    # the repair has to fit in the time a stopping node waits for its readers, several times
    assert 0 < seconds <= node_main.ACKNOWLEDGE_TIMEOUT / 5


def test_a_node_loads_the_package_profile_when_the_user_names_none(no_profile_file, monkeypatch):
    node_main.use_package_transport_profile()
    assert node_main.os.environ[node_main.PROFILES_FILE_ENV[0]] == str(config_path("fastdds.xml"))


@pytest.mark.parametrize("variable", node_main.PROFILES_FILE_ENV)
def test_a_users_own_profile_file_wins(no_profile_file, monkeypatch, tmp_path, variable):
    own = tmp_path / "mine.xml"
    monkeypatch.setenv(variable, str(own))
    node_main.use_package_transport_profile()
    assert node_main.os.environ[variable] == str(own)
    others = set(node_main.PROFILES_FILE_ENV) - {variable}
    assert not any(node_main.os.environ.get(name) for name in others)
