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
LEASE = "controller/lease"
PLANT_STATUS = "plant/status"
SHAPE = "plant/shape"
#: Batches of answered samples (w, w', force) for the monitor (SensorTrace.msg).
TRACE = "plant/trace"
SCHEDULER_STATUS = "scheduler/status"
BOUNDARY = "boundary/points"
ESTIMATE = "detector/estimate"
#: The fused multiple-damage map of every station's points (DamageMap.msg).
DAMAGE_MAP = "detector/damage_map"
CLOCK = "/clock"

START_SWEEP = "scheduler/start"
STOP_SWEEP = "scheduler/stop"
RESET_SWEEP = "scheduler/reset"
SET_DAMAGE_SCENARIO = "plant/set_damage_scenario"

#: The sample/command loop: reliable, because in lockstep a lost message
#: stalls the plant until its timeout. The deep history is for the observers
#: that are not in the loop (scheduler, recorder): a starved one catches up
#: instead of losing samples, which would cut its analysis windows. A
#: reliable writer forgets what its history no longer holds, so the depth is
#: how far an observer may lag: 10,000 is 2.5 s of a 4000 steps/s loop (at
#: 1000 the recorder lost commands at that rate on two busy cores).
LOOP_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10000,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)

#: Latest-value state (gains, status, estimates): a node that (re)starts late
#: gets the last value at once, e.g. a restarted controller gets the current
#: gains and a restarted detector the last estimate. The gains' writer keeps
#: only that one: a history would reach a rejoining controller as a burst that
#: its executor interleaves with samples, answering some with old gains and
#: kicks. Gains change ~1100 samples apart or more, so a recorder loses one only
#: when it stalls across two (and counts it).
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Latched state that changes with the loop: the lease (one per ~30 samples) and
#: the plant's and the scheduler's status (one per 50). Late joiners get it as
#: with LATCHED_QOS, and readers that want only the latest value subscribe with
#: LATCHED_QOS. The writer keeps the last 1000 (7 s of a 4000 steps/s loop) because a
#: reliable writer can resend only what it keeps: a reader process stalled
#: past its transport queue (Fast DDS shared memory: 512 samples of all topics)
#: gets the rest from the writer's history, which at depth 1 holds only the
#: newest (a recorder on two loaded cores lost 111 such messages).
LATCHED_STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Boundary points are the product of a run: every one is kept for late
#: joiners (a restarted detector recovers all points from the scheduler).
BOUNDARY_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

#: Monitoring streams (the deflection shape; the monitor's status readers):
#: volatile, so a late joiner gets nothing stale. The depth is how far the
#: recorder may lag before the writer forgets a message: at 10 it lost shapes
#: behind a 4000 steps/s loop; 100 is 1 s of shapes.
MONITOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

#: ``/clock`` (one per ``clock_decimation`` = 10 samples): every node but the
#: plant runs on it, and a bag replays it. Volatile like the monitoring streams,
#: but as deep as the loop's history in samples (1000 = 10,000 samples): at 100
#: the recorder behind a loop on two loaded cores lost 52 of 4178 in one sweep.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)

#: Topics that carry data from sample 0 on: every recorder the plant waits for
#: must be subscribed to each of them that has a publisher, and the plant's own
#: publishers must have matched every subscriber the graph shows, before sample
#: 0 goes out. Boundary points are kept for late joiners (BOUNDARY_QOS), the
#: estimate comes after the first points, and the deflection shape is a
#: monitoring stream that recordings often leave out.
RECORDED_FROM_START = (SENSOR, COMMAND, CLOCK, PLANT_STATUS,
                       GAINS, SCHEDULER_STATUS)
