"""detector: accumulates boundary points and publishes damage estimates.

Subscribes to ``boundary/points`` (transient-local, so a detector started
late, or restarted after a crash, receives every point the scheduler found)
and, after every new point, publishes on ``detector/estimate``:

* a model-based estimate: the panel model's boundary fitted to the points
  (level and location of a one-section stiffness loss, with standard
  deviations and which locations the points can identify at all), and
* a model-less estimate, when a measured healthy baseline is given
  (``baseline_file``: JSON points of a previous run, e.g. the ``points`` of
  ``bifmorph demo``'s summary, or a bag holding ``boundary/points``).

Every point the scheduler publishes is used (confidence 1 or NaN, unconfirmed:
the core's rule, ``as_observations`` and ``flag_unconfirmed``); a malformed one
is ignored with a warning. An estimator that fails publishes ``STATUS_FAILED``
with the error as ``reason`` (the numbers NaN), and the detector goes on with
the next point.

Beside the estimate it publishes on ``detector/damage_map`` (transient-local,
the latest map) the damage map of the whole panel (issue 15): the points of
every station (``station_position``; old messages mean x = 1/2) and kind (Hopf
or pitchfork; a fold is not used by the map) fused by one
:class:`core.identification.damage_map.DamageMapper` per loop (its boundary
model caches every solve). A map costs seconds to minutes (two loaded cores:
m = 8, 12 points, 1-5 s; m = 80, 4 points, ~4 min), so it is made when the scheduler's plan is done
(``scheduler/status`` ``PHASE_DONE`` and its ``points_found`` points held) and
every ``map_every`` points (0: only at the plan's end): which maps are made
depends on the points alone, never on timing. The fits run in order on one
mapping thread, so the executor goes on taking points and estimating meanwhile
(a fit in progress at shutdown is abandoned). A fit that fails publishes
``STATUS_FAILED`` with the reason. With ``map_features`` the Hopf points'
limit-cycle amplitude and onset frequency are observations of the map where
their sensitivity exceeds their noise (:class:`core.identification.cycle_features.FeatureModel`;
settled-cycle simulations per station, b and candidate: seconds each at m = 8,
minutes at m = 80).
"""
from __future__ import annotations

import json
import queue
import threading
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bifmorph_msgs.msg import BoundaryPoint, DamageEstimate, DamageMap, SchedulerStatus

from ..bag.reader import BagError, open_bag
from ..core.analysis.stability import SampledLoop
from ..core.identification import (
    METHOD_MODEL_BASED,
    METHOD_MODEL_LESS,
    BoundaryObservation,
    PanelDamageIdentifier,
    as_observations,
    compare_boundaries,
    flag_unconfirmed,
)
from ..core.identification.cycle_features import FeatureModel
from ..core.identification.damage_map import MAP_MODEL_ERROR, MAX_DAMAGES, DamageMapper
from ..core.identification.panel_fit import MODEL_ERROR
from ..core.identification.station_predictions import PanelBoundaryModel
from ..core.loop.controller import same_station
from ..core.validation import BifmorphError, ParameterError
from ..ros import topics
from ..ros.conversions import (
    damage_map_to_msg,
    estimate_to_msg,
    failed_damage_map_msg,
    failed_estimate_msg,
    station_observation_from_msg,
)
from ..ros.node_main import exit_after
from ..ros.panel_parameters import panel_parameter_specs, panel_parameters
from ..ros.parameters import ParameterSpec, ParameterTable

#: Both estimates (model-based and model-less) stay available to late joiners.
ESTIMATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The latest damage map stays available to late joiners, as the estimates.
DAMAGE_MAP_QOS = topics.LATCHED_QOS
#: Default ``map_every``: a map only when the plan is done. Measured on two loaded cores
#: (load ~19): m = 80, 4 Hopf points of one station, 10 % found: 110 s of fit after
#: 160 s of healthy predictions, CPU the lockstep loop of a running sweep would lose.
MAP_EVERY = 0
#: Numerics that fail without saying why (a fit that knows raises a BifmorphError).
NUMERICAL_ERRORS = (ArithmeticError, ValueError, np.linalg.LinAlgError)

PARAMETERS = (
    *panel_parameter_specs(),
    ParameterSpec("baseline_file", "", "measured healthy boundary: a bag with boundary/points, "
                  "or JSON points (a, b, a_lower, a_upper); empty: model-based only"),
    ParameterSpec("min_points", 1, "points before the first estimate or map", low=1, high=1000),
    ParameterSpec("map_every", MAP_EVERY, "points between damage maps (count); a map is also "
                  "made when the scheduler's plan is done; 0: only then", low=0, high=1000),
    ParameterSpec("map_max_damages", MAX_DAMAGES, "most simultaneous damages the damage map "
                  "fits (count); 0: healthy map only", low=0, high=5),
    ParameterSpec("model_error", MODEL_ERROR, "relative error of the model boundary in the "
                  "single-station fit, added in quadrature to each point's sigma (a rig sets "
                  "its own)", low=0.0),
    ParameterSpec("map_model_error", MAP_MODEL_ERROR, "relative error of the model boundary "
                  "in the damage map (the plant's own integrator loop: the sweep's error "
                  "only), added in quadrature to each point's sigma", low=0.0),
    ParameterSpec("map_features", False, "the damage map also fits the Hopf points' limit-"
                  "cycle amplitude and onset frequency where they carry information (a "
                  "settled-cycle simulation per station, b and candidate)"),
)


def _config(values: dict) -> dict:
    params = panel_parameters(values)
    baseline = load_baseline(values["baseline_file"]) if values["baseline_file"] else ()
    return {**values, "panel": params, "baseline": baseline}


def load_baseline(path: str) -> tuple[BoundaryObservation, ...]:
    """Healthy boundary points from a bag (its ``BoundaryPoint`` messages) or a JSON file.

    The JSON is a list of points with ``a``, ``b``, ``a_lower``, ``a_upper``
    (and optionally ``confidence_level``), or an object with ``points``: what
    ``bifmorph demo`` writes as ``points.json``.
    """
    file = Path(path)
    if file.is_dir() or file.suffix == ".mcap":
        try:
            points = [m.decoded for m in open_bag(file).messages(decode=True)
                      if m.type == "bifmorph_msgs/msg/BoundaryPoint"]
        except BagError as error:
            raise ParameterError(f"baseline_file {path!r}: {error}") from None
    else:
        try:
            data = json.loads(file.read_text())
        except (OSError, ValueError) as error:
            raise ParameterError(
                f"baseline_file {path!r} cannot be read as JSON: {error}") from None
        points = data.get("points", data) if isinstance(data, dict) else data
        if not isinstance(points, list) or not all(isinstance(p, dict) for p in points):
            raise ParameterError(f"baseline_file {path!r} must hold a list of points")
        points = [SimpleNamespace(**p) for p in points]
    try:
        return as_observations(points, name=f"baseline_file {path!r}")
    except ParameterError as error:
        raise ParameterError(f"{error} (every point needs a, b, a_lower, a_upper)") from None


def log_result(logger, ok: bool, text: str) -> None:
    """Log a published result: info when it is valid, error when it failed.

    Two call sites, one per severity: rclpy refuses a call site whose severity
    changes between calls (``ValueError: Logger severity cannot be changed between
    calls``), which killed the detector when an estimate failed after a valid one.
    """
    if ok:
        logger.info(text)
    else:
        logger.error(text)


@dataclass(frozen=True)
class MapJob:
    """One map to make: the settings and the points (messages and observations) it fuses."""

    panel: object
    max_damages: int
    points: tuple
    observations: tuple
    features: bool = False
    model_error: float = MAP_MODEL_ERROR


def control_period(points: list[BoundaryPoint], product: str = "estimate") -> float:
    """The one control period of the points' loop (``product``: what needs it, for the error).

    Raises
    ------
    ParameterError
        When the points come from loops with different periods.
    """
    periods = sorted({p.control_period for p in points})
    if len(periods) > 1:
        raise ParameterError(f"the boundary points come from loops with control periods "
                             f"{periods}: one {product} needs one loop")
    return periods[0]


def points_loop(period: float) -> SampledLoop:
    """The loop the points were measured on: the plant node's own map (trapezoidal steps,
    its default one per sample), as the demo's predictions (the exact hold differs by
    0.016 % at h = 0.001)."""
    return SampledLoop(period, hold="integrator")


class DetectorNode(Node):
    """Thin adapter over :mod:`core.identification`."""

    def __init__(self):
        super().__init__("detector")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config, self._on_parameters)
        self._cfg = self._parameter_table.config
        self._points: dict[tuple, BoundaryPoint] = {}
        self._identifier: PanelDamageIdentifier | None = None
        # the damage map: its observations (keys of _points), the points the scheduler's
        # finished plan published, the points of the last map queued, the mapping thread
        self._observations: dict = {}
        self._plan_points: int | None = None
        self._mapped = 0
        self._map_jobs: queue.Queue = queue.Queue()
        self._map_lock = threading.Lock()
        self._map_stopping = False
        self._publisher = self.create_publisher(DamageEstimate, topics.ESTIMATE, ESTIMATE_QOS)
        self._map_publisher = self.create_publisher(DamageMap, topics.DAMAGE_MAP, DAMAGE_MAP_QOS)
        self.create_subscription(BoundaryPoint, topics.BOUNDARY, self._on_point,
                                 topics.BOUNDARY_QOS)
        self.create_subscription(SchedulerStatus, topics.SCHEDULER_STATUS, self._on_status,
                                 topics.LATCHED_QOS)
        threading.Thread(target=self._mapping_thread, name="damage_map", daemon=True).start()
        self.get_logger().info(
            f"detector ready: model-based on the m={self._cfg['sections']} panel"
            + (f", model-less against {len(self._cfg['baseline'])} baseline points"
               if self._cfg["baseline"] else ", no measured baseline (model-less off)"))

    def _on_parameters(self, cfg: dict) -> None:
        self._cfg = cfg
        self._identifier = None
        self._estimate()
        if self._mapped:  # the map already shown is remade with the new settings
            self._mapped = 0
            self._map()

    def _on_point(self, msg: BoundaryPoint) -> None:
        key = (msg.scenario, msg.index, msg.b, msg.a)
        if key in self._points:
            return
        try:  # the core's rule for a published point (confidence 1 or NaN, unconfirmed: fine)
            as_observations([msg])
        except ParameterError as error:
            self.get_logger().warning(
                f"ignoring malformed boundary point: a={msg.a}, b={msg.b}, interval "
                f"[{msg.a_lower}, {msg.a_upper}], confidence {msg.confidence_level}: {error}")
            return
        self._points[key] = msg
        self.get_logger().info(f"point {len(self._points)}: b = {msg.b:g}, a = {msg.a:.3f}")
        self._estimate()
        try:
            self._observations[key] = station_observation_from_msg(msg)
        except ParameterError as error:
            self.get_logger().warning(f"point not used by the damage map: {error}")
            return
        self._map_if_due()

    def _on_status(self, msg: SchedulerStatus) -> None:
        self._plan_points = msg.points_found if msg.phase == SchedulerStatus.PHASE_DONE else None
        self._map_if_due()

    def _panel_identifier(self, points: list[BoundaryPoint]) -> PanelDamageIdentifier:
        """The identifier of the points' loop (one control period for all of them)."""
        period = control_period(points)
        if self._identifier is None or self._identifier.loop.period != period:
            self._identifier = PanelDamageIdentifier(self._cfg["panel"], points_loop(period),
                                                     model_error=self._cfg["model_error"])
        return self._identifier

    def _map_if_due(self) -> None:
        """Map when the plan's points are all in or ``map_every`` more arrived (not twice)."""
        count = len(self._observations)
        if count == self._mapped:
            return
        plan_done = self._plan_points is not None and len(self._points) >= self._plan_points
        every = self._cfg["map_every"]
        if plan_done or (every and count % every == 0):
            self._map()

    def _map(self) -> None:
        """Queue a map of every map observation so far for the mapping thread."""
        count = len(self._observations)
        if count < self._cfg["min_points"]:
            return
        self._mapped = count
        points = [self._points[key] for key in self._observations]
        self._map_jobs.put(MapJob(self._cfg["panel"], self._cfg["map_max_damages"],
                                  tuple(points), tuple(self._observations.values()),
                                  self._cfg["map_features"], self._cfg["map_model_error"]))

    def _mapping_thread(self) -> None:
        """Fit the queued maps in order and publish each (or its failure)."""
        mapper, mapper_key = None, None
        while True:
            job = self._map_jobs.get()
            if job is None:
                return
            started = time.monotonic()
            scenario, count = job.points[-1].scenario, len(job.observations)
            try:
                key = (control_period(job.points, "damage map"), job.panel, job.max_damages,
                       job.features, job.model_error)
                if key != mapper_key:  # one mapper per loop and panel, kept for its caches
                    loop = points_loop(key[0])
                    model = PanelBoundaryModel(job.panel, loop)
                    mapper_key, mapper = key, DamageMapper(
                        model, max_damages=job.max_damages, model_error=job.model_error,
                        features=FeatureModel(job.panel, model.locations, loop=loop)
                        if job.features else None)
                msg = damage_map_to_msg(mapper.fit(job.observations), scenario=scenario)
            except BifmorphError as error:  # a fit that fails says so, and the detector goes on
                msg = failed_damage_map_msg(str(error), scenario=scenario, points_used=count)
            except NUMERICAL_ERRORS as error:
                self.get_logger().error(traceback.format_exc())
                msg = failed_damage_map_msg(f"{type(error).__name__}: {error}",
                                            scenario=scenario, points_used=count)
            with self._map_lock:  # the node is not being destroyed meanwhile
                if self._map_stopping:
                    return
                msg.header.stamp = self.get_clock().now().to_msg()
                self._map_publisher.publish(msg)
                log_result(self.get_logger(), msg.status == DamageMap.STATUS_OK,
                           f"[damage map] {msg.summary} ({count} points, "
                           f"{time.monotonic() - started:.1f} s)")

    def destroy_node(self):
        """Stop the mapping thread (a fit in progress is abandoned), then the node."""
        with self._map_lock:
            self._map_stopping = True
        self._map_jobs.put(None)
        return super().destroy_node()

    def _estimate(self) -> None:
        """Publish every estimator's answer, or its failure (``STATUS_FAILED``, the reason).

        The single-station estimators model flutter points of the panel's own station
        (``sensor_location``); the other points of a multi-station plan go to the map only.
        """
        station = self._cfg["panel"].sensor_location
        points = [p for p in self._points.values() if p.kind == BoundaryPoint.KIND_HOPF
                  and same_station(p.station_position, station)]
        if len(points) < self._cfg["min_points"]:
            return
        scenario = points[-1].scenario
        observations = as_observations(points)  # each was checked on arrival
        estimators = {METHOD_MODEL_BASED: lambda: flag_unconfirmed(
            self._panel_identifier(points).identify(observations), observations)}
        if self._cfg["baseline"]:
            estimators[METHOD_MODEL_LESS] = lambda: compare_boundaries(
                observations, self._cfg["baseline"])
        for method, estimator in estimators.items():
            started = time.monotonic()
            try:
                msg = estimate_to_msg(estimator(), scenario=scenario)
            except BifmorphError as error:  # a fit that fails says so, and the detector goes on
                msg = failed_estimate_msg(method, str(error), scenario=scenario,
                                          points_used=len(points))
            except (ArithmeticError, ValueError) as error:  # numerics that did not say why
                self.get_logger().error(traceback.format_exc())
                msg = failed_estimate_msg(method, f"{type(error).__name__}: {error}",
                                          scenario=scenario, points_used=len(points))
            msg.header.stamp = self.get_clock().now().to_msg()
            self._publisher.publish(msg)
            log_result(self.get_logger(), msg.status == DamageEstimate.STATUS_OK,
                       f"[{method}] {msg.summary} ({len(points)} points, "
                       f"{time.monotonic() - started:.1f} s)")


def main(args=None):
    """Console script ``detector``."""
    exit_after(DetectorNode, args)


if __name__ == "__main__":
    main()
