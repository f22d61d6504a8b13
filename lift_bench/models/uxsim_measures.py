"""Edge measures, stays and trips of a UXsim run, from its vehicle logs (``Logs``), in
the SUMO schema every model writes."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import BASE_PERIOD, STAY_COLUMNS
from .lift import Network
from .lift.output import edge_stays, route_length
from .tripinfo import Trip
from .uxsim_network import Plan

STANDING = 0.1  # m/s: below it a vehicle is waiting (SUMO's waitingTime threshold)


@dataclass(frozen=True)
class Logs:
    """What UXsim recorded, per departure (in ``departures`` order): its stays (edge, time
    it came onto the link, time it left or None) and its arrival (None: none); and one row
    per vehicle and time step on a link, by vehicle and time: vehicle, time, link (index in
    the plan), position on the link, speed."""

    stays: list
    arrived: list
    vehicle: np.ndarray
    t: np.ndarray
    link: np.ndarray
    x: np.ndarray
    v: np.ndarray


def edge_sums(logs: Logs, network: Network, layout: Plan, step: float, horizon: float, period: float):
    """(per edge: period index -> edgeData row, see ``lift.output``; per departure:
    [waiting time, time loss]). A row stands for the step from its time on; the distance
    of a step that crosses onto the next link (or ends the trip) is split between the two
    links. Only the part of a link behind its lead-in is the edge, and a vehicle is on it
    while its front (UXsim's position) is: over a step it moves evenly from one logged
    position to the next, and a moving row counts the share of its step past the lead-in,
    a standing one the whole step if it stands past it (UXsim logs a vehicle that entered a
    link at its start, so by the logged position alone it sat a whole step in the lead-in:
    the lane drop's 50 m bottleneck behind an 8.4 m lead-in lost 45 % of its time)."""
    lids = list(layout.links)
    lead = np.array([layout.links[lid].lead_in for lid in lids])
    total = lead + np.array([network.links[lid].length for lid in lids])
    speed = np.array([network.links[lid].speed for lid in lids])[logs.link]
    vehicle, link, x = logs.vehicle, logs.link, logs.x
    n = len(x)
    next_same_vehicle = np.zeros(n, bool)
    next_same_vehicle[:-1] = vehicle[1:] == vehicle[:-1]
    next_same_link = np.zeros(n, bool)
    next_same_link[:-1] = next_same_vehicle[:-1] & (link[1:] == link[:-1])
    arrived = np.array([a is not None for a in logs.arrived], bool)
    leaves = (next_same_vehicle & ~next_same_link) | (~next_same_vehicle & arrived[vehicle])
    x_next = np.where(next_same_link, np.append(x[1:], 0.0), np.where(leaves, total[link], x))
    came_on = np.zeros(n, bool)  # the first row on a link the vehicle crossed onto from another
    came_on[1:] = next_same_vehicle[:-1] & ~next_same_link[:-1]
    t_before = np.append(logs.t[:1], logs.t[:-1])

    def on_edge(position):
        return np.maximum(position - lead[link], 0.0)

    n_periods = int(math.ceil(horizon / period - 1e-9))
    size = len(lids) * n_periods

    def keys(t):
        return link * n_periods + np.minimum(np.floor_divide(t, period).astype(np.int64), n_periods - 1)

    counted = logs.t < horizon
    standing = logs.v < STANDING
    moving = x_next > x
    past = np.clip((x_next - np.maximum(x, lead[link])) / np.where(moving, x_next - x, 1.0), 0.0, 1.0)
    share = np.where(moving, past, x >= lead[link])
    came = came_on & (t_before < horizon)
    sampled = np.bincount(keys(logs.t)[counted], (share * step)[counted], minlength=size)
    distance = (np.bincount(keys(logs.t)[counted], (on_edge(x_next) - on_edge(x))[counted], minlength=size)
                + np.bincount(keys(t_before)[came], on_edge(x)[came], minlength=size))
    waiting = np.bincount(keys(logs.t)[counted & standing & (x >= lead[link])], minlength=size) * step
    per_vehicle = np.zeros((len(logs.stays), 2))
    moved = (x_next - x) + np.where(came_on, x, 0.0)
    np.add.at(per_vehicle[:, 0], vehicle[counted & standing], step)
    np.add.at(per_vehicle[:, 1], vehicle[counted], (step - moved / speed)[counted])
    return _tables(lids, n_periods, sampled, distance, waiting, _counts(logs, lids, n_periods, horizon)), per_vehicle


def _counts(logs: Logs, lids: list, n_periods: int, horizon: float) -> np.ndarray:
    """Departed, arrived, entered and left per (link, period) key, from the stays: a vehicle
    comes onto a link as it enters it (its stop-line crossing upstream), and leaves it as
    it enters the next one or ends its trip."""
    index = {lid: k for k, lid in enumerate(lids)}
    counts = np.zeros((4, len(lids) * n_periods), dtype=np.int64)
    for stays, end in zip(logs.stays, logs.arrived):
        for leg, (lid, t_in, t_out) in enumerate(stays):
            base = index[lid] * n_periods
            if t_in < horizon:
                counts[0 if leg == 0 else 2, base + int(t_in // BASE_PERIOD)] += 1
            if t_out is not None and t_out < horizon:
                last = leg == len(stays) - 1 and end is not None
                counts[1 if last else 3, base + int(t_out // BASE_PERIOD)] += 1
    return counts


def _tables(lids, n_periods, sampled, distance, waiting, counts) -> dict:
    tables = {lid: {} for lid in lids}
    for key in np.flatnonzero((sampled > 0) | counts.any(axis=0)):
        lid, k = divmod(int(key), n_periods)
        tables[lids[lid]][k] = [float(sampled[key]), float(distance[key]), float(waiting[key]),
                                *(int(c) for c in counts[:, key])]
    return tables


def write_stays(path: Path, logs: Logs, departures, horizon: float, network: Network, layout: Plan) -> None:
    """``stays.csv``: per vehicle and edge, when it came onto the link and when it left it
    (empty if still on it at the horizon); a merged chain's link a stay per edge
    (``lift.output.edge_stays``, from the end of its lead-in)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(STAY_COLUMNS)
        for dep, stays in zip(departures, logs.stays):
            for lid, t_in, t_out in stays:
                if t_in >= horizon:
                    continue
                left = t_out if t_out is not None and t_out <= horizon else None
                spec = network.links[lid]
                rows = [(lid, t_in, left)] if len(spec.edges) == 1 else \
                    edge_stays(spec, t_in, t_in + layout.links[lid].lead_in / spec.speed, left, horizon)
                writer.writerows((dep.id, edge, f"{came:.3f}", "" if out is None else f"{out:.3f}")
                                 for edge, came, out in rows)


def trips(logs: Logs, departures, network: Network, per_vehicle: np.ndarray):
    for i, dep in enumerate(departures):
        stays = logs.stays[i]
        inserted = stays[0][1] if stays else None
        yield Trip(dep.id, dep.vtype, dep.depart, inserted, logs.arrived[i],
                   route_length(network, dep.route[: len(stays)]) if stays else 0.0, *per_vehicle[i].tolist())
