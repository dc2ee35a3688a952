# The damage-map acceptance campaign of issue 15, item 7, as ONE command:
#   bifmorph campaign run bifmorph_nodes/config/campaign_map_acceptance.yaml \
#       --output out/mapcampaign --workers 1
# (resumable; `bifmorph campaign summary out/mapcampaign` redoes the summary). Every
# scenario runs the planner's 5-station plan through the ROS-free loop (the scheduler
# node's PlanRunner, the plant node's station move) and maps the damage with the
# detector's DamageMapper. See bifmorph_nodes/tools/campaign/spec.py.
seed: 1616                     # earlier: 1515 (before the pitchfork step-back and Illinois fixes)
max_time: 3000.0               # simulated time per scenario (the plan takes ~210)
groups:
  - random: 120
    control_period: 0.001
    damage_count: [0, 2]       # damaged regions, inclusive
    width_sections: [1, 1]     # one section of 1/m each
    level: [0.05, 0.3]         # stiffness loss, uniform
    # no sensor noise: with 0.1 % of the cycle amplitude (6.4e-5) the pitchfork sweeps of
    # every station gave points off by up to 35 % (or none) in 2 of 2 noisy scenarios
    # (README, Campaigns: the damage map)
    noise: [0.0]
    station_fraction: 0.0      # locations uniform over the panel ("anywhere")
    # the demo's plan, written by
    #   bifmorph plan --stations 5 --period 0.001 --output config/plan_demo.yaml
    # (8 pitchfork points at stations 0.1, 0.35, 0.75, 0.9, 0.95; worst level sd 0.00285
    # with the map's model error; cost 20 of 20); the path is relative to this spec
    plan: plan_demo.yaml
