"""Edge measures and trips of an lwr run, written with the same SUMO-schema writers as LIFT.

Edie's measures follow from the cumulative curves, summed by the engine as it runs
(``LwrEngine._close_period``). Time spent on a link in [t1, t2] is the integral of U(t) -
D(t) (U at the physical upstream end). Distance travelled is integral_0^L [N(x, t2) -
N(x, t1)] dx, with Newell's N(x, t) = min(U(t - x / v), D(t - (L - x) / w) + k_j (L - x))
inside the link (``moskowitz``, here on recorded curves). The fluid model has no standing
vehicles, so ``waitingTime`` is 0.
"""

from __future__ import annotations

import numpy as np

from ..lift.network import Network
from ..lift.output import link_rows, per_edge, route_length, write_edgedata
from ..tripinfo import Trip, write_tripinfo
from .engine import LinkCurves, LwrResult


def moskowitz(curves: LinkCurves, x: np.ndarray, t: float, dt: float, k_j: float) -> np.ndarray:
    """Newell's N(x, t): vehicles that passed position x (m from the upstream end) by t."""
    spec = curves.spec
    steps = np.arange(len(curves.down)) * dt
    wave = spec.length / spec.space_tt
    upstream = np.interp(t - x / spec.speed, steps, curves.upstream, left=0.0)
    downstream = np.interp(t - (spec.length - x) / wave, steps, curves.down, left=0.0)
    return np.minimum(upstream, downstream + k_j * (spec.length - x))


def lwr_trips(result: LwrResult, network: Network) -> list[Trip]:
    """Trips with the free-flow time of the whole route as reference for the time loss."""
    trips = []
    for i, dep in enumerate(result.departures):
        free = sum(network.links[lid].length / network.links[lid].speed for lid in dep.route) + sum(
            network.movements[(a, b)].internal_time for a, b in zip(dep.route, dep.route[1:]))
        start, end = result.inserted[i], result.arrived[i]
        loss = (end if end is not None else result.horizon) - start - free if start is not None else 0.0
        trips.append(Trip(dep.id, dep.vtype, dep.depart, start, end, route_length(network, dep.route), 0.0,
                          max(loss, 0.0)))
    return trips


def write_outputs(folder, result: LwrResult, network: Network, period: float, vehicle_length: float,
                  edgedata: str, tripinfo: str, xml: str | None = None) -> None:
    write_edgedata(folder / edgedata, *per_edge(link_rows(result.tables, network), network), result.horizon, period,
                   vehicle_length, "lwr", folder / xml if xml else None)
    write_tripinfo(folder / tripinfo, lwr_trips(result, network), result.horizon)
