# 10 % loss over one section at x = 1/4: with x_s = x_a = 1/2 the boundary barely moves
# (paper Fig. 14), so the detector must say "not identifiable", never "healthy".
plant:
  ros__parameters:
    scenario: quarter10
    damage_locations: [0.25]
    damage_widths: [0.0125]
    damage_levels: [0.1]
