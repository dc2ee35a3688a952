# 10 % bending-stiffness loss over one section (1.25 % of the length) at x = 1/2,
# the paper's headline case (Hopf point moves 9.7 %, first mode 0.15 %).
plant:
  ros__parameters:
    scenario: mid10
    damage_locations: [0.5]
    damage_widths: [0.0125]
    damage_levels: [0.1]
