# Defaults of the bifmorph node set (the paper's panel, Section 4.2).
# Use with `ros2 run bifmorph_nodes <node> --ros-args --params-file bifmorph.yaml`;
# each node reads its own section. Nondimensional units as in the paper.
# The panel every node models (plant simulates it, detector and monitor predict
# its boundary): shared by all nodes through the wildcard section.
# One clock: every node runs on the plant's simulated /clock (1 s = 1 tau) and
# stamps its headers with it; the plant IS the clock (and the replay, which
# republishes a bag's /clock), so it keeps the system clock.
/**:
  ros__parameters:
    use_sim_time: true
    sections: 80                 # m
    flow_velocity: 100.0         # lambda
    inplane_load: -9.8696044010893586   # R_x = -pi^2
    poisson_ratio: 0.252         # nu
    mass_ratio: 0.01             # mu/M
    sensor_location: 0.5         # x_s
    actuator_location: 0.5       # x_a
    control_period: 0.0005       # h: sampled Hopf point 0.37 % from the continuous one

plant:
  ros__parameters:
    use_sim_time: false          # the plant publishes /clock
    model: panel
    stations: [0.5]              # collocated sensor/actuator pairs (x); active: the one at x_a
    scenario: healthy
    damage_locations: [0.0]      # healthy: one region of level 0
    damage_widths: [0.0125]
    damage_levels: [0.0]
    substeps: 1
    mode: lockstep
    command_timeout: 1.0         # wall s without a command -> SAFE
    sensor_noise: 0.0
    hard_displacement_limit: 1.0 # |w| that trips the plant (W/h)
    shape_period: 0.04           # tau between plant/shape messages (five per flutter period)
    status_period: 0.05
    clock_decimation: 10

controller:
  ros__parameters:
    a: 0.0
    b: 0.0
    beta: 0.0
    gamma: 0.0
    force_limit: .inf
    enabled: true
    displacement_limit: 0.5      # |w(x_s)| above which the force is cut (W/h)

scheduler:
  ros__parameters:
    b_values: [-4.0, -2.0, 0.0, 2.0, 4.0]
    stations: [0.0]              # station of each b; [0.0]: wherever the plant is
    strategy: margin             # or ramp: the paper's fixed increments
    autostart: true
    amplitude_limit: 0.3         # |w(x_s)| at which the scheduler cuts the feedback (soft layer)
    on_limit: recover

detector:
  ros__parameters:
    baseline_file: ""            # JSON points of a healthy run, for the model-less estimate
    min_points: 1

replay:
  ros__parameters:
    use_sim_time: false          # it republishes the bag's /clock

recorder:
  ros__parameters:
    output_directory: out/bags
    compression: zstd

monitor:
  ros__parameters:
    sink: save                   # spawn | connect | serve | save
    path: out/bifmorph.rrd
