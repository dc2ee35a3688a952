# Shipped plan of `bifmorph demo`'s damage map, written by
#   bifmorph plan --stations 5 --period 0.001 --output config/plan_demo.yaml
# bifmorph plan: pitchfork points; criterion: minimax CRB of the level with a
# chi2 separation test, map model error 0.0001; worst level sd 0.002848, cost 20 of 20
plant:
  ros__parameters:
    stations:
    - 0.1
    - 0.35
    - 0.75
    - 0.9
    - 0.95
    sensor_location: 0.1
    actuator_location: 0.1
scheduler:
  ros__parameters:
    stations:
    - 0.1
    - 0.1
    - 0.1
    - 0.35
    - 0.35
    - 0.75
    - 0.9
    - 0.95
    b_values:
    - -10.0
    - 5.0
    - 10.0
    - 5.0
    - 10.0
    - -10.0
    - -10.0
    - -10.0
    kinds:
    - pitchfork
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
    - 0.0005
    - 0.00025
    - 0.00025
    - 0.0005
    - 0.00025
    - 0.001
    expected_a:
    - 363.0856073929038
    - 218.88927226091255
    - 170.82382721691542
    - 24.014604246710547
    - 10.417065842630604
    - 39.015880977363885
    - 180.73298500577062
    - 791.6344667388015
