"""LIFT: our mesoscopic link transmission model (Ni et al.), on any SUMO network.

The model, in our words. Every SUMO edge is a link with length L, n lanes, free speed v
and storage N_max = n * floor(L / l_eff) (or, with a measured stop offset o of the first
standing vehicle, n * (floor((L - o) / l_eff) + 1), as SUMO micro stores). A link holds
its vehicles in one FIFO queue; each vehicle carries its *ready time*, when it would reach the stop line at free speed. Each time
a vehicle crosses the stop line it leaves a space behind that travels back to the upstream
end in space_tt = tau_j * L / l_eff (the backward wave speed w = l_eff / tau_j). A link
accepts a vehicle when tau_f / n has passed since its last entry and the vehicles on it plus
the spaces still travelling back number fewer than N_max — so a queue spills back upstream
exactly at the kinematic-wave speed, which is what MESO misses.

The head vehicle of a link crosses the stop line at the earliest time that satisfies all
of: its ready time; tau_f / n after the previous exit; its movement's signal is green (and,
if it waited at red, a reaction time after the green onset); and the next link on its route
accepts it. A vehicle whose route ends leaves freely. Crossing means being stored on the
next link at once; its free travel time there is the internal lane of the movement (read
from the net, e.g. the corridor's 15 m intersections) plus L / v. Merging links compete by
earliest supply; a diverging link blocks behind its head (FIFO).

Time advances in steps of dt (the SUMO step, 0.25 s): in each step all due exits run in
order of earliest supply, then all due admissions from the origins' demand queues. With dt
= 0 the same rules run as an exact continuous-time event model (the original LIFT).
"""

from .engine import Departure, Engine, LiftResult
from .network import Network, read_network

__all__ = ["Departure", "Engine", "LiftResult", "Network", "read_network"]
