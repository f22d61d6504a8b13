"""LIFT: our mesoscopic link transmission model (Ni et al.), on any SUMO network.

The model, in our words. Every SUMO edge is a link with length L, n lanes, free speed v
and storage S = n * L / l_eff, kinematic-wave theory's k_j L (or, with a measured stop offset
o of the first standing vehicle, micro's count n * (floor((L - o) / l_eff) + 1) on links that
end at a signal). A link holds its vehicles in one FIFO queue; each vehicle carries its
*ready time*, when it would reach the stop line at free speed. Each time a vehicle crosses
the stop line it leaves a space behind that travels back to the upstream end in space_tt =
tau_j * L / l_eff (the backward wave speed w = l_eff / tau_j). A link accepts a vehicle when
tau_f / n has passed since its last entry and LTM's receiving condition holds: entries <=
exits one space trip earlier + S, with the fraction of S used between exits (see
``state.Link.entry_supply``) — so a queue spills back upstream exactly at the kinematic-wave
speed, which is what MESO misses, and a link at capacity passes n / tau_f whatever its length.

The head vehicle of a link crosses the stop line at the earliest time that satisfies all
of: its ready time; tau_f / n after the previous exit; its movement's signal is green (and,
if it waited at red, a reaction time after the green onset); and the next link on its route
accepts it (by the time the vehicle reaches it). A vehicle whose route ends leaves freely
(unless the scenario puts signals at route ends). Crossing means being stored on the next
link at once; its free travel time there is the internal lane of the movement (read from
the net, e.g. the corridor's 15 m intersections) plus L / v. Merging links compete by
earliest supply; a diverging link blocks behind its head (FIFO). Optional, off by default:
a turning headway ``tau_turn`` and ``startup_headways`` after a green onset (the features
of the authors' code).

Time advances in steps of dt (the SUMO step, 0.25 s): in each step all due exits run in
order of earliest supply, then all due admissions from the origins' demand queues. With dt
= 0 the same rules run as an exact continuous-time event model (the original LIFT).
"""

from .engine import Engine
from .network import Network, check_routes, read_network, unusable_greens
from .state import Departure, LiftResult

__all__ = ["Departure", "Engine", "LiftResult", "Network", "check_routes", "read_network", "unusable_greens"]
