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
"""
from __future__ import annotations

import json
import time
import traceback
from pathlib import Path
from types import SimpleNamespace

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from bifmorph_msgs.msg import BoundaryPoint, DamageEstimate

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
from ..core.validation import BifmorphError, ParameterError
from ..ros import topics
from ..ros.conversions import estimate_to_msg, failed_estimate_msg
from ..ros.node_main import run_node
from ..ros.panel_parameters import panel_parameter_specs, panel_parameters
from ..ros.parameters import ParameterSpec, ParameterTable

#: Both estimates (model-based and model-less) stay available to late joiners.
ESTIMATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

PARAMETERS = (
    *panel_parameter_specs(),
    ParameterSpec("baseline_file", "", "measured healthy boundary: a bag with boundary/points, "
                  "or JSON points (a, b, a_lower, a_upper); empty: model-based only"),
    ParameterSpec("min_points", 1, "points before the first estimate", low=1, high=1000),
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


class DetectorNode(Node):
    """Thin adapter over :mod:`core.identification`."""

    def __init__(self):
        super().__init__("detector")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config, self._on_parameters)
        self._cfg = self._parameter_table.config
        self._points: dict[tuple, BoundaryPoint] = {}
        self._identifier: PanelDamageIdentifier | None = None
        self._publisher = self.create_publisher(DamageEstimate, topics.ESTIMATE, ESTIMATE_QOS)
        self.create_subscription(BoundaryPoint, topics.BOUNDARY, self._on_point,
                                 topics.BOUNDARY_QOS)
        self.get_logger().info(
            f"detector ready: model-based on the m={self._cfg['sections']} panel"
            + (f", model-less against {len(self._cfg['baseline'])} baseline points"
               if self._cfg["baseline"] else ", no measured baseline (model-less off)"))

    def _on_parameters(self, cfg: dict) -> None:
        self._cfg = cfg
        self._identifier = None
        self._estimate()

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

    def _panel_identifier(self, points: list[BoundaryPoint]) -> PanelDamageIdentifier:
        """The identifier of the points' loop (one control period for all of them)."""
        periods = sorted({p.control_period for p in points})
        if len(periods) > 1:
            raise ParameterError(f"the boundary points come from loops with control periods "
                                 f"{periods}: one estimate needs one loop")
        if self._identifier is None or self._identifier.loop.period != periods[0]:
            # the plant node's own map (trapezoidal steps, its default one per sample), as the
            # demo's predictions: the exact hold differs by 0.016 % at h = 0.001
            self._identifier = PanelDamageIdentifier(
                self._cfg["panel"], SampledLoop(periods[0], hold="integrator"))
        return self._identifier

    def _estimate(self) -> None:
        """Publish every estimator's answer, or its failure (``STATUS_FAILED``, the reason)."""
        points = list(self._points.values())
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
            log = (self.get_logger().info if msg.status == DamageEstimate.STATUS_OK
                   else self.get_logger().error)
            log(f"[{method}] {msg.summary} ({len(points)} points, "
                f"{time.monotonic() - started:.1f} s)")


def main(args=None):
    """Console script ``detector``."""
    raise SystemExit(run_node(DetectorNode, args))


if __name__ == "__main__":
    main()
