# 20 % loss over one section at x = 1/2 (paper Fig. 13, the larger damage level).
plant:
  ros__parameters:
    scenario: mid20
    damage_locations: [0.5]
    damage_widths: [0.0125]
    damage_levels: [0.2]
