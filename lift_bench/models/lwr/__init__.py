"""lwr: an exact kinematic-wave (LWR) reference, Yperman's link transmission model.

The model, in our words. Every SUMO edge is a link with length L, n lanes, free speed v and
the fundamental diagram LIFT's parameters give: jam density k_j = n / l_eff, backward wave
speed w = l_eff / tau_j and capacity C = n / max(tau_f, tau_j + l_eff / v), i.e. the
trapezoid q(k) = min(v k, C, w (k_j - k)) that ``liftbench fd`` draws. A link is described
by cumulative vehicle numbers at its two ends: U(t) at the upstream end and D(t) at the
stop line. In a step [t, t + dt] it can send S = min(U(t + dt - L/v) - D(t), C dt) and
receive R = min(D(t + dt - L/w) + k_j L - U(t), C dt) (Newell's solution at the two ends;
cumulative curves are interpolated linearly between steps). With dt at most the shortest
free travel time this is exact for LWR with that FD, up to the time resolution dt.

Nodes move min(sending, receiving) subject to:
- FIFO by route: the vehicles at the front of a link (in the order they entered it) decide
  where its outflow goes; a link whose front vehicles cannot go on is blocked behind them.
- Fixed-time signals (the net's first program, like LIFT): a movement's capacity is C times
  the green share of the step, zero in red, no start-up loss (the LWR signal solution).
- Merges: the capacity-proportional node model of Tampère et al. (2011): incoming links
  share a restrictive outgoing link in proportion to their capacities, and a link whose
  sending flow is below its share keeps it all.

Demand: the scenario's own departures enter at their route's first link, after the flow
from upstream links, through a point queue where the link cannot receive them (nothing is
lost). Like LIFT, a vehicle that crosses a stop line counts against the downstream link's
storage at once and reaches its upstream end after the movement's internal lane at free
speed. Vehicles are fluid: a vehicle is a unit of flow that may be split across links, and
it has entered (arrived) when all of it has passed.
"""

from .engine import LwrEngine, LwrResult

__all__ = ["LwrEngine", "LwrResult"]
