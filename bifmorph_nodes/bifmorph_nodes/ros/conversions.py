"""Pure conversions between bifmorph_msgs messages and core records.

Kept apart from the nodes so they can be tested with hand-built messages
and reused by every node that reads or writes the same type.
"""
from __future__ import annotations

import math

from bifmorph_msgs.msg import BoundaryPoint as BoundaryPointMsg
from bifmorph_msgs.msg import DamageEstimate as DamageEstimateMsg
from bifmorph_msgs.msg import DamageRegion as DamageRegionMsg
from bifmorph_msgs.msg import FeedbackGains

from ..core.identification import METHOD_MODEL_LESS
from ..core.loop.controller import PAPER_STATION, SAMPLE_STATION, ForceCommand
from ..core.loop.feedback import FeedbackLaw
from ..core.models.panel import DamageRegion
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


def estimate_to_msg(result, *, scenario: str, msg: DamageEstimateMsg | None = None
                    ) -> DamageEstimateMsg:
    """A ``DamageEstimate`` message for a :class:`core.identification.DamageEstimateResult`."""
    msg = msg if msg is not None else DamageEstimateMsg()
    msg.method = _method_to_msg(result.method)
    msg.scenario = scenario
    msg.locations = [float(x) for x in result.locations]
    msg.levels = [float(x) for x in result.levels]
    msg.level_std = [float(x) for x in result.level_std]
    msg.identifiable = [bool(x) for x in result.identifiable]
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
