"""Topic and service names of the node set, and the QoS each one is used with.

Nodes share nothing but these names, so a rig driver that publishes
``SensorSample`` on :data:`SENSOR` and applies ``ActuatorCommand`` from
:data:`COMMAND` replaces the simulated plant without touching anything else.
All names are relative, so a whole node set can be pushed into a namespace.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SENSOR = "sensor/sample"
COMMAND = "actuator/command"
GAINS = "controller/gains"
PLANT_STATUS = "plant/status"
SHAPE = "plant/shape"
SCHEDULER_STATUS = "scheduler/status"
BOUNDARY = "boundary/points"
ESTIMATE = "detector/estimate"
CLOCK = "/clock"

START_SWEEP = "scheduler/start"
STOP_SWEEP = "scheduler/stop"
RESET_SWEEP = "scheduler/reset"
SET_DAMAGE_SCENARIO = "plant/set_damage_scenario"

#: The sample/command loop: reliable, because in lockstep a lost message
#: stalls the plant until its timeout. The deep history is for the observers
#: that are not in the loop (scheduler, recorder): a starved one catches up
#: instead of losing samples, which would cut its analysis windows.
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

#: Latest-value state (gains, status, estimates): a node that (re)starts late
#: gets the last value at once, e.g. a restarted controller gets the current
#: gains and a restarted detector the last estimate.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Boundary points are the product of a run: every one is kept for late
#: joiners (a restarted detector recovers all points from the scheduler).
BOUNDARY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Monitoring streams (shape, status): losing one is harmless.
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
