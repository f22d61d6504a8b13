"""Write a LIFT run as SUMO would: ``edgeData`` (SUMO's columns, ``edgedata``) and ``tripinfo`` XML."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...edgedata import COUNTS, Writer
from ..tripinfo import Trip, write_tripinfo
from .state import LiftResult
from .network import Network
from .trajectory import DISTANCE, ROW_FIELDS, SAMPLED, LinkRows, RowSums, add_stays

# A per-period row of a link's table is a list: sampled seconds, distance, stationary time
# (``trajectory``'s first three fields), then the counts.
DEPARTED, ARRIVED, ENTERED, LEFT = range(3, 7)


class EdgeSums:
    """Per link and base period: sampled seconds, distance, stationary time and counts; per
    vehicle: [stationary time, time loss] over its links and the links it reached (for
    tripinfo). Built as the engine runs (it is the engine's ``observer``): a stay is added
    after the vehicle left the link, and at the horizon for those still on one, so visits
    are kept only in a short buffer and memory does not grow with the horizon.

    A stay's trajectory needs the exit times of the vehicles ahead of it that were still on
    the link when it arrived; FIFO means they all left before it, so each link keeps only
    the exits that a later arrival may still find ahead. Stays are held until there are
    ``held`` of them, then added together, every link's at once (``trajectory.add_stays``,
    in numpy: one Python pass per stay and segment cost as much as the engine itself on a
    congested grid, and one numpy pass per link made the cost grow with links x flushes).
    ``held`` is HELD, or HELD_PER_LINK per link on a larger network, so memory stays bounded
    by the network and a flush costs the same per stay on any network; they are added
    ``CHUNK`` at a time, which bounds the numpy pass's own arrays."""

    HELD = 65536
    HELD_PER_LINK = 64
    CHUNK = 4096  # stays per numpy pass: its arrays (segments, pieces) are the memory peak

    def __init__(self, network: Network, period: float, horizon: float, departures, stays: "StayLog | None" = None,
                 vehicle_length: float = 0.0):
        self.period, self.horizon = period, horizon
        self.vehicle_length = vehicle_length  # the way a rear counted on a link after the exit covers (m)
        self.stays = stays  # given each batch of stays before they are added (``stays.parquet``)
        self.links = list(network.links)
        self.rows: LinkRows | None = None  # per (link of ``links``, period) with any sum, once closed
        self._rows = RowSums(int(math.ceil(horizon / period)) + 2)
        self.per_vehicle = np.zeros((len(departures), 2))  # stationary time, time loss
        self.reached = np.zeros(len(departures), dtype=np.int64)  # links of its route the vehicle got onto
        self.held = max(self.HELD, self.HELD_PER_LINK * len(self.links))
        self._index = {lid: i for i, lid in enumerate(self.links)}
        specs = [network.links[lid] for lid in self.links]
        self._speed = np.array([spec.speed for spec in specs])
        # where a vehicle's queue ends: its link's stop line, or where micro's first vehicle stands
        # before it (``LinkSpec.stop_offset``; on a stub shorter than it the head stands upstream)
        self._length = np.array([spec.length - spec.stop_offset for spec in specs])
        self._spacing = np.array([network.effective_length / spec.lanes for spec in specs])
        self._last_leg = np.array([len(d.route) - 1 for d in departures], dtype=np.int64)
        # per link: the exits a later arrival may find ahead, and the latest arrival so far
        self._ahead = [np.empty(0)] * len(self.links)
        self._seen = [-math.inf] * len(self.links)
        self._pending: list[tuple] = []  # the stays not added yet, as ``_Stays`` rows

    def exited(self, lid: str, visit) -> None:
        pending = self._pending
        pending.append((self._index[lid], visit.vehicle, visit.leg, visit.entry, visit.arrive, visit.exit, visit.rear))
        if len(pending) >= self.held:
            self._flush(_Stays(pending))
            self._pending = []

    def close(self, on_links: dict) -> None:
        """Add the stays not added yet: those that left, then those still on a link at the
        horizon (in FIFO order: after the link's others)."""
        stays, self._pending = self._pending, []
        for lid, visits in on_links.items():
            i = self._index[lid]
            stays += [(i, v.vehicle, v.leg, v.entry, v.arrive, math.inf, 0.0) for v in visits]
        self._flush(_Stays(stays))
        self.rows = self._rows.rows()
        if self.stays is not None:
            self.stays.close()

    def _flush(self, stays: "_Stays") -> None:
        if self.stays is not None:
            self.stays.write(stays)
        self._add(stays)

    def _add(self, stays: "_Stays") -> None:
        if not len(stays.link):
            return
        order = np.argsort(stays.link, kind="stable")  # per link, in the order they came
        link, vehicle, leg, arrive, exit_, rear = (c[order] for c in (stays.link, stays.vehicle, stays.leg,
                                                                       stays.arrive, stays.exit, stays.rear))
        horizon, period = self.horizon, self.period
        np.maximum.at(self.reached, vehicle, leg + 1)
        # per link: the exits its stays may find ahead; only stays that began before the
        # horizon count, and only their arrivals drop exits
        counted_arrive = np.where(arrive < horizon, arrive, -math.inf)
        touched, starts = np.unique(link, return_index=True)
        first_ahead, own = np.empty(len(link), np.int64), np.empty(len(link), np.int64)
        parts, base = [], 0
        for i, a, b in zip(touched.tolist(), starts.tolist(), [*starts[1:].tolist(), len(link)]):
            ahead = self._ahead[i]
            seen = np.maximum(np.maximum.accumulate(counted_arrive[a:b]), self._seen[i])
            exits = np.concatenate((ahead, exit_[a:b]))
            first_ahead[a:b] = base + np.searchsorted(exits, seen, side="right")
            own[a:b] = base + len(ahead) + np.arange(b - a)
            self._ahead[i] = exits[np.searchsorted(exits, seen[-1], side="right"):]
            self._seen[i] = float(seen[-1])
            parts.append(exits)
            base += len(exits)
        end = np.minimum(exit_, horizon)
        speed, length, spacing, exits = self._speed[link], self._length[link], self._spacing[link], np.concatenate(parts)
        standing, distance = np.empty(len(link)), np.empty(len(link))
        for a in range(0, len(link), self.CHUNK):  # a stay's sums need only its own fields and ``exits``
            b = a + self.CHUNK
            standing[a:b], distance[a:b] = add_stays(self._rows, exits, link[a:b], first_ahead[a:b], own[a:b],
                                                     arrive[a:b], end[a:b], speed[a:b], length[a:b], spacing[a:b],
                                                     period)
        self._add_rears(link, exit_, rear)
        counted = arrive < horizon
        np.add.at(self.per_vehicle, (vehicle[counted], 0), standing[counted])
        np.add.at(self.per_vehicle, (vehicle[counted], 1), (end - arrive)[counted] - distance[counted] / speed[counted])
        first = leg == 0
        left = counted & (exit_ < horizon)
        final = leg == self._last_leg[vehicle]
        for mask, times, field in ((counted & first, arrive, DEPARTED), (counted & ~first, arrive, ENTERED),
                                   (left & final, exit_, ARRIVED), (left & ~final, exit_, LEFT)):
            self._rows.add(link[mask], np.floor_divide(times[mask], period).astype(np.int64), (field, None))
        self._rows.compact()

    def _add_rears(self, link: np.ndarray, exit_: np.ndarray, rear: np.ndarray) -> None:
        """A crossing vehicle's rear still on its link after the exit (``Visit.rear``), as
        SUMO's edgeData counts it: time on the link, and the rear's way, its length (the
        ``rear`` seconds at the mean speed over them), each period its share."""
        on = (rear > 0.0) & (exit_ < self.horizon)
        if not on.any():
            return
        link, lo, rear = link[on], exit_[on], rear[on]
        stop = np.minimum(lo + rear, self.horizon)
        periods = np.floor_divide(lo, self.period).astype(np.int64)
        while True:  # period by period: one or two for any rear shorter than a period
            hi = np.minimum(stop, (periods + 1) * self.period)
            keep = hi > lo
            if not keep.any():
                return
            spent = (hi - lo)[keep]
            self._rows.add(link[keep], periods[keep], (SAMPLED, spent),
                           (DISTANCE, spent / rear[keep] * self.vehicle_length))
            lo, periods = hi, periods + 1


class _Stays:
    """Stays held for ``EdgeSums`` (and its ``StayLog``) as columns: link index, vehicle index,
    leg, came onto the link (stop-line crossing upstream, or admission), reached its upstream
    end, left (inf: still on it at the horizon), its rear's time on it after that (``Visit.rear``). Made from rows (a tuple per stay, appended
    as the engine runs: one call per exit, where six typed appends cost LIFT 5 % on a city)."""

    __slots__ = ("link", "vehicle", "leg", "entry", "arrive", "exit", "rear")

    def __init__(self, rows: list[tuple]):
        table = np.array(rows, dtype=np.float64).reshape(-1, 7)  # indices are exact in float64
        self.link, self.vehicle, self.leg = (table[:, i].astype(np.int64) for i in range(3))
        self.entry, self.arrive, self.exit, self.rear = (np.ascontiguousarray(table[:, i]) for i in range(3, 7))


class StayLog:
    """``stays.parquet``, written as the engine runs from ``EdgeSums``' batches of stays (a
    stay when its vehicle left the link, those still on a link at the horizon at the end).
    A vehicle comes onto a link when it crosses the stop line upstream (or is admitted), as
    in SUMO's exit times; a merged chain's link is a stay per edge (``edge_stays``).

    A batch is one Parquet row group, the ids taken from the id lists in C (``take``):
    formatting a CSV row per stay in Python, and converting the CSV after the run, cost
    LIFT as much as its engine on a city network. The times are the engine's, unrounded."""

    def __init__(self, path: Path, departures, network: Network, horizon: float):
        import pyarrow as pa

        self._pa, self._path, self._writer = pa, path, None
        self._horizon = horizon
        self._ids = pa.array([d.id for d in departures], pa.string())
        links = list(network.links)  # EdgeSums' link order
        self._edges = pa.array([network.links[lid].edges[0].id for lid in links], pa.string())
        self._chains = {i: network.links[lid] for i, lid in enumerate(links) if len(network.links[lid].edges) > 1}

    def write(self, held: "_Stays") -> None:
        """One batch as one row group, in the order its stays came (a chain's stays split
        onto its edges, in place: only those go through Python)."""
        pa = self._pa
        link, vehicle, came, left = held.link, held.vehicle, held.entry, held.exit
        left = np.where(np.isinf(left), np.nan, left)  # still on the link at the horizon
        edge = self._edges.take(pa.array(link))
        chained = np.isin(link, list(self._chains)) if self._chains else np.zeros(len(link), bool)
        if chained.any():
            pieces = [(k, piece) for k in np.flatnonzero(chained).tolist() for piece in edge_stays(
                self._chains[int(link[k])], float(came[k]), held.arrive[k],
                None if math.isnan(left[k]) else float(left[k]), self._horizon)]
            keep = np.flatnonzero(~chained)
            order = np.argsort(np.concatenate((keep, [k for k, _ in pieces])), kind="stable")
            vehicle = np.concatenate((vehicle[keep], [vehicle[k] for k, _ in pieces]))[order]
            came = np.concatenate((came[keep], [c for _, (_, c, _) in pieces]))[order]
            left = np.concatenate((left[keep], [math.nan if l is None else l for _, (_, _, l) in pieces]))[order]
            edge = pa.concat_arrays([edge.filter(pa.array(~chained)),
                                     pa.array([e for _, (e, _, _) in pieces], pa.string())]).take(pa.array(order))
        table = pa.table({"vehicle": self._ids.take(pa.array(vehicle)), "edge": edge,
                          "in": pa.array(came), "out": pa.array(left)})
        if self._writer is None:
            import pyarrow.parquet as pq

            self._writer = pq.ParquetWriter(self._path, table.schema, compression="zstd")
        self._writer.write_table(table)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()


def edge_stays(spec, came: float, arrive: float, exit_: float | None, horizon: float) -> list[tuple]:
    """A stay on a merged chain's link as (SUMO edge, came onto it, left it or None) per
    edge it reached by the horizon: it goes from one edge to the next when its free-speed
    trajectory from its arrival at the link's upstream end reaches the boundary, at the
    latest when it leaves the link (``exit_``, None: still on the link at the horizon)."""
    out, boundary = [], 0.0
    for part in spec.edges[:-1]:
        boundary += part.length
        cross = max(arrive + boundary / spec.speed, came)
        cross = min(cross, horizon if exit_ is None else exit_)
        if exit_ is None and cross >= horizon:  # still on this edge at the horizon
            out.append((part.id, came, None))
            return out
        out.append((part.id, came, cross))
        came = cross
    out.append((spec.edges[-1].id, came, exit_))
    return out


def write_outputs(folder: Path, result: LiftResult, network: Network, sums: EdgeSums, vehicle_length: float,
                  edgedata: str, tripinfo: str, xml: str | None = None) -> None:
    write_edgedata(folder / edgedata, *per_edge(sums.rows, network, sums.vehicle_length), result.horizon, sums.period,
                   vehicle_length, "lift", folder / xml if xml else None)
    write_tripinfo(folder / tripinfo, lift_trips(result, network, sums), result.horizon)


def link_rows(tables: dict, network: Network) -> LinkRows:
    """Per-link tables (link id -> period index -> row, lwr's and uxsim's) as columns, the
    links in ``network.links``' order."""
    link, period, values = [], [], []
    for j, lid in enumerate(network.links):
        table = tables[lid]
        link += [j] * len(table)
        period += table
        values += table.values()
    return LinkRows(np.array(link, np.int64), np.array(period, np.int64),
                    np.array(values, float).reshape(-1, ROW_FIELDS))


def per_edge(rows: LinkRows, network: Network, rear: float = 0.0) -> tuple[dict, LinkRows]:
    """Per SUMO edge: its ``EdgePart`` (in order: a link's edges in its place) and its rows,
    from per-link rows (links in ``network.links``' order). A merged chain's link is split
    by length, as if evenly dense: each edge takes its share of the time spent, the
    distance and the standing time, so that the edges add up to the link; its first edge
    counts the departures and entries, its last the arrivals and exits, and every boundary
    inside the link passes the link's exits (the vehicles leaving the link went through
    all of it).

    With a ``rear`` (the vehicle length of a model that counts a vehicle on an edge until
    its rear has left it, as SUMO's edgeData counts micro's) each edge's share is its length
    plus the rear's over the chain's plus one rear: SUMO counts a vehicle on every edge it
    overlaps, so an edge of 0.2 m holds each passing vehicle for its length, and the edges
    add up to more than the link, as micro's do. Split by length alone, Wildau's 0.2 m
    stubs in chains had 3 veh/km where micro's had 75 to 136."""
    parts, first = {}, []
    for spec in network.links.values():
        first.append(len(parts))
        parts.update((part.id, part) for part in spec.edges)
    first = np.array(first, np.int64)
    chains = [(j, spec) for j, spec in enumerate(network.links.values()) if len(spec.edges) > 1]
    if not chains:
        return parts, LinkRows(first[rows.link], rows.period, rows.values)
    chained = np.isin(rows.link, [j for j, _ in chains])
    links, periods, values = [first[rows.link[~chained]]], [rows.period[~chained]], [rows.values[~chained]]
    for j, spec in chains:
        mine = rows.link == j
        table, period = rows.values[mine], rows.period[mine]
        through = table[:, LEFT] + table[:, ARRIVED]
        last, edges_length = len(spec.edges) - 1, sum(p.length for p in spec.edges)
        for i, part in enumerate(spec.edges):
            split = np.zeros_like(table)
            # the internal lanes between: their share too
            split[:, :3] = table[:, :3] * ((part.length + rear) / (edges_length + rear))
            split[:, DEPARTED] = table[:, DEPARTED] if i == 0 else 0.0
            split[:, ARRIVED] = table[:, ARRIVED] if i == last else 0.0
            split[:, ENTERED] = table[:, ENTERED] if i == 0 else through
            split[:, LEFT] = table[:, LEFT] if i == last else through
            links.append(np.full(len(table), first[j] + i, np.int64))
            periods.append(period)
            values.append(split)
    return parts, LinkRows(np.concatenate(links), np.concatenate(periods), np.concatenate(values))


def write_edgedata(path: Path, links: dict, rows: LinkRows, horizon: float, period: float, vehicle_length: float,
                   model: str, xml: Path | None = None) -> None:
    """SUMO's edgeData columns (``edgedata.Writer``; with ``xml`` its XML too): every link
    (a LinkSpec or EdgePart, ``links`` by id) in every period, from ``rows`` (indices into
    ``links``' order): each period is a few numpy operations over the links, not a Python
    pass over links x periods."""
    ids = list(links)
    specs = [links[lid] for lid in ids]
    length = np.array([s.length for s in specs], dtype=float)
    lanes = np.array([s.lanes for s in specs], dtype=float)
    free = np.array([s.speed for s in specs], dtype=float)
    n = int(math.ceil(horizon / period - 1e-9))
    order = np.argsort(rows.period, kind="stable")
    keys, where, values = rows.period[order], rows.link[order], rows.values[order]
    bounds = np.searchsorted(keys, np.arange(n + 1))
    writer = Writer(path, ids, model, xml)
    try:
        for k in range(n):
            begin, end = k * period, min((k + 1) * period, horizon)
            table = np.zeros((len(ids), ROW_FIELDS))
            table[where[bounds[k]:bounds[k + 1]]] = values[bounds[k]:bounds[k + 1]]
            writer.add(begin, end, _measures(table, end - begin, length, lanes, free, vehicle_length))
    finally:
        writer.close()


def _measures(table: np.ndarray, period: float, length, lanes, free, vehicle_length: float) -> dict:
    """SUMO's edgeData measures of one period from rows (sampled seconds, distance, standing
    time, departed, arrived, entered, left); NaN where SUMO leaves them out (no vehicle)."""
    sampled, dist, waiting = table[:, 0], table[:, 1], table[:, 2]
    on = sampled > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        speed = np.where(on, dist / sampled, np.nan)
        density = np.where(on, sampled / (period * length) * 1000.0, np.nan)
        out = {
            "sampledSeconds": np.where(on, sampled, 0.0),
            "traveltime": np.where(speed > 0, length / speed, np.where(on, period, np.nan)),
            "density": density,
            "laneDensity": density / lanes,
            "occupancy": np.where(on, sampled * vehicle_length / (period * length * lanes) * 100.0, np.nan),
            "waitingTime": np.where(on, waiting, np.nan),
            "timeLoss": np.where(on, sampled - dist / free, np.nan),
            "speed": speed,
            "speedRelative": speed / free,
        }
    for i, c in enumerate(COUNTS):
        out[c] = table[:, 3 + i]
    return out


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
