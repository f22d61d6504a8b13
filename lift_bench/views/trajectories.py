"""Vehicle trajectories along a route, for the time-space diagram: micro's from its FCD
output (recorded when a run is asked for it, ``run --trajectories``), LIFT's from its stays
and the trajectory LIFT's edge measures integrate (``models.lift.trajectory``).

A path is an array of (time s, distance m along the route) points of one vehicle while it
is on the route's edges or the junctions between them; a vehicle that leaves the route and
comes back onto it gives one path per visit.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..models.lift import read_network
from ..models.stays import read as read_stays
from .route import Route


def fcd_paths(fcd: Path, route: Route) -> list[np.ndarray]:
    """Micro's paths from SUMO FCD output (``lane`` and ``pos`` per vehicle and second). A
    vehicle on a junction's internal lane is drawn there only once it comes out onto the
    route's next edge (one that turns off the route is not)."""
    index = {edge: i for i, edge in enumerate(route.edges)}
    open_paths: dict[str, list] = {}  # vehicle -> its points on the route so far
    last: dict[str, int] = {}  # vehicle -> index of the route edge it was last on
    internal: dict[str, list] = {}  # vehicle -> its points on a junction after that edge
    done: list[np.ndarray] = []

    def close(vehicle: str) -> None:
        points = open_paths.pop(vehicle, None)
        internal.pop(vehicle, None)
        if points and len(points) > 1:
            done.append(np.array(points))

    time, seen_now, seen_before = 0.0, set(), set()
    for event, element in ET.iterparse(fcd, events=("start", "end")):
        if element.tag == "timestep":
            if event == "start":
                time, seen_now = float(element.get("time")), set()
            else:
                for vehicle in seen_before - seen_now:  # arrived, or left the network
                    close(vehicle)
                seen_before = seen_now
                element.clear()
            continue
        if element.tag != "vehicle" or event != "end":
            continue
        vehicle, lane, pos = element.get("id"), element.get("lane"), float(element.get("pos"))
        seen_now.add(vehicle)
        edge = lane.rsplit("_", 1)[0]
        if edge in index:
            i = index[edge]
            if vehicle in open_paths and last[vehicle] == i - 1:
                open_paths[vehicle] += internal.pop(vehicle, [])
            elif vehicle in open_paths and last[vehicle] != i:
                close(vehicle)
            open_paths.setdefault(vehicle, []).append((time, route.starts[i] + pos))
            last[vehicle] = i
        elif edge.startswith(":") and vehicle in open_paths and last[vehicle] + 1 < len(route.edges):
            i = last[vehicle]
            y = min(route.ends[i] + pos, route.starts[i + 1])
            internal.setdefault(vehicle, []).append((time, y))
        else:
            close(vehicle)
    for vehicle in list(open_paths):
        close(vehicle)
    return done


def lift_paths(stays: Path, net: Path, effective_length: float, route: Route, horizon: float,
               step: float = 1.0) -> list[np.ndarray]:
    """LIFT's paths from its stays (``models.stays``). On a link a vehicle drives at free
    speed from its arrival at the upstream end (its stop-line crossing upstream plus the junction's
    internal lane, at free speed) until it reaches the queue, then stands at jam spacing
    behind the vehicles still ahead of it, moving up as each crosses the stop line; it is
    sampled every ``step`` s and at its arrival and exit. Across a junction it moves
    evenly from one stop line to the next link's upstream end."""
    network = read_network(net, effective_length, tau_j=1.0, yellow_green=0.0)  # geometry only
    table = read_stays(stays)
    table["out"] = table["out"].fillna(np.inf)
    table = table.sort_values(["vehicle", "in"], kind="stable")
    previous = table.groupby("vehicle", sort=False)["edge"].shift()
    table["arrive"] = table["in"] + [network.movements[(p, e)].internal_time if isinstance(p, str) else 0.0
                                     for p, e in zip(previous, table["edge"])]
    pieces: dict[str, list] = {}  # vehicle -> [(route index, points), ...]
    for i, edge in enumerate(route.edges):
        on = table[table["edge"] == edge].sort_values(["out", "in"], kind="stable")
        spec = network.links[edge]
        for vehicle, points in zip(on["vehicle"], _link_positions(
                on["arrive"].to_numpy(), on["out"].to_numpy(), spec.speed, spec.length,
                effective_length / spec.lanes, horizon, step)):
            if len(points):
                pieces.setdefault(vehicle, []).append((i, points + np.array([0.0, route.starts[i]])))
    paths = []
    for visits in pieces.values():
        visits.sort(key=lambda v: v[0])
        current = [visits[0][1]]
        for (i, _), (j, points) in zip(visits, visits[1:]):
            if j != i + 1:
                paths.append(np.concatenate(current))
                current = []
            current.append(points)  # the junction between them: a straight line
        paths.append(np.concatenate(current))
    return paths


def _link_positions(arrive: np.ndarray, exit_: np.ndarray, speed: float, length: float, spacing: float,
                    horizon: float, step: float) -> list[np.ndarray]:
    """Per stay of one link, in FIFO order (exit times non-decreasing, inf for a vehicle
    still on it), its (time, position) points from its arrival to its exit or the horizon.
    A stay finds ahead the earlier ones that had not left by the latest arrival so far
    (``trajectory.add_stays``'s rule)."""
    seen = np.maximum.accumulate(arrive)
    first_ahead = np.searchsorted(exit_, seen, side="right")
    out = []
    for i in range(len(arrive)):
        end = min(exit_[i], horizon)
        if end < arrive[i]:
            out.append(np.empty((0, 2)))
            continue
        t = np.unique(np.concatenate([np.arange(np.ceil(arrive[i] / step) * step, end, step), [arrive[i], end]]))
        ahead = np.maximum(i - np.maximum(first_ahead[i], np.searchsorted(exit_, t, side="right")), 0)
        x = np.minimum(speed * (t - arrive[i]), length - ahead * spacing)
        out.append(np.column_stack([t, np.maximum(x, 0.0)]))
    return out
