"""Pure conversions between bifmorph_msgs messages and core records.

Kept apart from the nodes so they can be tested with hand-built messages
and reused by every node that reads or writes the same type.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

from bifmorph_msgs.msg import BoundaryPoint as BoundaryPointMsg
from bifmorph_msgs.msg import DamageEstimate as DamageEstimateMsg
from bifmorph_msgs.msg import DamageMap as DamageMapMsg
from bifmorph_msgs.msg import DamageRegion as DamageRegionMsg
from bifmorph_msgs.msg import FeedbackGains
from bifmorph_msgs.msg import FoundDamage as FoundDamageMsg

from ..core.identification import METHOD_MODEL_LESS
from ..core.identification.map_result import DamageMapResult, FoundDamage
from ..core.identification.observations import StationObservation, station_observations
from ..core.loop.controller import PAPER_STATION, SAMPLE_STATION, ForceCommand
from ..core.loop.feedback import FeedbackLaw
from ..core.models.panel import DamageRegion
from ..core.validation import ParameterError
from .wire import COMMAND


def force_limit_from_msg(value: float) -> float:
    """``FeedbackGains.force_limit``: <= 0, NaN or inf all mean "no limit"."""
    return value if math.isfinite(value) and value > 0 else math.inf


def law_from_gains(msg: FeedbackGains, *, cubic_output: int = 0) -> FeedbackLaw:
    """The feedback law a ``FeedbackGains`` message asks for (validated)."""
    return FeedbackLaw(a=msg.a, b=msg.b, beta=msg.beta, gamma=msg.gamma,
                       force_limit=force_limit_from_msg(msg.force_limit),
                       cubic_output=cubic_output)


def gains_to_msg(law: FeedbackLaw, *, enabled: bool, sequence: int, kick_force: float = 0.0,
                 kick_samples: int = 0, from_step: int = 0, station: float = SAMPLE_STATION,
                 msg: FeedbackGains | None = None) -> FeedbackGains:
    """A ``FeedbackGains`` message for ``law`` (header left to the caller); ``station``:
    where to close the loop (:data:`.core.controller.SAMPLE_STATION`: at each sample's)."""
    msg = msg if msg is not None else FeedbackGains()
    msg.sequence = int(sequence)
    msg.a, msg.b, msg.beta, msg.gamma = float(law.a), float(law.b), float(law.beta), float(
        law.gamma)
    msg.force_limit = float(law.force_limit) if math.isfinite(law.force_limit) else 0.0
    msg.enabled = bool(enabled)
    msg.kick_force = float(kick_force)
    msg.kick_samples = int(kick_samples)
    msg.apply_from_step = int(from_step)
    msg.station_position = float(station)
    return msg


def command_to_wire(command: ForceCommand, header: bytes) -> bytes:
    """The serialized ``ActuatorCommand`` of the controller's answer (:mod:`.wire`).

    ``header``: a header's bytes from :meth:`.wire.HeaderedFormat.header` or
    ``decode`` (the answered sample's).
    """
    law = command.law
    return COMMAND.encode(header, command.step, command.force, command.requested_force,
                          command.saturated, law.a, law.b, law.beta, law.gamma,
                          command.gains_sequence, int(command.source), command.station)


def damage_regions_from_msgs(msgs) -> tuple[DamageRegion, ...]:
    """Core damage regions from ``DamageRegion`` messages (validated)."""
    return tuple(DamageRegion(location=m.location, width=m.width, level=m.level) for m in msgs)


def damage_regions_to_msgs(regions) -> list[DamageRegionMsg]:
    """``DamageRegion`` messages for core damage regions."""
    return [DamageRegionMsg(location=r.location, width=r.width, level=r.level) for r in regions]


#: ``BoundaryPoint.kind`` of each boundary kind the core names.
BOUNDARY_KINDS = {"hopf": BoundaryPointMsg.KIND_HOPF, "pitchfork": BoundaryPointMsg.KIND_PITCHFORK,
                  "fold": BoundaryPointMsg.KIND_FOLD}
#: The core's name of each ``BoundaryPoint.kind``.
BOUNDARY_KIND_NAMES = {value: name for name, value in BOUNDARY_KINDS.items()}


def station_observation_from_msg(msg: BoundaryPointMsg, name: str = "point"
                                 ) -> StationObservation:
    """The damage map's observation of a ``BoundaryPoint`` message (validated).

    The core's rule for the bracket (:func:`core.identification.as_observations`);
    the station is ``station_position`` (0.5 in messages recorded before stations);
    ``amplitude`` and ``frequency`` go with it (the map's post-bifurcation features).

    Raises
    ------
    ParameterError
        For a point the core refuses, or a kind the map does not fit (a fold).
    """
    kind = BOUNDARY_KIND_NAMES.get(msg.kind)
    if kind is None:
        raise ParameterError(f"{name}: kind {msg.kind} is not a BoundaryPoint kind the map "
                             f"fits (allowed: KIND_HOPF = {BoundaryPointMsg.KIND_HOPF}, "
                             f"KIND_PITCHFORK = {BoundaryPointMsg.KIND_PITCHFORK})")
    view = SimpleNamespace(a=msg.a, b=msg.b, a_lower=msg.a_lower, a_upper=msg.a_upper,
                           confidence_level=msg.confidence_level, confirmed=msg.confirmed,
                           station=msg.station_position, kind=kind, amplitude=msg.amplitude,
                           frequency=msg.frequency, subcritical=msg.subcritical)
    return station_observations([view], name)[0]


def measured_point_to_msg(point, *, index: int, scenario: str, control_period: float,
                          sensor_location: float, actuator_location: float,
                          station: float = PAPER_STATION, kind: str = "hopf"
                          ) -> BoundaryPointMsg:
    """A ``BoundaryPoint`` message for a sweep's
    :class:`core.interrogation.MeasuredBoundaryPoint` measured at ``station`` (x), of
    ``kind`` (a key of :data:`BOUNDARY_KINDS`)."""
    return BoundaryPointMsg(
        kind=BOUNDARY_KINDS[kind], a=point.a, b=point.b, a_lower=point.a_lower,
        a_upper=point.a_upper, confidence_level=point.confidence_level,
        frequency=point.frequency, amplitude=point.amplitude, subcritical=point.subcritical,
        confirmed=point.confirmed,
        scenario=scenario, control_period=control_period, sensor_location=sensor_location,
        actuator_location=actuator_location, index=index, station_position=station)


def _method_to_msg(method: str) -> int:
    return (DamageEstimateMsg.METHOD_MODEL_LESS if method == METHOD_MODEL_LESS
            else DamageEstimateMsg.METHOD_MODEL_BASED)


def _set_level_map(msg, result) -> None:
    """The per-candidate arrays an estimate and a damage map share."""
    msg.locations = [float(x) for x in result.locations]
    msg.levels = [float(x) for x in result.levels]
    msg.level_std = [float(x) for x in result.level_std]
    msg.identifiable = [bool(x) for x in result.identifiable]


def estimate_to_msg(result, *, scenario: str, msg: DamageEstimateMsg | None = None
                    ) -> DamageEstimateMsg:
    """A ``DamageEstimate`` message for a :class:`core.identification.DamageEstimateResult`."""
    msg = msg if msg is not None else DamageEstimateMsg()
    msg.method = _method_to_msg(result.method)
    msg.scenario = scenario
    _set_level_map(msg, result)
    msg.best_location = float(result.best_location)
    msg.best_location_std = float(result.best_location_std)
    msg.best_level = float(result.best_level)
    msg.best_level_std = float(result.best_level_std)
    msg.identifiable_set = [float(x) for x in result.identifiable_set]
    msg.damage_detected = bool(result.damage_detected)
    msg.low_confidence = bool(result.low_confidence)
    msg.residual = float(result.residual)
    msg.points_used = int(result.points_used)
    msg.boundary_shift = float(result.boundary_shift)
    msg.summary = result.summary
    msg.status = DamageEstimateMsg.STATUS_OK
    msg.reason = ""
    return msg


def failed_estimate_msg(method: str, reason: str, *, scenario: str, points_used: int
                        ) -> DamageEstimateMsg:
    """A ``STATUS_FAILED`` estimate: ``method`` failed on ``points_used`` points.

    The numbers are NaN and the arrays empty (no estimate exists); ``reason``
    and the summary say why.
    """
    nan = math.nan
    return DamageEstimateMsg(
        method=_method_to_msg(method),
        status=DamageEstimateMsg.STATUS_FAILED, reason=reason, scenario=scenario,
        best_location=nan, best_location_std=nan, best_level=nan, best_level_std=nan,
        damage_detected=False, low_confidence=True, residual=nan, points_used=int(points_used),
        boundary_shift=nan, summary=f"{method} estimate failed: {reason}")


def damage_map_to_msg(result: DamageMapResult, *, scenario: str,
                      msg: DamageMapMsg | None = None) -> DamageMapMsg:
    """A ``DamageMap`` message for a :class:`core.identification.map_result.DamageMapResult`
    (header left to the caller)."""
    msg = msg if msg is not None else DamageMapMsg()
    msg.status = DamageMapMsg.STATUS_OK
    msg.reason = ""
    msg.scenario = scenario
    _set_level_map(msg, result)
    msg.identifiable_level_std = float(result.identifiable_level_std)
    msg.damages = [FoundDamageMsg(
        location=float(d.location), location_std=float(d.location_std), level=float(d.level),
        level_std=float(d.level_std),
        consistent_locations=[float(x) for x in d.consistent_locations],
        split_locations=[float(x) for x in d.split_locations])
        for d in result.damages]
    msg.damage_detected = bool(result.damage_detected)
    msg.stations = [float(x) for x in result.stations]
    msg.points_used = int(result.points_used)
    msg.chi2 = float(result.chi2)
    msg.dof = int(result.dof)
    msg.fit_probability = float(result.fit_probability)
    msg.selection_damages = [int(k) for k, _ in result.selection]
    msg.selection_chi2 = [float(c) for _, c in result.selection]
    msg.low_confidence = bool(result.low_confidence)
    msg.residual = float(result.residual)
    msg.summary = result.summary
    return msg


def found_damage_from_msg(msg: FoundDamageMsg) -> FoundDamage:
    """The :class:`FoundDamage` of one ``FoundDamage`` message (also of a recorded one)."""
    return FoundDamage(
        location=msg.location, location_std=msg.location_std, level=msg.level,
        level_std=msg.level_std, consistent_locations=tuple(msg.consistent_locations),
        # absent from bags recorded before the field
        split_locations=tuple(getattr(msg, "split_locations", ())))


def damage_map_from_msg(msg: DamageMapMsg) -> DamageMapResult:
    """The :class:`DamageMapResult` a ``STATUS_OK`` ``DamageMap`` message carries.

    Raises
    ------
    ParameterError
        For a ``STATUS_FAILED`` map (it carries no result).
    """
    if msg.status != DamageMapMsg.STATUS_OK:
        raise ParameterError(f"DamageMap status {msg.status} carries no map (allowed: "
                             f"STATUS_OK = {DamageMapMsg.STATUS_OK}): {msg.reason}")
    return DamageMapResult(
        locations=tuple(msg.locations), levels=tuple(msg.levels),
        level_std=tuple(msg.level_std), identifiable=tuple(bool(x) for x in msg.identifiable),
        identifiable_level_std=msg.identifiable_level_std,
        damages=tuple(found_damage_from_msg(d) for d in msg.damages),
        damage_detected=msg.damage_detected, stations=tuple(msg.stations),
        points_used=msg.points_used, chi2=msg.chi2, dof=msg.dof,
        fit_probability=msg.fit_probability,
        selection=tuple(zip(msg.selection_damages, msg.selection_chi2, strict=True)),
        low_confidence=msg.low_confidence, residual=msg.residual, summary=msg.summary)


def failed_damage_map_msg(reason: str, *, scenario: str, points_used: int) -> DamageMapMsg:
    """A ``STATUS_FAILED`` map: the fit failed on ``points_used`` points.

    The numbers are NaN and the arrays empty (no map exists); ``reason`` and
    the summary say why.
    """
    nan = math.nan
    return DamageMapMsg(
        status=DamageMapMsg.STATUS_FAILED, reason=reason, scenario=scenario,
        identifiable_level_std=nan, damage_detected=False, points_used=int(points_used),
        chi2=nan, dof=0, fit_probability=nan, low_confidence=True, residual=nan,
        summary=f"damage map failed: {reason}")
