"""The lwr engine: cumulative curves at both ends of every link, advanced step by step.

No I/O: a Network (``lift.network``, the same reader LIFT uses), departures and the FD
parameters in, per-period edge measures and per-vehicle times out. ``step`` holds the
semantics: sending and receiving flows of every link from the curves at t, then every node
moves vehicles, then the demand enters; every curve gets its value at t + dt.

The curves of all links (and of every movement's flow) are rows of numpy arrays, and only
the last ``history`` steps are kept (a ring): the sending and receiving flows look back one
free travel time and one space trip, the measures of a period at its end as far. So a
step's cost is a few numpy passes over the links plus the node model of the junctions
where something can move, and memory does not grow with the horizon. With ``record``, the
whole curves are kept too (``LwrResult.links``), for tests and analysis of small networks.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..lift.state import Departure
from ..lift.network import LinkSpec, Network
from .node import EPS, NO_LINK, capacity_proportional, nodes, shares, yield_capacity

# a vehicle's remainder below this is no longer split off: its rounding errors (the curves
# and the links' compositions add its parts in other orders) would leave a sliver of it
# behind for good, and the vehicle would never arrive
SLIVER = 1e-6
INF = math.inf
POINTS = 33  # points along a link for the distance integral (trapezoid rule)


def time_step(network: Network, max_step: float, period: float, min_step: float = 0.0) -> float:
    """The largest step <= max_step, the shortest free travel time and the shortest space
    trip of the links at least one vehicle long (so every interpolated value is already
    known), that divides ``period``; never below ``min_step`` (links faster than it are
    cells, see ``cell``)."""
    regular = [s for s in network.links.values() if s.length >= network.effective_length] or network.links.values()
    shortest = min(min(s.length / s.speed, s.space_tt) for s in regular)
    limit = max(min(max_step, shortest), min(min_step, max_step))
    return period / math.ceil(period / limit - EPS)


def cell(spec: LinkSpec, dt: float, tau_f: float) -> LinkSpec:
    """A link shorter than one step's travel as lwr runs it: a cell, as in the cell
    transmission model. Its free travel and its space trip take at least one step (the
    explicit scheme knows the curves only up to t), so a vehicle takes one step through
    it; its storage is at least what its capacity brings in over both, so it does not
    cut the capacity lanes / tau_f."""
    free_time = spec.length / spec.speed
    if free_time >= dt - EPS and spec.space_tt >= dt - EPS:
        return spec
    free_time, space_tt = max(free_time, dt), max(spec.space_tt, dt)
    return dataclasses.replace(spec, speed=spec.length / free_time, space_tt=space_tt,
                               storage=max(spec.storage, spec.lanes / tau_f * (free_time + space_tt)))


@dataclass(frozen=True)
class LwrResult:
    """Per-period measures of every link (``period`` s), per-vehicle times (None: did not
    happen), and with ``record`` the whole curves at every step k (time k * dt)."""

    departures: tuple[Departure, ...]
    dt: float
    horizon: float
    tables: dict[str, dict[int, list]]  # link -> period index -> row (``lift.output``'s order)
    inserted: list
    arrived: list
    links: dict[str, "LinkCurves"] = dataclasses.field(default_factory=dict)  # with ``record`` only


@dataclass(frozen=True)
class LinkCurves:
    spec: LinkSpec  # storage k_j L and space_tt = L / w, as LIFT reads them without a stop offset
    capacity: float
    upstream: np.ndarray  # arrivals at the physical upstream end (after the internal lane)
    entry: np.ndarray
    origin: np.ndarray
    down: np.ndarray
    sink: np.ndarray


class _Ring:
    """Rows of cumulative curves, the last ``size`` steps of each (step k in column k % size)."""

    def __init__(self, rows: int, size: int):
        self.size = size
        self.data = np.zeros((rows, size))

    def now(self, k: int) -> np.ndarray:
        return self.data[:, k % self.size]

    def at(self, index: np.ndarray) -> np.ndarray:
        """Each row's curve at its fractional step ``index`` (one per row, or a row of
        them per row), linear between steps (0 before step 0)."""
        index = np.maximum(index, 0.0)
        base = np.floor(index)
        frac = index - base
        frac[frac <= EPS] = 0.0
        i0 = base.astype(np.int64) % self.size
        rows = np.arange(len(index)).reshape((-1,) + (1,) * (index.ndim - 1))
        v0 = self.data[rows, i0]
        return v0 + frac * (self.data[rows, (i0 + 1) % self.size] - v0)


class LwrEngine:
    """The FD of each link comes from the network as LIFT reads it (storage k_j L, space
    trip L / w) and tau_f: capacity min(lanes / tau_f, k_j L / (L / v + L / w)), the second
    being the triangle's lanes / (tau_j + l_eff / v)."""

    def __init__(self, network: Network, departures, tau_f: float, dt: float, horizon: float,
                 signals_at_route_ends: bool = False, period: float | None = None, record: bool = False,
                 movement_speeds: bool = False, gaps: dict | None = None, major_window: float = 30.0,
                 curves: dict | None = None):
        self.network = network
        self.dt = dt
        self.horizon = horizon
        self.steps = int(round(horizon / dt))
        self.k = 0
        self.departures = tuple(departures)
        self.inserted: list = [None] * len(self.departures)
        self.arrived: list = [None] * len(self.departures)
        self._admitted = [0.0] * len(self.departures)
        self._left = [0.0] * len(self.departures)
        self.ids = sorted(network.links)
        index = {lid: i for i, lid in enumerate(self.ids)}
        self.specs = [cell(network.links[lid], dt, tau_f) for lid in self.ids]
        n = len(self.ids)
        self.free_time = np.array([s.length / s.speed for s in self.specs])
        self.space_tt = np.array([s.space_tt for s in self.specs])
        keys = sorted(network.movements)
        self.move_index = {(index[a], index[b]): j for j, (a, b) in enumerate(keys)}
        self.move_src = np.array([index[a] for a, _ in keys], dtype=np.int64)
        self.move_dst = np.array([index[b] for _, b in keys], dtype=np.int64)
        self.move_delay = np.array([network.movements[key].internal_time for key in keys])
        self.nexts: list[list[int]] = [[] for _ in range(n)]
        self.signalized: list[list] = [[] for _ in range(n)]
        # per link, its movements whose own capacity is below the link's: (next, its
        # capacity, its Yield or None, the movement rows it yields to, its capacity per lane
        # against their flow, lanes)
        self.limited: list[list] = [[] for _ in range(n)]
        for (a, b), j in sorted(self.move_index.items(), key=lambda kv: kv[1]):
            self.nexts[a].append(b)
            movement = network.movements[keys[j]]
            if movement.signal is not None:
                self.signalized[a].append((b, movement.signal))
            own = movement.lanes / max(tau_f, movement.headway) if movement_speeds else INF
            right = movement.right if gaps is not None else None
            if right is not None:
                foes = [self.move_index[(index[x], index[y])] for x, y in right.foes if (index[x], index[y]) in
                        self.move_index]
                self.limited[a].append((b, own, right, foes, yield_capacity(right.kind, gaps, curves or {}),
                                        movement.lanes))
            elif own < INF:
                self.limited[a].append((b, own, None, [], None, movement.lanes))
        # the flow of each movement a yielding one yields to (veh/s), a moving average over
        # ``major_window``: Harders' formula (and a capacity curve) takes a stream's mean flow,
        # and a fluid stream made of vehicles comes in pulses (over one step, a gap or a
        # vehicle at capacity)
        self.watched = np.array(sorted({j for links in self.limited for entry in links for j in entry[3]}),
                                dtype=np.int64)
        self.major_rate = np.zeros(len(keys))
        self.major_weight = min(1.0, dt / major_window)
        if signals_at_route_ends:
            for lid, signal in network.route_end_signals.items():
                self.signalized[index[lid]].append((NO_LINK, signal))
        # how early a crossing may use room: the shortest internal time of the movements in
        into = np.full(n, INF)
        np.minimum.at(into, self.move_dst, self.move_delay)
        into = np.where(np.isfinite(into), into, 0.0)
        self.lead = np.maximum(0.0, np.minimum(into, self.space_tt - dt))
        # a link passes lanes / tau_f in free flow only if it stores what comes in over its
        # free trip and its space's trip back, and over the part of the internal lane into it
        # that the lead (capped so that D is known) leaves out; only links of a few metres
        # store less by k_j L (``lift.network.capacity_storage``)
        lanes = np.array([s.lanes for s in self.specs], dtype=float)
        self.storage = np.maximum([s.storage for s in self.specs],
                                  lanes / tau_f * (into - self.lead + self.free_time + self.space_tt))
        self.capacity = np.minimum(lanes / tau_f, self.storage / (self.free_time + self.space_tt))
        self.group_of, self.groups = nodes(n, self.move_src, self.move_dst)
        self.period = period or horizon
        self.per = int(round(self.period / dt))
        lag = max(float(np.max(self.free_time, initial=0.0)) + float(np.max(self.move_delay, initial=0.0)),
                  float(np.max(self.space_tt, initial=0.0)))
        size = int(math.ceil(lag / dt)) + 3
        self.entry, self.origin, self.down, self.sink = (_Ring(n, size) for _ in range(4))
        self.moved = _Ring(len(keys), size)
        self.chunks: list[deque] = [deque() for _ in range(n)]  # [amount, vehicle, leg] in entry order
        self.demand: list[deque] = [deque() for _ in range(n)]  # vehicles whose route starts here, waiting
        self.routes = [tuple(index[lid] for lid in dep.route) for dep in self.departures]
        for i, dep in sorted(enumerate(self.departures), key=lambda iv: (iv[1].depart, iv[0])):
            self.demand[self.routes[i][0]].append(i)
        self._due = [(self.departures[d[0]].depart, i) for i, d in enumerate(self.demand) if d]
        heapq.heapify(self._due)
        self._ready: set[int] = set()  # links whose first waiting vehicle has departed
        # the measures: per link, the current period's sums and the curves at its start
        self.tables: dict[str, dict[int, list]] = {lid: {} for lid in self.ids}
        self._sampled = np.zeros(n)
        self._on_before = np.zeros(n)
        self._x = np.linspace(0.0, 1.0, POINTS)[None, :] * np.array([s.length for s in self.specs])[:, None]
        self._k_j = np.array([s.lanes / network.effective_length for s in self.specs])
        self._speed = np.array([s.speed for s in self.specs])[:, None]
        self._mark = self._boundary()
        self._record = [] if record else None

    # --- stepping ------------------------------------------------------------------------

    def run(self, progress=None, report_every: float = 60.0) -> LwrResult:
        every = max(1, int(round(report_every / self.dt)))
        while self.k < self.steps:
            self.step()
            if progress is not None and self.k % every == 0:
                progress(self.k * self.dt)
        return self.result()

    def step(self) -> None:
        """Advance every curve from t = k dt to t + dt."""
        k, dt = self.k, self.dt
        t = k * dt
        c0, c1 = k % self.entry.size, (k + 1) % self.entry.size
        for ring in (self.entry, self.origin, self.down, self.sink, self.moved):
            ring.data[:, c1] = ring.data[:, c0]
        sending = np.clip(self.upstream((t + dt - self.free_time) / dt) - self.down.now(k), 0.0, self.capacity * dt)
        room = self._receiving(t, self.lead)
        sending_list, room_list = sending.tolist(), room.tolist()
        for group in sorted({self.group_of[i] for i in np.flatnonzero(sending > EPS).tolist()}):
            self._node(self.groups[group], sending_list, room_list, t)
        if self._due or self._ready:
            self._admit_all(t, room_list)
        if len(self.watched):
            w = self.watched
            passed = (self.moved.data[w, c1] - self.moved.data[w, c0]) / dt
            self.major_rate[w] += (passed - self.major_rate[w]) * self.major_weight
        self.k += 1
        self._sampled += 0.5 * dt * (self._on_before + (on := self._on_link(self.k)))
        self._on_before = on
        if self.k % self.per == 0 or self.k == self.steps:
            self._close_period()
        if self._record is not None:
            self._record.append(self._columns(self.k))

    def upstream(self, index: np.ndarray) -> np.ndarray:
        """Per link, the vehicles that had reached its physical upstream end by the step
        ``index`` (fractional; one per link, or a row of them per link): admissions, and
        crossings into it one internal lane earlier."""
        delay = (self.move_delay / self.dt).reshape((-1,) + (1,) * (index.ndim - 1))
        into = self.moved.at(index[self.move_dst] - delay)
        if index.ndim == 1:
            return self.origin.at(index) + np.bincount(self.move_dst, into, minlength=len(self.ids))
        total = self.origin.at(index)
        np.add.at(total, self.move_dst, into)
        return total

    def _receiving(self, t: float, lead: np.ndarray) -> np.ndarray:
        """Room by t + dt: the spaces sent back by exits one wave trip ago, at most C dt.

        A vehicle crossing into the link from a junction reaches its upstream end ``lead``
        (the internal lane) later and needs the space only then (as in LIFT); an admitted
        vehicle is there at once (lead 0)."""
        freed = self.down.at((t + self.dt + lead - self.space_tt) / self.dt)
        return np.clip(freed + self.storage - self.entry.now(self.k), 0.0, self.capacity * self.dt)

    def _on_link(self, k: int) -> np.ndarray:
        """Vehicles between the physical upstream end and the stop line at step k."""
        return self.upstream(np.full(len(self.ids), float(k))) - self.down.now(k)

    # --- nodes ---------------------------------------------------------------------------

    def _node(self, incoming: list[int], sending: list, room: list, t: float) -> None:
        """Move vehicles out of the links in ``incoming`` (one junction's approaches)."""
        caps = {i: self._movement_caps(i, t) for i in incoming}
        offered = {}
        for i in incoming:
            pieces, total, _ = self._front(i, sending[i], caps[i])
            if total > EPS:
                offered[i] = (total, pieces)
        if len(offered) > 1:
            flows = capacity_proportional(
                {i: total for i, (total, _) in offered.items()},
                {i: shares(pieces, total) for i, (total, pieces) in offered.items()},
                room, {i: float(self.capacity[i]) for i in offered},
            )
        else:
            flows = {i: total for i, (total, _) in offered.items()}
        for i in incoming:
            if i in flows:
                limits = {nxt: min(caps[i].get(nxt, INF), room[nxt]) for nxt in self.nexts[i]}
                if NO_LINK in caps[i]:
                    limits[NO_LINK] = caps[i][NO_LINK]
                pieces, total, used = self._front(i, flows[i], limits)
                for nxt, amount in used.items():
                    if nxt != NO_LINK:
                        room[nxt] -= amount
                self._move(i, pieces, total, t)

    def _movement_caps(self, i: int, t: float) -> dict:
        """Per next link (NO_LINK: the route ends here, if the scenario puts signals there),
        what its movement lets pass this step: capacity (the link's, or the movement's own
        where it is lower: its FD at its internal lane's speed, and while it yields its
        gap-acceptance capacity against its foes' flow, ``major_rate``: Harders' or its kind's
        capacity curve) times the green share of the step."""
        capacity = float(self.capacity[i])
        caps = {}
        for nxt, own, right, foes, per_lane, lanes in self.limited[i]:
            cap = min(capacity, own)
            if right is not None and right.at(t):
                major = float(sum(self.major_rate[j] for j in foes))
                cap = min(cap, lanes * per_lane(major))
            caps[nxt] = cap * self.dt
        for nxt, signal in self.signalized[i]:
            caps[nxt] = caps.get(nxt, capacity * self.dt) * signal.green_time(t, t + self.dt) / self.dt
        return caps

    def _front(self, i: int, total: float, limits: dict):
        """The FIFO prefix of the link's vehicles that may leave: at most ``total``, and at
        most ``limits[next]`` towards each next link; a vehicle that cannot go on blocks
        those behind it. Returns (pieces, amount, amount per next link)."""
        pieces, taken, used = [], 0.0, {}
        for amount, vehicle, leg in self.chunks[i]:
            if taken >= total - EPS:
                break
            route = self.routes[vehicle]
            nxt = route[leg + 1] if leg + 1 < len(route) else NO_LINK
            part = min(amount, total - taken, limits.get(nxt, INF) - used.get(nxt, 0.0))
            if part > EPS:
                pieces.append((part, vehicle, leg, nxt))
                used[nxt] = used.get(nxt, 0.0) + part
                taken += part
            if part < amount - EPS:
                break
        return pieces, taken, used

    def _move(self, i: int, pieces, total: float, t: float) -> None:
        """Take ``pieces`` off the front of link ``i`` and store them downstream (or let
        them leave); the step's outflow is spread evenly over the step for vehicle times."""
        c1 = (self.k + 1) % self.entry.size
        chunks, passed = self.chunks[i], 0.0
        down, sink, entry, moved = self.down.data, self.sink.data, self.entry.data, self.moved.data
        for part, vehicle, leg, nxt in pieces:
            head = chunks[0]
            head[0] -= part
            if head[0] <= SLIVER:
                part += head[0]
                chunks.popleft()
            passed += part
            down[i, c1] += part
            if nxt == NO_LINK:
                sink[i, c1] += part
                self._left[vehicle] += part
                if self._left[vehicle] >= 1 - SLIVER and self.arrived[vehicle] is None:
                    self.arrived[vehicle] = t + self.dt * passed / total
            else:
                moved[self.move_index[(i, nxt)], c1] += part
                entry[nxt, c1] += part
                _append(self.chunks[nxt], part, vehicle, leg + 1)

    def _admit_all(self, t: float, room: list) -> None:
        """Admit departed vehicles at their route's first link, after the through flow, as far
        as its room allows (and the receiving condition without the internal lane's lead)."""
        end = t + self.dt
        while self._due and self._due[0][0] <= end + EPS:
            self._ready.add(heapq.heappop(self._due)[1])
        if not self._ready:
            return
        k1 = (self.k + 1) % self.entry.size
        receiving = self._receiving(t, np.zeros(len(self.ids)))
        entry = self.entry.data
        for i in sorted(self._ready):
            moved_in = entry[i, k1] - entry[i, self.k % self.entry.size]
            self._admit(i, max(0.0, min(float(receiving[i]) - moved_in, room[i])), t)
            demand = self.demand[i]
            if not demand:
                self._ready.discard(i)
            elif self.departures[demand[0]].depart > end + EPS:
                self._ready.discard(i)
                heapq.heappush(self._due, (self.departures[demand[0]].depart, i))

    def _admit(self, i: int, room: float, t: float) -> None:
        """Admit departed vehicles from link ``i``'s point queue, as far as ``room`` allows."""
        pieces, end = [], t + self.dt
        for vehicle in self.demand[i]:
            if room <= EPS or self.departures[vehicle].depart > end + EPS:
                break
            part = min(1.0 - self._admitted[vehicle], room)
            if 1.0 - self._admitted[vehicle] - part <= SLIVER:
                part = 1.0 - self._admitted[vehicle]
            pieces.append((part, vehicle))
            room -= part
        total = sum(part for part, _ in pieces)
        passed, c1 = 0.0, (self.k + 1) % self.entry.size
        for part, vehicle in pieces:
            passed += part
            self._admitted[vehicle] += part
            self.origin.data[i, c1] += part
            self.entry.data[i, c1] += part
            _append(self.chunks[i], part, vehicle, 0)
            if self._admitted[vehicle] >= 1 - SLIVER:
                self.demand[i].popleft()
                self.inserted[vehicle] = t + self.dt * passed / total

    # --- measures ------------------------------------------------------------------------

    def _boundary(self) -> tuple:
        """What a period's measures difference at its ends, at the current step: Newell's
        N(x, t) = min(U(t - x / v), D(t - (L - x) / w) + k_j (L - x)) at points x along every
        link, and the counts (departed, arrived, entered, left)."""
        k, x = self.k, self._x
        length = x[:, -1:]
        upstream = self.upstream(k - x / self._speed / self.dt)
        downstream = self.down.at(k - (length - x) / (length / self.space_tt[:, None]) / self.dt)
        newell = np.minimum(upstream, downstream + self._k_j[:, None] * (length - x))
        up_now = self.upstream(np.full(len(self.ids), float(k)))
        origin, sink, down = self.origin.now(k).copy(), self.sink.now(k).copy(), self.down.now(k).copy()
        return newell, origin, sink, up_now - origin, down - sink

    def _close_period(self) -> None:
        """Write the period that ends now into ``tables``: time spent (the integral of U - D),
        distance (the integral of N(x, t2) - N(x, t1) over the link), and the counts."""
        p = (self.k - 1) // self.per
        mark = self._boundary()
        (n0, o0, s0, a0, l0), (n1, o1, s1, a1, l1) = self._mark, mark
        distance = np.maximum(np.trapezoid(n1 - n0, self._x, axis=1), 0.0)
        for i in np.flatnonzero((self._sampled > 0) | (o1 > o0) | (s1 > s0) | (a1 > a0) | (l1 > l0)).tolist():
            self.tables[self.ids[i]][p] = [float(self._sampled[i]), float(distance[i]), 0.0, float(o1[i] - o0[i]),
                                           float(s1[i] - s0[i]), float(a1[i] - a0[i]), float(l1[i] - l0[i])]
        self._sampled[:] = 0.0
        self._mark = mark

    # --- results -------------------------------------------------------------------------

    def _columns(self, k: int) -> tuple:
        return tuple(ring.now(k).copy() for ring in (self.entry, self.origin, self.down, self.sink, self.moved))

    def result(self) -> LwrResult:
        return LwrResult(self.departures, self.dt, self.k * self.dt, self.tables, list(self.inserted),
                         list(self.arrived), self._curves() if self._record is not None else {})

    def _curves(self) -> dict[str, LinkCurves]:
        columns = [tuple(np.zeros(r.data.shape[0]) for r in (self.entry, self.origin, self.down, self.sink,
                                                              self.moved))] + self._record
        entry, origin, down, sink, moved = (np.stack([c[f] for c in columns], axis=1) for f in range(5))
        steps = np.arange(entry.shape[1]) * self.dt
        upstream = origin.copy()
        for j, b in enumerate(self.move_dst.tolist()):
            upstream[b] += np.interp(steps - self.move_delay[j], steps, moved[j], left=0.0)
        return {lid: LinkCurves(self.specs[i], float(self.capacity[i]), upstream[i], entry[i], origin[i], down[i],
                                sink[i]) for i, lid in enumerate(self.ids)}

    def queued(self) -> float:
        """Vehicles departed by now and still in a point queue (not yet admitted)."""
        now = self.k * self.dt
        return sum(1.0 - self._admitted[v] for demand in self.demand for v in demand
                   if self.departures[v].depart <= now + EPS)

    def on_network(self) -> float:
        return float(np.sum(self.entry.now(self.k) - self.down.now(self.k)))

    def stored(self, lid: str) -> float:
        """The vehicles the link's curves hold now: entered less passed the stop line."""
        i = self.ids.index(lid)
        return float(self.entry.now(self.k)[i] - self.down.now(self.k)[i])

    def on_link(self, lid: str) -> float:
        """The vehicles the link's composition holds (its curves say ``stored``)."""
        return sum(chunk[0] for chunk in self.chunks[self.ids.index(lid)])

    def left_network(self) -> float:
        return float(np.sum(self.sink.now(self.k)))


def _append(chunks: deque, amount: float, vehicle: int, leg: int) -> None:
    if chunks and chunks[-1][1] == vehicle and chunks[-1][2] == leg:
        chunks[-1][0] += amount
    else:
        chunks.append([amount, vehicle, leg])
