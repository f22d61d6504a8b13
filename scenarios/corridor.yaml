# Scenario 1 of the paper: a signalized one-way corridor (section "Case study", table 1).
# Six single-lane 110 m links L1..L6 at 12.5 m/s, 15 m intersections J1..J5, a minor street
# M joining at J3 into L4. L4 becomes the bottleneck and its queue spills back to L1.
# The main demand is inserted on a 200 m entry edge L0 (not observed), as the minor demand is
# on M: inserting straight into L1 lets SUMO MESO's insertion fill L1 to jam density
# whatever its headway rules do (127 veh/km), which hides the paper's finding on L1.
name: corridor
kind: corridor
horizon: 10800          # 3 hours
seed: 42
observed_edges: [L1, L2, L3, L4, L5, L6]   # the paper's figure 8
reference: micro        # compare, fd and report judge the others against micro (lwr is shown too)
vehicle:
  length: 5.0
  min_gap: 2.5
  startup_delay: 0.75
layout:
  links: 6
  link_length: 110.0
  intersection_length: 15.0
  speed: 12.5
  minor_length: 200.0
  minor_junction: 3
  entry_length: 200.0
  signals:
    cycle: 60
    offset_step: 5      # green of J_i starts at 5 * (i - 1) s
    plain:              # J1, J2, J4, J5: the paper's 25 s green = 22 s green + 3 s yellow
      - {duration: 22, state: G}
      - {duration: 3, state: y}
      - {duration: 35, state: r}
    merge:              # J3: main (first character) then minor street (second)
      - {duration: 22, state: Gr}
      - {duration: 3, state: yr}
      - {duration: 5, state: rr}
      - {duration: 22, state: rG}
      - {duration: 3, state: ry}
      - {duration: 5, state: rr}
demand:
  interval: 900         # piecewise-constant Poisson rates per 15 minutes (veh/h)
  routes:
    main:
      edges: [L0, L1, L2, L3, L4, L5, L6]
      rates: [250, 300, 400, 450, 500, 500, 450, 350, 300, 250, 200, 200]
    minor:
      edges: [M, L4, L5, L6]
      rates: [100, 150, 250, 350, 450, 450, 300, 200, 150, 100, 100, 50]
