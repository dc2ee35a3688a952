"""One interrogation, end to end: start the node set, follow it, collect results.

Used by ``bifmorph demo`` and the end-to-end tests: the node set runs as
separate processes (:mod:`.launcher`); this process only watches the graph
(boundary points, estimates, the damage map, scheduler and plant status)
until the sweep is done and the detector has used every point, then stops
every node cleanly. A planned interrogation (several stations or pitchfork
entries) also waits for the detector's damage map of every point.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from bifmorph_msgs.msg import (
    BoundaryPoint,
    DamageEstimate,
    DamageMap,
    PlantStatus,
    SchedulerStatus,
)

from ..core.loop.controller import PAPER_STATION, same_station
from ..nodes.detector import DAMAGE_MAP_QOS, ESTIMATE_QOS
from ..ros import topics
from ..views.damage_map import identifiable_regions
from .launcher import Launch, default_node_set

#: Wall seconds the detector may take after the last point before we give up on it.
ESTIMATE_GRACE = 120.0
#: Wall seconds the detector's damage map may take after the last point: a two-damage
#: fit of a 5-station plan at m = 80 takes seconds unloaded and minutes on two loaded
#: cores (nodes/detector.py).
MAP_GRACE = 600.0
#: Boundary kinds the damage map fits (a fold is not used: nodes/detector.py).
MAPPED_KINDS = (BoundaryPoint.KIND_HOPF, BoundaryPoint.KIND_PITCHFORK)
#: Scheduler overrides that make a run a plan (its entries name stations or kinds).
PLAN_PARAMETERS = ("scheduler.stations", "scheduler.kinds")
_FINAL_PHASES = (SchedulerStatus.PHASE_DONE, SchedulerStatus.PHASE_ABORTED)
_METHODS = {DamageEstimate.METHOD_MODEL_BASED: "model-based",
            DamageEstimate.METHOD_MODEL_LESS: "model-less"}


def message_fields(msg) -> dict:
    """A ROS message as a plain dict (headers dropped, arrays as lists, nested
    messages as dicts)."""
    out = {}
    for name in msg.get_fields_and_field_types():
        if name == "header":
            continue
        value = getattr(msg, name)
        if not isinstance(value, (str, bytes, int, float, bool)):
            value = [message_fields(v) if hasattr(v, "get_fields_and_field_types")
                     else v for v in value]
        out[name] = value
    return out


def map_fields(msg: DamageMap) -> dict:
    """A ``DamageMap`` as a plain dict, with its identifiable regions as ``[x0, x1]`` pairs."""
    fields = message_fields(msg)
    fields["identifiable_regions"] = [list(r) for r in identifiable_regions(
        fields["locations"], fields["identifiable"])]
    return fields


def is_plan(overrides: dict | None) -> bool:
    """Whether the scheduler ``overrides`` make the run a plan (stations or kinds given)."""
    return any(name in (overrides or {}) for name in PLAN_PARAMETERS)


@dataclass
class SessionResult:
    """What one interrogation produced."""

    scenario: str
    points: list[dict] = field(default_factory=list)
    estimates: dict[str, dict] = field(default_factory=dict)
    phase: str = "idle"
    timed_out: bool = False
    sim_time: float = 0.0
    steps: int = 0
    wall_time: float = 0.0
    max_abs_displacement: float = 0.0
    plant_faults: list[str] = field(default_factory=list)
    #: "method: reason" of every estimate the detector published as failed.
    estimate_failures: list[str] = field(default_factory=list)
    #: The detector's latest damage map (:func:`map_fields`), None before the first.
    damage_map: dict | None = None
    #: Whether the run waits for a damage map of every point (a plan).
    map_expected: bool = False
    #: Station of the detector's single-station estimate (its ``sensor_location``).
    estimate_station: float = PAPER_STATION
    exit_codes: dict[str, int] = field(default_factory=dict)
    output_dir: str = ""

    @property
    def answered(self) -> bool:
        """The detector's estimate has answered every point it uses so far (the
        flutter points of its own station, :attr:`estimate_station`; a plan's other
        points go to the map only).

        A failed estimate is an answer too (``STATUS_FAILED``, its reason in
        :attr:`failed_estimates`): once the sweep is over the session stops
        instead of waiting for an estimate that will not come. While the sweep
        runs a failure does not stop it (a later point may make the fit possible).
        """
        n = sum(p.get("kind", BoundaryPoint.KIND_HOPF) == BoundaryPoint.KIND_HOPF
                and same_station(p.get("station_position", PAPER_STATION),
                                 self.estimate_station)
                for p in self.points)  # a point without the fields: the paper's station
        return n == 0 or any(e["points_used"] >= n for e in self.estimates.values())

    @property
    def mapped(self) -> bool:
        """The detector's damage map covers every point it fits (Hopf and pitchfork; a
        failed map is an answer too: :attr:`map_failure`); always true of a run that
        expects no map."""
        mappable = sum(p.get("kind", BoundaryPoint.KIND_HOPF) in MAPPED_KINDS
                       for p in self.points)
        return not self.map_expected or (
            self.damage_map is not None and self.damage_map["points_used"] >= mappable)

    @property
    def map_failure(self) -> str:
        """Why the latest damage map failed ('' when it did not, or there is none)."""
        m = self.damage_map
        return m["reason"] if m is not None and m["status"] == DamageMap.STATUS_FAILED else ""

    @property
    def failed_estimates(self) -> dict[str, str]:
        """Method -> reason of every estimator whose latest answer is a failure."""
        return {method: e["reason"] for method, e in self.estimates.items()
                if e.get("status") == DamageEstimate.STATUS_FAILED}

    @property
    def steps_per_second(self) -> float:
        """Closed-loop samples per wall second over the run."""
        return self.steps / self.wall_time if self.wall_time > 0 else math.nan

    def to_dict(self) -> dict:
        return {**asdict(self), "steps_per_second": self.steps_per_second}


class _Watcher:
    """Subscriptions of the watching process, on its own context."""

    def __init__(self, context: Context, result: SessionResult, progress):
        self.node = rclpy.create_node("bifmorph_session", context=context)
        self.result = result
        self.progress = progress
        self.phase = None
        self.points_seen = 0
        n = self.node
        n.create_subscription(BoundaryPoint, topics.BOUNDARY, self._on_point, topics.BOUNDARY_QOS)
        n.create_subscription(DamageEstimate, topics.ESTIMATE, self._on_estimate, ESTIMATE_QOS)
        n.create_subscription(DamageMap, topics.DAMAGE_MAP, self._on_map, DAMAGE_MAP_QOS)
        n.create_subscription(SchedulerStatus, topics.SCHEDULER_STATUS, self._on_status,
                              topics.LATCHED_QOS)
        n.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_plant,
                              topics.LATCHED_QOS)

    def _on_point(self, msg):
        self.result.points.append(message_fields(msg))
        kind = "pitchfork" if msg.kind == BoundaryPoint.KIND_PITCHFORK else "hopf"
        station = f"station {msg.station_position:g} {kind}, " if self.result.map_expected \
            else ""
        self.progress(f"boundary point {len(self.result.points)}: {station}b = {msg.b:g}, "
                      f"a = {msg.a:.3f} [{msg.a_lower:.3f}, {msg.a_upper:.3f}]")

    def _on_map(self, msg):
        self.result.damage_map = map_fields(msg)
        if msg.status == DamageMap.STATUS_FAILED:
            self.progress(f"damage map FAILED ({msg.points_used} points): {msg.reason}")
        else:
            self.progress(f"damage map ({msg.points_used} points): {msg.summary}")

    def _on_estimate(self, msg):
        method = _METHODS.get(msg.method, str(msg.method))
        self.result.estimates[method] = message_fields(msg)
        if msg.status == DamageEstimate.STATUS_FAILED:
            self.result.estimate_failures.append(f"{method}: {msg.reason}")
            self.progress(f"estimate FAILED ({method}, {msg.points_used} points): {msg.reason}")
        else:
            self.progress(f"estimate ({method}, {msg.points_used} points): {msg.summary}")

    def _on_status(self, msg):
        if msg.phase != self.phase:
            self.phase = msg.phase
            self.result.phase = {v: k for k, v in vars(SchedulerStatus).items()
                                 if k.startswith("PHASE_")}.get(msg.phase, "?")[6:].lower()

    def _on_plant(self, msg):
        r = self.result
        r.sim_time, r.steps = msg.sim_time, msg.step
        r.max_abs_displacement = max(r.max_abs_displacement, msg.max_abs_displacement)
        if msg.fault and (not r.plant_faults or r.plant_faults[-1] != msg.fault):
            r.plant_faults.append(msg.fault)

    def finished(self) -> bool:
        """Sweep over, and the detector has answered the last point
        (:attr:`SessionResult.answered`) and, after a completed plan, mapped every
        point (:attr:`SessionResult.mapped`; an aborted plan gets no map)."""
        r = self.result
        return self.phase in _FINAL_PHASES and r.answered and (
            r.mapped or self.phase == SchedulerStatus.PHASE_ABORTED)

    def grace(self) -> float:
        """Wall seconds the detector may take after the last point."""
        waits_for_map = self.phase == SchedulerStatus.PHASE_DONE and not self.result.mapped
        return MAP_GRACE if waits_for_map else ESTIMATE_GRACE


def run_interrogation(scenario: str = "healthy", *, overrides: dict | None = None,
                      without=(), output_dir: Path | None = None, timeout: float = 600.0,
                      domain_id: int | None = None, echo: bool = False,
                      progress=print, expect_map: bool | None = None) -> SessionResult:
    """Run one sweep of the node set on ``scenario`` and return what it found.

    Parameters
    ----------
    scenario : str
        ``healthy`` or a ``config/scenario_<name>.yaml``.
    overrides : dict
        ``{"node.parameter": value}`` on top of the installed defaults.
    without : iterable of str
        Nodes to leave out (e.g. ``("monitor",)``).
    output_dir : Path
        Where node logs go (and the recorder/monitor outputs, when the caller
        points them there through ``overrides``).
    timeout : float
        Wall seconds before the run is stopped as timed out.
    domain_id : int
        ``ROS_DOMAIN_ID`` of the run (default: the environment's).
    expect_map : bool
        Wait, once the plan is done, for the detector's damage map of every point
        (up to :data:`MAP_GRACE`). Default: when ``overrides`` make the run a plan
        (:func:`is_plan`).
    """
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0")) if domain_id is None else domain_id
    result = SessionResult(scenario=scenario, output_dir=str(output_dir or ""),
                           map_expected=is_plan(overrides) if expect_map is None
                           else expect_map,
                           estimate_station=(overrides or {}).get("detector.sensor_location",
                                                                  PAPER_STATION))
    nodes = default_node_set(scenario=scenario, without=without, overrides=overrides)
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    watcher = _Watcher(context, result, progress)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(watcher.node)
    started = time.monotonic()
    last_point_wall = None
    try:
        with Launch(nodes, log_dir=output_dir, echo=echo,
                    env={"ROS_DOMAIN_ID": str(domain_id)}) as launch:
            while not watcher.finished():
                executor.spin_once(timeout_sec=0.1)
                now = time.monotonic()
                if len(result.points) != watcher.points_seen:
                    watcher.points_seen, last_point_wall = len(result.points), now
                if now - started > timeout or (
                        watcher.phase in _FINAL_PHASES and last_point_wall is not None
                        and now - last_point_wall > watcher.grace()):
                    result.timed_out = True
                    progress(f"stopping: timed out after {now - started:.0f} s")
                    break
                dead = {k: v for k, v in launch.exited().items() if k != "recorder"}
                if dead:
                    progress(f"stopping: node(s) exited early: {dead}")
                    break
            else:
                for method, reason in result.failed_estimates.items():
                    progress(f"stopping: the detector's {method} estimate failed on the last "
                             f"point: {reason}")
                if result.map_expected and result.map_failure:
                    progress(f"stopping: the damage map failed: {result.map_failure}")
            result.wall_time = time.monotonic() - started
            for _ in range(5):  # the last status and estimate messages in flight
                executor.spin_once(timeout_sec=0.05)
            result.exit_codes = launch.stop()
    finally:
        executor.shutdown()
        watcher.node.destroy_node()
        rclpy.try_shutdown(context=context)
    return result
