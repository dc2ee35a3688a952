"""bifmorph_msgs: every type imports, has the agreed fields and constants, and
round-trips through rclpy serialization with non-default values."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosidl_parser.definition import (
    AbstractNestedType,
    AbstractString,
    Array,
    BasicType,
    BoundedSequence,
    NamespacedType,
)

MSGS_DIR = Path(__file__).resolve().parents[1] / 'bifmorph_msgs'

#: Field names, in order, of every message (issue 2 and its design note).
MESSAGE_FIELDS = {
    'SensorSample': ['header', 'step', 'sim_time', 'displacement', 'slope',
                     'sensor_location', 'control_period', 'station_position'],
    'SensorTrace': ['header', 'first_step', 'first_time', 'control_period', 'sensor_location',
                    'displacement', 'slope', 'force', 'station_position'],
    'FeedbackGains': ['header', 'sequence', 'a', 'b', 'beta', 'gamma', 'force_limit',
                      'enabled', 'kick_force', 'kick_samples', 'apply_from_step',
                      'station_position'],
    'LoopLease': ['header', 'answer_before', 'gains_sequence'],
    'ActuatorCommand': ['header', 'step', 'force', 'requested_force', 'saturated', 'a', 'b',
                        'beta', 'gamma', 'gains_sequence', 'law', 'station_position'],
    'PlantStatus': ['header', 'state', 'step', 'sim_time', 'mode', 'late_commands',
                    'stale_commands', 'rejected_commands', 'max_abs_displacement', 'fault',
                    'scenario'],
    'DeflectionShape': ['header', 'step', 'sim_time', 'x', 'w', 'velocity'],
    'SchedulerStatus': ['header', 'phase', 'strategy', 'a', 'b', 'b_index', 'b_count',
                        'points_found', 'growth_rate', 'frequencies', 'predicted_a', 'a_lower',
                        'a_upper', 'message', 'station_position'],
    'BoundaryPoint': ['header', 'kind', 'a', 'b', 'a_lower', 'a_upper', 'confidence_level',
                      'frequency', 'amplitude', 'subcritical', 'confirmed', 'scenario',
                      'control_period',
                      'sensor_location', 'actuator_location', 'index', 'station_position'],
    'DamageRegion': ['location', 'width', 'level'],
    'DamageEstimate': ['header', 'method', 'status', 'reason', 'scenario', 'locations',
                       'levels', 'level_std', 'identifiable', 'best_location',
                       'best_location_std', 'best_level', 'best_level_std', 'identifiable_set',
                       'damage_detected', 'low_confidence', 'residual', 'points_used',
                       'boundary_shift', 'summary'],
    'FoundDamage': ['location', 'location_std', 'level', 'level_std', 'consistent_locations',
                    'split_locations'],
    'DamageMap': ['header', 'status', 'reason', 'scenario', 'locations', 'levels', 'level_std',
                  'identifiable', 'identifiable_level_std', 'damages', 'damage_detected',
                  'stations', 'points_used', 'chi2', 'dof', 'fit_probability',
                  'selection_damages', 'selection_chi2', 'low_confidence', 'residual',
                  'summary'],
}

#: (request fields, response fields) of every service.
SERVICE_FIELDS = {
    'StartSweep': (['b_values', 'station_positions', 'strategy', 'scenario'],
                   ['success', 'message']),
    'StopSweep': ([], ['success', 'message']),
    'ResetSweep': ([], ['success', 'message']),
    'SetDamageScenario': (['scenario', 'regions', 'sensor_location', 'actuator_location'],
                          ['success', 'message']),
}

CONSTANTS = {
    'ActuatorCommand': {'LAW_FEEDBACK': 0, 'LAW_CUT': 1, 'LAW_REJECTED_INPUT': 2,
                        'LAW_KICK': 3, 'LAW_MOVING': 4},
    'PlantStatus': {'STATE_RUNNING': 0, 'STATE_WAITING': 1, 'STATE_SAFE': 2,
                    'STATE_TRIPPED': 3, 'MODE_LOCKSTEP': 0, 'MODE_REAL_TIME': 1},
    'SchedulerStatus': {'PHASE_IDLE': 0, 'PHASE_APPROACHING': 1, 'PHASE_BISECTING': 2,
                        'PHASE_CONFIRMING': 3, 'PHASE_RECOVERING': 4, 'PHASE_DONE': 5,
                        'PHASE_ABORTED': 6},
    'BoundaryPoint': {'KIND_HOPF': 0, 'KIND_PITCHFORK': 1, 'KIND_FOLD': 2},
    'DamageEstimate': {'METHOD_MODEL_BASED': 0, 'METHOD_MODEL_LESS': 1, 'STATUS_OK': 0,
                       'STATUS_FAILED': 1},
    'DamageMap': {'STATUS_OK': 0, 'STATUS_FAILED': 1},
    'LoopLease': {'UNLIMITED': 2 ** 64 - 1},
}


def message_type(name: str):
    return getattr(importlib.import_module('bifmorph_msgs.msg'), name)


def service_type(name: str):
    return getattr(importlib.import_module('bifmorph_msgs.srv'), name)


# -- a generic filler: a distinct non-default value for every field ------------------

def _sample(slot, seed: int):
    if isinstance(slot, AbstractNestedType):
        size = slot.size if isinstance(slot, Array) else 3
        if isinstance(slot, BoundedSequence):
            size = min(size, slot.maximum_size)
        return [_sample(slot.value_type, seed + i) for i in range(size)]
    if isinstance(slot, AbstractString):
        return f'value-{seed}'
    if isinstance(slot, NamespacedType):
        module = importlib.import_module('.'.join(slot.namespaces))
        return fill(getattr(module, slot.name)(), seed)
    assert isinstance(slot, BasicType), slot
    kind = slot.typename
    if kind == 'boolean':
        return seed % 2 == 0
    if kind in ('float', 'double'):
        return seed + 0.5
    if kind in ('octet', 'char'):
        return bytes([seed % 256]) if kind == 'octet' else chr(65 + seed % 26)
    return seed % 200 + 1  # integer types; fits uint8


def fill(message, seed: int = 1):
    """Set every field of ``message`` to a non-default value derived from ``seed``."""
    for index, (field, slot) in enumerate(zip(message.get_fields_and_field_types(),
                                              message.SLOT_TYPES, strict=True)):
        setattr(message, field, _sample(slot, seed + 7 * index))
    return message


# -- messages -----------------------------------------------------------------------

def test_every_interface_file_is_covered():
    msg_files = {p.stem for p in (MSGS_DIR / 'msg').glob('*.msg')}
    srv_files = {p.stem for p in (MSGS_DIR / 'srv').glob('*.srv')}
    assert msg_files == set(MESSAGE_FIELDS)
    assert srv_files == set(SERVICE_FIELDS)


@pytest.mark.parametrize('name', sorted(MESSAGE_FIELDS))
def test_message_fields(name):
    fields = list(message_type(name).get_fields_and_field_types())
    assert fields == MESSAGE_FIELDS[name]
    if name not in ('DamageRegion', 'FoundDamage'):  # embedded in other types: no header
        assert message_type(name).get_fields_and_field_types()['header'] == 'std_msgs/Header'


@pytest.mark.parametrize('name', sorted(MESSAGE_FIELDS))
def test_message_round_trips_through_serialization(name):
    cls = message_type(name)
    message = fill(cls())
    assert message != cls()
    data = serialize_message(message)
    assert isinstance(data, bytes)
    assert deserialize_message(data, cls) == message


@pytest.mark.parametrize('name', sorted(CONSTANTS))
def test_message_constants(name):
    cls = message_type(name)
    for constant, value in CONSTANTS[name].items():
        assert getattr(cls, constant) == value, constant


#: Messages that say which station they belong to, and what an unset field means
#: (issue 15): the paper's single station at x = 1/2; gains default to "the station of
#: each sample" (0, no position in (0, 1)).
STATION_DEFAULTS = {'SensorSample': 0.5, 'SensorTrace': 0.5, 'ActuatorCommand': 0.5,
                    'BoundaryPoint': 0.5, 'SchedulerStatus': 0.5, 'FeedbackGains': 0.0}


@pytest.mark.parametrize('name', sorted(STATION_DEFAULTS))
def test_station_defaults_mean_the_papers_single_station(name):
    assert message_type(name)().station_position == STATION_DEFAULTS[name]


def test_nan_survives_serialization():
    cls = message_type('BoundaryPoint')
    out = deserialize_message(serialize_message(cls(frequency=float('nan'), a=-468.7)), cls)
    assert out.frequency != out.frequency
    assert out.a == -468.7


def test_damage_regions_nest_in_set_damage_scenario():
    region = message_type('DamageRegion')(location=0.5, width=0.0125, level=0.1)
    request = service_type('SetDamageScenario').Request(
        scenario='mid', regions=[region], sensor_location=float('nan'), actuator_location=0.5)
    out = deserialize_message(serialize_message(request),
                              service_type('SetDamageScenario').Request)
    assert out.regions == [region]


# -- services -----------------------------------------------------------------------

@pytest.mark.parametrize('name', sorted(SERVICE_FIELDS))
def test_service_fields_and_round_trip(name):
    srv = service_type(name)
    request_fields, response_fields = SERVICE_FIELDS[name]
    assert list(srv.Request.get_fields_and_field_types()) == request_fields
    assert list(srv.Response.get_fields_and_field_types()) == response_fields
    for cls in (srv.Request, srv.Response):
        message = fill(cls(), seed=3)
        assert deserialize_message(serialize_message(message), cls) == message


# -- the definition files -------------------------------------------------------------

FIELD_LINE = re.compile(
    r'^(?P<type>[A-Za-z][\w/]*(?:\[<?=?\d*\])?)\s+(?P<name>[A-Za-z]\w*)\s*(?P<rest>.*)$')


@pytest.mark.parametrize(
    'path', sorted((MSGS_DIR / 'msg').glob('*.msg')) + sorted((MSGS_DIR / 'srv').glob('*.srv')),
    ids=lambda p: p.name)
def test_every_field_has_a_unit_comment(path):
    """Every field and constant carries a comment (its unit, or what it counts or means);
    field names are lower_snake_case, constants UPPER_CASE."""
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith('#') or stripped == '---':
            continue
        match = FIELD_LINE.match(stripped)
        assert match, f'{path.name}:{number}: unexpected line {line!r}'
        if match['rest'].startswith('='):
            assert re.fullmatch(r'[A-Z][A-Z0-9_]*', match['name']), f'{path.name}:{number}'
        else:
            assert re.fullmatch(r'[a-z][a-z0-9_]*', match['name']), f'{path.name}:{number}'
        if match['type'] == 'std_msgs/Header':
            continue
        assert '#' in match['rest'], f'{path.name}:{number}: field {match["name"]} has no comment'
