"""Write a LIFT run as SUMO would: ``edgeData`` (meandata schema) and ``tripinfo`` XML."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .. import STAY_COLUMNS
from ..tripinfo import Trip, write_tripinfo
from .engine import LiftResult
from .network import Network
from .trajectory import add_stays, empty_row

# A per-period row of a link's table is a list: sampled seconds, distance, stationary time
# (``trajectory``'s first three fields), then the counts.
DEPARTED, ARRIVED, ENTERED, LEFT = range(3, 7)


class EdgeSums:
    """Per link and base period: sampled seconds, distance, stationary time and counts; per
    vehicle: [stationary time, time loss] over its links and the links it reached (for
    tripinfo). Built as the engine runs (it is the engine's ``observer``): a stay is added
    after the vehicle left the link, and at the horizon for those still on one, so visits
    are kept only in a short buffer per link and memory does not grow with the horizon.

    A stay's trajectory needs the exit times of the vehicles ahead of it that were still on
    the link when it arrived; FIFO means they all left before it, so each link keeps only
    the exits that a later arrival may still find ahead. Per link, stays are added in FIFO
    order, in batches (``trajectory.add_stays``, in numpy: one Python pass per stay and
    segment cost as much as the engine itself on a congested grid): a link's batch goes
    when it holds ``BATCH`` stays, and every link's when all of them hold ``HELD`` together,
    so memory stays bounded on any network. Large batches are faster (on the 30k-trip
    10x10 grid, 1024 instead of 256 saved 0.5 s of 3.3)."""

    BATCH = 1024
    HELD = 131072

    def __init__(self, network: Network, period: float, horizon: float, departures):
        self.network, self.period, self.horizon = network, period, horizon
        self.tables: dict[str, dict[int, list]] = {lid: {} for lid in network.links}
        self.per_vehicle = np.zeros((len(departures), 2))  # stationary time, time loss
        self.reached = np.zeros(len(departures), dtype=np.int64)  # links of its route the vehicle got onto
        self._last_leg = np.array([len(d.route) - 1 for d in departures], dtype=np.int64)
        # per link: the exits a later arrival may find ahead, the latest arrival so far, and
        # the visits that left it and are not added yet
        self._state = {lid: [np.empty(0), -math.inf, []] for lid in network.links}
        self._held = 0  # visits in the links' batches

    def exited(self, lid: str, visit) -> None:
        pending = self._state[lid][2]
        pending.append(visit)
        self._held += 1
        if len(pending) >= self.BATCH:
            self._flush(lid, pending)
        elif self._held >= self.HELD:
            for link, (_, _, held) in self._state.items():
                self._flush(link, held)

    def _flush(self, lid: str, pending: list) -> None:
        self._add(lid, pending, False)
        self._held -= len(pending)
        pending.clear()

    def close(self, on_links: dict) -> None:
        """Add the stays not added yet: those that left, then those still on a link at the
        horizon, per link in FIFO order."""
        for lid, visits in on_links.items():
            self._flush(lid, self._state[lid][2])
            self._add(lid, list(visits), True)

    def _add(self, lid: str, visits: list, still_on: bool) -> None:
        if not visits:
            return
        spec, state, horizon, period = self.network.links[lid], self._state[lid], self.horizon, self.period
        if still_on:
            fields = np.array([(v.vehicle, v.leg, v.arrive, math.inf) for v in visits])
        else:
            fields = np.array([(v.vehicle, v.leg, v.arrive, v.exit) for v in visits])
        vehicle, leg = fields[:, 0].astype(np.int64), fields[:, 1].astype(np.int64)
        arrive, exit_ = fields[:, 2], fields[:, 3]
        np.maximum.at(self.reached, vehicle, leg + 1)
        # only stays that began before the horizon count, and only their arrivals drop exits
        seen = np.maximum.accumulate(np.concatenate([[state[1]], np.where(arrive < horizon, arrive, -math.inf)]))[1:]
        end = np.minimum(exit_, horizon)
        table = self.tables[lid]
        standing, distance, state[0] = add_stays(table, state[0], arrive, seen, exit_, end, spec.speed, spec.length,
                                                 self.network.effective_length / spec.lanes, period)
        state[1] = seen[-1]
        counted = arrive < horizon
        np.add.at(self.per_vehicle, (vehicle[counted], 0), standing[counted])
        np.add.at(self.per_vehicle, (vehicle[counted], 1),
                  (end - arrive)[counted] - distance[counted] / spec.speed)
        first = leg == 0
        _tally(table, arrive[counted & first] // period, DEPARTED)
        _tally(table, arrive[counted & ~first] // period, ENTERED)
        left = counted & (exit_ < horizon)
        final = leg == self._last_leg[vehicle]
        _tally(table, exit_[left & final] // period, ARRIVED)
        _tally(table, exit_[left & ~final] // period, LEFT)


class StayLog:
    """``stays.csv`` written as the engine runs (an observer, like ``EdgeSums``): a stay
    when its vehicle leaves the link, those still on a link at the horizon at the end. A
    vehicle comes onto a link when it crosses the stop line upstream (or is admitted),
    as in SUMO's exit times."""

    FLUSH = 8192

    def __init__(self, path: Path, departures):
        self._file = open(path, "w", newline="")
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._writer.writerow(STAY_COLUMNS)
        self._ids = [d.id for d in departures]
        self._rows: list = []

    def exited(self, lid: str, visit) -> None:
        self._rows.append((self._ids[visit.vehicle], lid, f"{visit.entry:.3f}", f"{visit.exit:.3f}"))
        if len(self._rows) >= self.FLUSH:
            self._writer.writerows(self._rows)
            self._rows.clear()

    def close(self, on_links: dict) -> None:
        for lid, visits in on_links.items():
            self._rows += [(self._ids[v.vehicle], lid, f"{v.entry:.3f}", "") for v in visits]
        self._writer.writerows(self._rows)
        self._file.close()


class Observers:
    """Several observers of one engine, called in turn."""

    def __init__(self, *observers):
        self.observers = observers

    def exited(self, lid: str, visit) -> None:
        for observer in self.observers:
            observer.exited(lid, visit)

    def close(self, on_links: dict) -> None:
        for observer in self.observers:
            observer.close(on_links)


def _tally(table: dict, periods: np.ndarray, field: int) -> None:
    """Add one to ``field`` of each period's row, per entry of ``periods``."""
    if not len(periods):
        return
    ks, counts = np.unique(periods.astype(np.int64), return_counts=True)
    for k, c in zip(ks.tolist(), counts.tolist()):
        (table.get(k) or empty_row(table, k))[field] += c


def write_outputs(folder: Path, result: LiftResult, network: Network, sums: EdgeSums, vehicle_length: float,
                  edgedata: str, tripinfo: str) -> None:
    write_edgedata(folder / edgedata, sums.tables, network.links, result.horizon, sums.period, vehicle_length, "lift")
    write_tripinfo(folder / tripinfo, lift_trips(result, network, sums), result.horizon)


def write_edgedata(path: Path, intervals, links, horizon: float, period: float, vehicle_length: float,
                   model: str) -> None:
    """SUMO ``meandata`` XML: every link (a LinkSpec) in every period, from per-link dicts
    period index -> row (a sequence in the row order above). Written one period at a
    time: the whole text of a large network would be the run's memory peak. Links x
    periods elements make it cost more than the engine on a large network, so what does
    not change with the period (the id, an empty link's element) is formatted once."""
    n = int(math.ceil(horizon / period - 1e-9))
    per_link = [(f'        <edge id={quoteattr(lid)} ', spec, intervals[lid]) for lid, spec in links.items()]
    empty = [opening + 'sampledSeconds="0.00" ' + _counts(EMPTY_ROW) + "/>" for opening, _, _ in per_link]
    with open(path, "w") as fh:
        fh.write('<?xml version="1.0" encoding="UTF-8"?>\n\n<meandata>\n')
        for k in range(n):
            begin, end = k * period, min((k + 1) * period, horizon)
            lines = [f'    <interval begin="{begin:.2f}" end="{end:.2f}" id="{model}">']
            for (opening, spec, table), blank in zip(per_link, empty):
                row = table.get(k)
                lines.append(blank if row is None or row[0] <= 0 and not any(row[3:]) else
                             opening + _edge_attributes(spec, row, end - begin, vehicle_length))
            lines.append("    </interval>\n")
            fh.write("\n".join(lines))
        fh.write("</meandata>\n")


EMPTY_ROW = (0.0, 0.0, 0.0, 0, 0, 0, 0)


def _count(value) -> str:
    return str(value) if isinstance(value, int) else f"{value:.3f}"


def _counts(row) -> str:
    return (f'departed="{_count(row[DEPARTED])}" arrived="{_count(row[ARRIVED])}" entered="{_count(row[ENTERED])}" '
            f'left="{_count(row[LEFT])}" laneChangedFrom="0" laneChangedTo="0"')


def _edge_attributes(spec, row, period, vehicle_length) -> str:
    """One ``<edge>`` element's attributes and its end."""
    sampled, dist, waiting = row[0], row[1], row[2]
    if sampled <= 0:
        return f'sampledSeconds="0.00" {_counts(row)}/>'
    density = sampled / (period * spec.length) * 1000.0
    speed = dist / sampled
    occupancy = sampled * vehicle_length / (period * spec.length * spec.lanes) * 100.0
    traveltime = spec.length / speed if speed > 0 else period
    time_loss = sampled - dist / spec.speed
    return (
        f'sampledSeconds="{sampled:.4f}" traveltime="{traveltime:.4f}" '
        f'density="{density:.4f}" laneDensity="{density / spec.lanes:.4f}" occupancy="{occupancy:.4f}" '
        f'waitingTime="{waiting:.4f}" timeLoss="{time_loss:.4f}" speed="{speed:.4f}" '
        f'speedRelative="{speed / spec.speed:.4f}" {_counts(row)}/>'
    )


def route_length(network: Network, route) -> float:
    """Length of a route: its links and the internal lanes between them."""
    internal = sum(network.movements[(a, b)].internal_length for a, b in zip(route, route[1:]))
    return internal + sum(network.links[lid].length for lid in route)


def lift_trips(result: LiftResult, network: Network, sums: EdgeSums):
    """LIFT's trips, one by one; a route's length counts only the links the vehicle
    reached (as SUMO)."""
    lengths = {}  # (route, links reached) -> length: many vehicles share one
    reached, per_vehicle = sums.reached.tolist(), sums.per_vehicle.tolist()
    for i, dep in enumerate(result.departures):
        key = (dep.route, reached[i])
        if key not in lengths:
            lengths[key] = route_length(network, dep.route[: key[1]]) if key[1] else 0.0
        yield Trip(dep.id, dep.vtype, dep.depart, result.entered[i], result.arrived[i], lengths[key], *per_vehicle[i])
