# The acceptance campaign of issue 14, item 9, as ONE command:
#   bifmorph campaign run bifmorph_nodes/config/campaign_acceptance.yaml --output out/campaign
# (resumable: run it again to continue; `bifmorph campaign summary out/campaign` redoes
# the summary). Every key is shown with its default; see bifmorph_nodes/bifmorph_nodes/tools/campaign/spec.py.
seed: 5151                       # earlier: 1217 (before the noise fix), 2026, 4242 (partial, before the noisy refinement)
# every b is drawn from this grid (the identifier caches its healthy quantities per b)
b_grid: {low: -4.0, high: 4.0, step: 0.5}
# simulated time allowed per scenario (time units)
max_time: 3000.0
# the h = 0.001 group first: its noisy points are the hardest, and a stopped run has them
groups:
  - random: 200
    control_period: 0.001
    b_count: 3                   # b values per scenario, distinct, from b_grid
    damage_count: [0, 2]         # damaged regions, inclusive
    width_sections: [1, 4]       # sections of 1/m per region, inclusive
    level: [0.0, 0.3]            # stiffness loss, uniform
    noise: [0.0, 6.4e-5]         # sensor noise std to choose from: none or 0.1 % of the cycle
    station_fraction: 0.2        # share of regions centred on the sensor/actuator node
  - random: 500
    control_period: 0.0005
    b_count: 2
  # explicit scenarios are a group too, e.g.:
  # - scenarios:
  #     - {control_period: 0.001, b_values: [-2.0, 2.0], noise: 0.0, noise_seed: 0,
  #        damage: [{location: 0.5, width_sections: 1, level: 0.1}]}
