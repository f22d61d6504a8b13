# A signalized grid built by SUMO's netgenerate, for networks beyond the paper's two
# scenarios: merges, diverges and turns at every junction. The default runs in seconds on
# two cores; size 10 and vehicles 30000 (with a longer profile) scale it to a city centre.
name: grid
kind: grid
horizon: 3600           # 1 hour
seed: 42
reference: micro
vehicle:
  length: 5.0
  min_gap: 2.5
  startup_delay: 0.75
layout:
  size: 4               # 4 x 4 signalized junctions
  link_length: 200.0
  attach_length: 200.0  # an entry and an exit edge at every fringe junction
  lanes: 1
  speed: 13.89          # 50 km/h
  signals:
    layout: incoming    # one green per approach: no movement yields (opposites: permissive left turns)
    green: 20
    yellow: 3
    all_red: 0
demand:
  vehicles: 4800        # at the peak 450 veh/h per entry edge: queues spill back in the centre
  interval: 600         # the profile's weights, one per 10 minutes
  profile: [1, 2, 3, 3, 2, 1]
  turns: {left: 0.2, straight: 0.6, right: 0.2}
