# Shipped plan of `bifmorph demo`'s damage map, written by
#   bifmorph plan --stations 5 --period 0.001 --output config/plan_demo.yaml
# bifmorph plan: pitchfork points; criterion: minimax CRB of the level with a
# chi2 separation test; worst level sd 0.001368, cost 20 of 20
plant:
  ros__parameters:
    stations:
    - 0.1
    - 0.3
    - 0.35
    - 0.4
    - 0.9
    sensor_location: 0.1
    actuator_location: 0.1
scheduler:
  ros__parameters:
    stations:
    - 0.1
    - 0.1
    - 0.3
    - 0.35
    - 0.4
    - 0.4
    - 0.9
    b_values:
    - -10.0
    - 10.0
    - 10.0
    - 10.0
    - -5.0
    - 10.0
    - -10.0
    kinds:
    - pitchfork
    - pitchfork
    - pitchfork
    - pitchfork
    - pitchfork
    - pitchfork
    - pitchfork
    tolerances:
    - 0.001
    - 0.0005
    - 0.00025
    - 0.001
    - 0.00025
    - 0.00025
    - 0.00025
    expected_a:
    - 363.0856073929038
    - 170.82382721691542
    - 12.416699335737935
    - 10.417065842630604
    - 44.646665419920815
    - 10.808306782893302
    - 180.73298500577062
