# The paper's multiple-damage case (Section 4.2): 20 % loss over one section at x = 1/2
# and 10 % at x = 1/4 at once. One station at 1/2 sees the first only (the paper: the two
# "are difficult to detect"); a planned multi-station map finds both (issue 15).
plant:
  ros__parameters:
    scenario: multiple
    damage_locations: [0.5, 0.25]
    damage_widths: [0.0125, 0.0125]
    damage_levels: [0.2, 0.1]
