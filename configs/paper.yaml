# The paper's parameters (tables 1 and 2). MESO tau* are SUMO's net time gaps (s).
corridor:
  micro: &urban_micro {step: 0.25, action_step: 1.0, sigma: 0.0, tau: 1.0}
  meso: &urban_meso
    step: 0.25
    edgelength: 150
    tauff: 1.27
    taufj: 1.27
    taujf: 1.27
    taujj: 1.00
    jam_threshold: -1
    junction_control: true
    tls_penalty: 0
    multi_queue: true
    lane_queue: true
  lift: {tau_f: 1.67, tau_j: 1.00, reaction: 1.0, dt: 0.25}
lanedrop:
  micro: {step: 0.25, action_step: 1.0, sigma: 0.0, tau: 1.0}
  meso:
    step: 0.25
    edgelength: 150
    tauff: 1.07
    taufj: 1.07
    taujf: 1.07
    taujj: 1.00
    jam_threshold: -1
    junction_control: false
    tls_penalty: 0
    multi_queue: true
    lane_queue: true
  lift: {tau_f: 1.22, tau_j: 1.00, reaction: 1.0, dt: 0.25}
# Any other scenario (the grid, a user's own network) gets the corridor's values, the
# paper's parameters for signalized urban streets; and LIFT counts a vehicle on an edge
# until its rear has left it, as SUMO's edgeData counts micro's (rear_on_edge: on a city's
# edges of a few metres a point is hardly ever on them), where the paper's corridor and
# lane drop count points, as kinematic-wave theory does.
default:
  micro: *urban_micro
  meso: *urban_meso
  lift: {tau_f: 1.67, tau_j: 1.00, reaction: 1.0, dt: 0.25, rear_on_edge: true}
