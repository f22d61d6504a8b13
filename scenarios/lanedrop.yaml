# Scenario 2 of the paper: a two-lane motorway with a one-lane bottleneck (table 2).
# E0 (105 m) only lets demand enter; E1 (30 m) and E2 (105 m) are the observed edges; B is
# the 50 m one-lane bottleneck; X a one-lane exit. Left lane has priority at the lane drop.
name: lanedrop
kind: lanedrop
horizon: 3600           # 1 hour
observed_edges: [E0, E1, E2, B]
seed: 42
reference: lwr          # micro's lane changing does not reproduce the merge (see below): judge against LWR
vehicle:
  length: 5.0
  min_gap: 2.5
  startup_delay: 0.75
layout:
  speed: 35.0
  edges:
    - {id: E0, length: 105.0, lanes: 2}
    - {id: E1, length: 30.0, lanes: 2}
    - {id: E2, length: 105.0, lanes: 2}
    - {id: B, length: 50.0, lanes: 1}
    - {id: X, length: 200.0, lanes: 1}
demand:
  # 5-minute rates rising gradually to the two-lane capacity (2 / 1.214 s = 5930 veh/h)
  # in 30 minutes, then a sharp drop to 500 veh/h. The one-lane bottleneck passes about
  # 2800-2965 veh/h in the mesoscopic models, so a queue forms at B after about 15 min,
  # spills back through E2 and E1 into E0 (and into the entry queue), and clears by about
  # 45-50 min. SUMO micro merges the two lanes at only about 1600 veh/h (the paper notes
  # that micro lane changing is not calibrated for this scenario), so in micro the queue
  # forms within 10 minutes and does not clear within the hour.
  interval: 300
  routes:
    through:
      edges: [E0, E1, E2, B, X]
      rates: [1000, 2000, 3000, 4000, 5000, 5900, 500, 500, 500, 500, 500, 500]
