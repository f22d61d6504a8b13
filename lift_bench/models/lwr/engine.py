"""The lwr engine: cumulative curves at both ends of every link, advanced step by step.

No I/O: a Network (``lift.network``, the same reader LIFT uses), departures and the FD
parameters in, cumulative curves and per-vehicle times out. ``step`` holds the semantics:
sending and receiving flows of every link from the curves at t, then every node moves
vehicles, then the demand enters; every curve gets its value at t + dt.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..lift.engine import Departure
from ..lift.network import LinkSpec, Network

EPS = 1e-9
INF = math.inf


def time_step(network: Network, max_step: float, period: float) -> float:
    """The largest step <= max_step, the shortest free travel time and the shortest space
    trip (so every interpolated value is already known), that divides ``period``."""
    shortest = min(min(s.length / s.speed, s.space_tt) for s in network.links.values())
    limit = min(max_step, shortest)
    return period / math.ceil(period / limit - EPS)


@dataclass(eq=False)
class _Link:
    spec: LinkSpec
    capacity: float  # veh/s: lanes / max(tau_f, tau_j + l_eff / v), see LwrEngine
    free_time: float  # L / v
    entry: np.ndarray  # U at stop-line crossings upstream plus admissions: what counts against storage
    origin: np.ndarray  # admissions from the point queue
    down: np.ndarray  # D: crossings of this link's stop line
    sink: np.ndarray  # the part of D whose routes end here
    incoming: list = field(default_factory=list)  # (movement curve, internal time) of each movement in
    lead: float = 0.0  # shortest internal time of the movements in: how early a crossing may use room
    chunks: deque = field(default_factory=deque)  # [amount, vehicle, leg] in entry order
    demand: deque = field(default_factory=deque)  # vehicles whose route starts here, not yet admitted


@dataclass(frozen=True)
class LwrResult:
    """Curves at every step k (time k * dt) and per-vehicle times (None: did not happen)."""

    departures: tuple[Departure, ...]
    dt: float
    horizon: float
    links: dict[str, "LinkCurves"]
    inserted: list
    arrived: list


@dataclass(frozen=True)
class LinkCurves:
    spec: LinkSpec  # storage k_j L and space_tt = L / w, as LIFT reads them without a stop offset
    capacity: float
    upstream: np.ndarray  # arrivals at the physical upstream end (after the internal lane)
    entry: np.ndarray
    origin: np.ndarray
    down: np.ndarray
    sink: np.ndarray


class LwrEngine:
    """The FD of each link comes from the network as LIFT reads it (storage k_j L, space
    trip L / w) and tau_f: capacity min(lanes / tau_f, k_j L / (L / v + L / w)), the second
    being the triangle's lanes / (tau_j + l_eff / v)."""

    def __init__(self, network: Network, departures, tau_f: float, dt: float, horizon: float,
                 signals_at_route_ends: bool = False):
        self.network = network
        self.dt = dt
        self.horizon = horizon
        self.steps = int(round(horizon / dt))
        self.k = 0
        self.signals_at_route_ends = signals_at_route_ends
        self.departures = tuple(departures)
        self.inserted: list = [None] * len(self.departures)
        self.arrived: list = [None] * len(self.departures)
        self._admitted = [0.0] * len(self.departures)
        self._left = [0.0] * len(self.departures)
        n = self.steps + 1
        self.links: dict[str, _Link] = {}
        for lid, spec in network.links.items():
            free_time = spec.length / spec.speed
            self.links[lid] = _Link(
                spec=spec, capacity=min(spec.lanes / tau_f, spec.storage / (free_time + spec.space_tt)),
                free_time=free_time,
                entry=np.zeros(n), origin=np.zeros(n), down=np.zeros(n), sink=np.zeros(n),
            )
        self.moved = {key: np.zeros(n) for key in sorted(network.movements)}
        self.nexts: dict[str, list] = {lid: [] for lid in self.links}
        self.signalized: dict[str, list] = {lid: [] for lid in self.links}
        leads: dict[str, list] = {lid: [] for lid in self.links}
        for (a, b), curve in self.moved.items():
            movement = network.movements[(a, b)]
            self.links[b].incoming.append((curve, movement.internal_time))
            leads[b].append(movement.internal_time)
            self.nexts[a].append(b)
            if movement.signal is not None:
                self.signalized[a].append((b, movement.signal))
        if signals_at_route_ends:
            for lid, signal in network.route_end_signals.items():
                self.signalized[lid].append((None, signal))
        for lid, link in self.links.items():
            if leads[lid]:
                link.lead = max(0.0, min(min(leads[lid]), link.spec.space_tt - dt))
        self.nodes = _nodes(network)
        for index, dep in sorted(enumerate(self.departures), key=lambda iv: (iv[1].depart, iv[0])):
            self.links[dep.route[0]].demand.append(index)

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
        for curve in (*self.moved.values(), *(c for link in self.links.values()
                                              for c in (link.entry, link.origin, link.down, link.sink))):
            curve[k + 1] = curve[k]
        sending = {lid: self._sending(link, t) for lid, link in self.links.items()}
        room = {lid: self._receiving(link, t, link.lead) for lid, link in self.links.items()}
        for incoming in self.nodes:
            self._node(incoming, sending, room, t)
        for lid in sorted(self.links):
            link = self.links[lid]
            if link.demand:
                moved_in = link.entry[k + 1] - link.entry[k]
                self._admit(link, max(0.0, min(self._receiving(link, t, 0.0) - moved_in, room[lid])), t)
        self.k += 1

    def _sending(self, link: _Link, t: float) -> float:
        """Vehicles that would reach the stop line by t + dt at free speed, at most C dt."""
        reached = self.upstream(link, t + self.dt - link.free_time)
        return max(0.0, min(reached - link.down[self.k], link.capacity * self.dt))

    def _receiving(self, link: _Link, t: float, lead: float) -> float:
        """Room by t + dt: the spaces sent back by exits one wave trip ago, at most C dt.

        A vehicle crossing into the link from a junction reaches its upstream end ``lead``
        (the internal lane) later and needs the space only then (as in LIFT); an admitted
        vehicle is there at once (lead 0)."""
        freed = _at(link.down, (t + self.dt + lead - link.spec.space_tt) / self.dt)
        return max(0.0, min(freed + link.spec.storage - link.entry[self.k], link.capacity * self.dt))

    def upstream(self, link: _Link, tau: float) -> float:
        """Vehicles that had reached the link's physical upstream end by time ``tau``."""
        total = _at(link.origin, tau / self.dt)
        for curve, delay in link.incoming:
            total += _at(curve, (tau - delay) / self.dt)
        return total

    # --- nodes ---------------------------------------------------------------------------

    def _node(self, incoming: list[str], sending: dict, room: dict, t: float) -> None:
        """Move vehicles out of the links in ``incoming`` (one junction's approaches)."""
        caps = {lid: self._movement_caps(self.links[lid], t) for lid in incoming}
        offered = {}
        for lid in incoming:
            pieces, total, _ = self._front(self.links[lid], sending[lid], caps[lid])
            if total > EPS:
                offered[lid] = (total, pieces)
        if len(offered) > 1:
            flows = _capacity_proportional(
                {lid: total for lid, (total, _) in offered.items()},
                {lid: _shares(pieces, total) for lid, (total, pieces) in offered.items()},
                room, {lid: self.links[lid].capacity for lid in offered},
            )
        else:
            flows = {lid: total for lid, (total, _) in offered.items()}
        for lid in incoming:
            if lid in flows:
                limits = {nxt: min(caps[lid].get(nxt, INF), room[nxt]) for nxt in self.nexts[lid]}
                if None in caps[lid]:
                    limits[None] = caps[lid][None]
                pieces, total, used = self._front(self.links[lid], flows[lid], limits)
                for nxt, amount in used.items():
                    if nxt is not None:
                        room[nxt] -= amount
                self._move(self.links[lid], pieces, total, t)

    def _movement_caps(self, link: _Link, t: float) -> dict:
        """Per next link (None: the route ends here, if the scenario puts signals there),
        what its signal lets pass this step: capacity times the green share of the step."""
        return {nxt: link.capacity * signal.green_time(t, t + self.dt) for nxt, signal in self.signalized[link.spec.id]}

    def _front(self, link: _Link, total: float, limits: dict):
        """The FIFO prefix of the link's vehicles that may leave: at most ``total``, and at
        most ``limits[next]`` towards each next link; a vehicle that cannot go on blocks
        those behind it. Returns (pieces, amount, amount per next link)."""
        pieces, taken, used = [], 0.0, {}
        for amount, vehicle, leg in link.chunks:
            if taken >= total - EPS:
                break
            route = self.departures[vehicle].route
            nxt = route[leg + 1] if leg + 1 < len(route) else None
            part = min(amount, total - taken, limits.get(nxt, INF) - used.get(nxt, 0.0))
            if part > EPS:
                pieces.append((part, vehicle, leg, nxt))
                used[nxt] = used.get(nxt, 0.0) + part
                taken += part
            if part < amount - EPS:
                break
        return pieces, taken, used

    def _move(self, link: _Link, pieces, total: float, t: float) -> None:
        """Take ``pieces`` off the front of ``link`` and store them downstream (or let them
        leave); the step's outflow is spread evenly over the step for vehicle times."""
        k1, passed = self.k + 1, 0.0
        for part, vehicle, leg, nxt in pieces:
            head = link.chunks[0]
            head[0] -= part
            if head[0] <= EPS:
                link.chunks.popleft()
            passed += part
            link.down[k1] += part
            if nxt is None:
                link.sink[k1] += part
                self._left[vehicle] += part
                if self._left[vehicle] >= 1 - EPS and self.arrived[vehicle] is None:
                    self.arrived[vehicle] = t + self.dt * passed / total
            else:
                down = self.links[nxt]
                self.moved[(link.spec.id, nxt)][k1] += part
                down.entry[k1] += part
                _append(down.chunks, part, vehicle, leg + 1)

    def _admit(self, link: _Link, room: float, t: float) -> None:
        """Admit departed vehicles from the link's point queue, as far as room allows."""
        pieces, end = [], t + self.dt
        for vehicle in link.demand:
            if room <= EPS or self.departures[vehicle].depart > end + EPS:
                break
            part = min(1.0 - self._admitted[vehicle], room)
            pieces.append((part, vehicle))
            room -= part
        total = sum(part for part, _ in pieces)
        passed = 0.0
        for part, vehicle in pieces:
            passed += part
            self._admitted[vehicle] += part
            link.origin[self.k + 1] += part
            link.entry[self.k + 1] += part
            _append(link.chunks, part, vehicle, 0)
            if self._admitted[vehicle] >= 1 - EPS:
                link.demand.popleft()
                self.inserted[vehicle] = t + self.dt * passed / total

    # --- results -------------------------------------------------------------------------

    def result(self) -> LwrResult:
        n = self.k + 1
        steps = np.arange(n) * self.dt

        def upstream(link: _Link) -> np.ndarray:
            total = link.origin[:n].copy()
            for curve, delay in link.incoming:
                total += np.interp(steps - delay, steps, curve[:n], left=0.0)
            return total

        curves = {
            lid: LinkCurves(
                link.spec, link.capacity, upstream(link),
                link.entry[: self.k + 1], link.origin[: self.k + 1], link.down[: self.k + 1], link.sink[: self.k + 1],
            )
            for lid, link in self.links.items()
        }
        return LwrResult(self.departures, self.dt, self.k * self.dt, curves, list(self.inserted), list(self.arrived))

    def queued(self) -> float:
        """Vehicles departed by now and still in a point queue (not yet admitted)."""
        now = self.k * self.dt
        return sum(1.0 - self._admitted[v] for link in self.links.values() for v in link.demand
                   if self.departures[v].depart <= now + EPS)

    def on_network(self) -> float:
        return sum(link.entry[self.k] - link.down[self.k] for link in self.links.values())

    def on_link(self, lid: str) -> float:
        """The vehicles the link's composition holds (its curves say entry - down)."""
        return sum(chunk[0] for chunk in self.links[lid].chunks)

    def left_network(self) -> float:
        return sum(link.sink[self.k] for link in self.links.values())


def _at(curve: np.ndarray, index: float) -> float:
    """A cumulative curve at a fractional step index, linear between steps (0 before 0)."""
    if index <= 0:
        return float(curve[0])
    k = int(index)
    frac = index - k
    if frac <= EPS:
        return float(curve[k])
    return float(curve[k] + frac * (curve[k + 1] - curve[k]))


def _append(chunks: deque, amount: float, vehicle: int, leg: int) -> None:
    if chunks and chunks[-1][1] == vehicle and chunks[-1][2] == leg:
        chunks[-1][0] += amount
    else:
        chunks.append([amount, vehicle, leg])


def _shares(pieces, total: float) -> dict:
    shares: dict = {}
    for part, _, _, nxt in pieces:
        shares[nxt] = shares.get(nxt, 0.0) + part / total
    return shares


def _capacity_proportional(demand: dict, shares: dict, room: dict, weight: dict) -> dict:
    """Tampère et al.'s (2011) node model with capacity-proportional priorities.

    Repeatedly take the most restrictive outgoing link j* (least room per unit of weighted
    demand towards it). Incoming links whose demand fits in their share a_j* * C_i get all
    of it; if none does, every incoming link using j* gets exactly its share, and j* is
    done. FIFO: an incoming link's flow keeps its composition ``shares``. None is the
    network's exit, which never restricts.
    """
    flows: dict = {}
    active = sorted(demand)
    left = {j: room[j] for s in shares.values() for j in s if j is not None}
    outs = sorted(left)
    while active:
        ratio = {}
        for j in outs:
            weighted = sum(weight[i] * shares[i].get(j, 0.0) for i in active)
            if weighted > EPS:
                ratio[j] = max(left[j], 0.0) / weighted
        if not ratio:
            for i in active:
                flows[i] = demand[i]
            break
        worst = min(ratio, key=lambda j: (ratio[j], j))
        users = [i for i in active if shares[i].get(worst, 0.0) > 0]
        fits = [i for i in users if demand[i] <= ratio[worst] * weight[i] + EPS]
        chosen = fits or users
        for i in chosen:
            flows[i] = demand[i] if fits else ratio[worst] * weight[i]
            for j, share in shares[i].items():
                if j is not None:
                    left[j] -= flows[i] * share
        active = [i for i in active if i not in chosen]
        if not fits:
            outs.remove(worst)
    return flows


def _nodes(network: Network) -> list[list[str]]:
    """Links grouped by the junction they lead into: the approaches that share an outgoing
    link compete for it (connected through movements); a link with no movement is alone."""
    parent = {lid: lid for lid in network.links}

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    first_into: dict = {}
    for a, b in sorted(network.movements):
        if b in first_into:
            parent[find(a)] = find(first_into[b])
        else:
            first_into[b] = a
    groups: dict = {}
    for lid in sorted(network.links):
        groups.setdefault(find(lid), []).append(lid)
    return [groups[root] for root in sorted(groups)]
