"""The LIFT view of a SUMO network, read from a built ``.net.xml`` (``net_xml``, sumolib's names).

A link is a normal SUMO edge; a movement is a pair of links joined at a junction, with the
length and speed of its internal lane(s) and, if signalized, the fixed-time signal of its
``linkIndex``. Nothing here knows about a particular scenario.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

from ...errors import UserError
from ...sumo_tools import internal_path, road_edges, road_lane_indices, road_lanes, road_movements
from .net_xml import read_net
from .kinematics import speed_change_delay, unstoppable_time
from .priority import DIRECTIONS, MINOR, STOP, Yield, link_indexes, prohibitors
from .signals import Signal


@dataclass(frozen=True, slots=True)
class EdgePart:
    """One SUMO edge of a link: the measures are written per SUMO edge."""

    id: str
    length: float
    lanes: int
    speed: float


@dataclass(frozen=True, slots=True)
class LinkSpec:
    id: str  # the id of its first SUMO edge
    order: int
    length: float  # its edges' lengths added up
    lanes: int  # of its narrowest edge: the headway tau_f / lanes is the narrowest part's
    speed: float  # length / free travel time (internal lanes between its edges included)
    storage: float  # S, real-valued, see ``storage`` and ``read_network``
    space_tt: float  # tau_j * length / l_eff: a space's trip from stop line to upstream end
    predecessors: tuple[str, ...]
    edges: tuple[EdgePart, ...] = ()  # its SUMO edges, upstream first (one but for a merged chain)
    car_lanes: frozenset = frozenset()  # the indices of its last edge's car lanes (movements leave from these)
    stop_offset: float = 0.0  # where its first standing vehicle's front stands before its stop line (m; 0: at it)


@dataclass(frozen=True, slots=True)
class Movement:
    internal_length: float
    internal_time: float  # free travel time over the internal lane(s)
    signal: Signal | None
    turn: bool = False  # SUMO's connection direction is not straight ('s')
    speed: float = math.inf  # its internal lane's free speed (m/s; inf: none)
    headway: float = 0.0  # its own FD's capacity headway per lane, l_eff / speed + tau_j (s)
    # with ``kinematics``, its speed changes as (fast, slow, rate): braking from its link's speed
    # to the slowest of the three, and accelerating from it to its target's; a route spreads
    # what each costs over the links where the vehicle changes speed (``speed_change_spread``)
    braking: tuple[float, float, float] | None = None
    accelerating: tuple[float, float, float] | None = None
    lanes: int = 1  # the lanes of its link it leaves from
    from_lanes: frozenset = frozenset({0})  # their indices
    lane_map: frozenset = frozenset()  # (from lane, to lane) index pairs of its connections
    right: Yield | None = None  # how it yields to other movements (``priority``); None: it does not

    @property
    def delay(self) -> float:
        """The whole time its speed changes cost (``kinematics.speed_change_delay``)."""
        if self.braking is None:
            return 0.0
        (before, slowest, decel), (after, _, accel) = self.braking, self.accelerating
        return speed_change_delay(before, slowest, after, accel, decel)


@dataclass(frozen=True)
class Network:
    links: dict[str, LinkSpec]
    movements: dict[tuple[str, str], Movement] = field(repr=False)
    effective_length: float
    # per link, the signal at its end that a vehicle whose route ends there obeys when the
    # scenario asks for it: that of its straight movement, else of its first signalized one
    route_end_signals: dict[str, Signal] = field(default_factory=dict, repr=False)
    edge_link: dict[str, str] = field(default_factory=dict, repr=False)  # SUMO edge -> its link
    merged: tuple[tuple[str, ...], ...] = ()  # chains of SUMO edges joined into one link
    raised: tuple[str, ...] = ()  # links storing more than k_j L: ``capacity_storage``

    def joins(self, a: str, b: str) -> bool:
        """Whether a vehicle can drive from SUMO edge ``a`` onto SUMO edge ``b``: inside a
        merged chain, or by a movement from the end of ``a``'s link to the start of ``b``'s."""
        la, lb = self.edge_link[a], self.edge_link[b]
        if la == lb:
            ids = [p.id for p in self.links[la].edges]
            return ids.index(b) == ids.index(a) + 1
        return (la, lb) in self.movements and self.links[la].edges[-1].id == a and lb == b

    @property
    def one_vehicle(self) -> tuple[str, ...]:
        """The edges shorter than one vehicle that stand alone (not merged)."""
        return tuple(lid for lid, spec in self.links.items()
                     if len(spec.edges) == 1 and spec.length < self.effective_length)

    def link_route(self, route) -> tuple[str, ...]:
        """A route of SUMO edges as links: the edges of a merged chain become its link."""
        out: list[str] = []
        for edge in route:
            lid = self.edge_link[edge]
            if not out or out[-1] != lid:
                out.append(lid)
        return tuple(out)


def storage(length: float, lanes: int, effective_length: float, stop_offset: float | None = None) -> float:
    """Vehicles a link stores: kinematic-wave theory's k_j L = lanes * L / l_eff, real-valued
    (the engine's receiving condition uses the fraction, so a short link keeps its capacity).

    With a measured ``stop_offset``, a link that ends at a stop line stores what SUMO micro
    stores there, lanes * (floor((L - stop_offset) / l_eff) + 1): the first vehicle stands
    ``stop_offset`` before the line, each further one l_eff behind, and the last counts once
    its front is on the link (see LiftParams). That count stays an integer: it is micro's,
    and on the corridor the real-valued (L - stop_offset) / l_eff + 1 puts the bottleneck
    link L4 about 8 veh/km above micro on every seed (docs/models/lift.md)."""
    if stop_offset is None:
        return lanes * length / effective_length
    if length <= stop_offset:
        return 0.0
    return float(lanes * math.ceil((length - stop_offset) / effective_length - 1e-9))


def read_network(net_file: Path, effective_length: float, tau_j: float, yellow_green: float,
                 stop_offset: float | None = None, routes=None, tau_f: float | None = None,
                 kinematics: tuple[float, float] | None = None, yellow_decel: float | None = None) -> Network:
    """Read links (the net's road edges: their car lanes only), movements between them
    and signal plans from ``net_file``.

    An edge shorter than one vehicle (l_eff) cannot store a vehicle by k_j L. Two rules,
    both kinematic-wave links (``short_edges``): a short edge joined to a neighbour without
    a real choice is merged with it into one link; one that stands alone (a stub between
    the junctions of a cluster, where vehicles choose) keeps its link. ``routes`` (SUMO
    edge tuples), where given, say where vehicles depart and arrive: an edge a route starts
    or ends on is a choice too, so no chain is joined across it.

    With ``tau_f`` (the engines' headway), no link stores fewer than the vehicles that pass
    it at capacity during one free-flow trip from the stop line upstream to its own, lanes
    x ceil((d + L / v) / tau_f), d the longest internal lane into it, and never fewer than
    one vehicle per lane (``capacity_storage``); only links of a few metres reach it. With
    ``kinematics`` (the vehicles' acceleration and deceleration), each movement's ``delay``
    (``kinematics.speed_change_delay``). With ``yellow_decel``, each signalized movement counts as green
    the part of its yellow a vehicle cannot stop in (``kinematics.unstoppable_time``) instead of
    ``yellow_green`` seconds."""
    net = read_net(net_file)
    normal = sorted(road_edges(net), key=lambda e: e.getID())
    roads = {e.getID(): e for e in normal}
    outgoing = {e.getID(): road_movements(e) for e in normal}
    incoming: dict[str, list[str]] = {lid: [] for lid in roads}
    for lid, moves in outgoing.items():
        for target, _ in moves:
            incoming[target.getID()].append(lid)
    groups = sorted(short_edges(roads, outgoing, incoming, effective_length, routes))
    edge_link = {e: group[0] for group in groups for e in group}
    programs = _programs(net)
    movements, route_end_signals, into, indexes = {}, {}, {}, {}
    for group in groups:
        lid, signalized = group[0], []
        for target, connections in outgoing[group[-1]]:
            conn = min(connections, key=lambda c: c.getFromLane().getIndex())
            length, time = internal_path(net, conn)
            speed = length / time if time > 0 else math.inf
            signal = None
            if signal_id(conn, programs):
                phases, offset = programs[conn.getTLSID()]
                used = yellow_green if yellow_decel is None else unstoppable_time(
                    roads[group[-1]].getSpeed(), speed, yellow_decel)
                signal = Signal.from_phases(phases, conn.getTLLinkIndex(), offset, used)
            turn = conn.getDirection() != "s"
            target_link = edge_link[target.getID()]
            node = roads[group[-1]].getToNode()
            if node.getID() not in indexes:
                indexes[node.getID()] = link_indexes(node)
            right = _yield(node, indexes[node.getID()], conn, connections, lid, edge_link, programs)
            braking = accelerating = None
            if kinematics is not None:
                before, after = roads[group[-1]].getSpeed(), target.getSpeed()
                slowest = min(before, speed, after)
                braking, accelerating = (before, slowest, kinematics[1]), (after, slowest, kinematics[0])
            movements[(lid, target_link)] = Movement(
                length, time, signal, turn, speed=speed, headway=effective_length / speed + tau_j, braking=braking,
                accelerating=accelerating,
                lanes=len({c.getFromLane().getIndex() for c in connections}), right=right,
                from_lanes=frozenset(c.getFromLane().getIndex() for c in connections),
                lane_map=frozenset((c.getFromLane().getIndex(), c.getToLane().getIndex()) for c in connections))
            into[target_link] = max(into.get(target_link, 0.0), time)
            if signal is not None:
                signalized.append((turn, signal))
        if signalized:
            route_end_signals[lid] = min(signalized, key=lambda ts: ts[0])[1]
    links, raised = {}, []
    for order, group in enumerate(groups):
        spec = _link(net, [roads[e] for e in group], outgoing, programs, order, effective_length, tau_j,
                     stop_offset, tuple(sorted({edge_link[p] for p in incoming[group[0]]})))
        floor = capacity_storage(spec, into.get(group[0], 0.0), tau_f)
        if floor > spec.storage + 1e-9:
            spec = dataclasses.replace(spec, storage=floor)
            raised.append(group[0])
        links[group[0]] = spec
    return Network(links=links, movements=movements, effective_length=effective_length,
                   route_end_signals=route_end_signals, edge_link=edge_link,
                   merged=tuple(g for g in groups if len(g) > 1), raised=tuple(raised))


def _link(net, edges: list, outgoing: dict, programs: dict, order: int, effective_length: float, tau_j: float,
          stop_offset: float | None, predecessors: tuple) -> LinkSpec:
    """The link of one edge, or of a merged chain: its length, storage and free travel time
    are its edges' and the internal lanes' between them (which vehicles drive and stand on),
    its lanes the narrowest edge's."""
    last = edges[-1]
    # a queue head stands at a stop line only where a signal controls the link's exits;
    # across a plain join the queue runs on at jam spacing
    connections = [c for _, cs in outgoing[last.getID()] for c in cs]
    stop_line = bool(connections) and all(signal_id(c, programs) for c in connections)
    parts = tuple(EdgePart(e.getID(), e.getLength(), road_lanes(e), e.getSpeed()) for e in edges)
    joins = [internal_path(net, _first_connection(outgoing[e.getID()])) for e in edges[:-1]]
    length = sum(p.length for p in parts) + sum(j[0] for j in joins)
    lanes = min(p.lanes for p in parts)
    stored = sum(p.lanes * p.length for p in parts[:-1]) / effective_length + sum(
        min(a.lanes, b.lanes) * j[0] for a, b, j in zip(parts, parts[1:], joins)) / effective_length + storage(
        parts[-1].length, parts[-1].lanes, effective_length, stop_offset if stop_line else None)
    free_time = sum(p.length / p.speed for p in parts) + sum(j[1] for j in joins)
    return LinkSpec(id=parts[0].id, order=order, length=length, lanes=lanes,
                    speed=parts[0].speed if len(parts) == 1 else length / free_time, storage=stored,
                    space_tt=tau_j * length / effective_length, predecessors=predecessors, edges=parts,
                    car_lanes=frozenset(road_lane_indices(last)),
                    stop_offset=stop_offset if stop_line and stop_offset is not None else 0.0)


def capacity_storage(spec: LinkSpec, into: float, tau_f: float | None) -> float:
    """The least a link stores: one vehicle per lane (SUMO counts a vehicle on the edge its
    front is on, so any edge holds one), and with ``tau_f`` what lets it pass its capacity.

    LIFT takes a link's room when a vehicle crosses the stop line upstream and needs the
    m-th vehicle's room from the (m - S)-th exit, never before it, so in free flow at the
    headway tau_f / lanes a link passes its capacity only if floor(S) vehicles cover the trip
    from that stop line to its own, ``into`` (the longest internal lane into it) + L / v:
    S >= lanes ceil((into + L / v) / tau_f). k_j L is far above it on links longer than two
    or three vehicles; a 3 m stub behind a 15 m left-turn lane would otherwise pass one
    vehicle per 2 s, not per tau_f."""
    floor = float(spec.lanes)
    if tau_f is not None:
        floor = max(floor, spec.lanes * math.ceil((into + spec.length / spec.speed) / tau_f - 1e-9))
    return floor


def short_edges(roads: dict, outgoing: dict, incoming: dict, effective_length: float, routes=None) -> list[tuple]:
    """The net's edges grouped into links: every edge alone, but for edges shorter than one
    vehicle (l_eff), each joined with its plain neighbours until the group is one vehicle
    long. Two edges a -> b are plain neighbours when nothing is chosen between them: a leads
    only to b, b is reached only from a, no signal controls the movement, it is no
    turnaround (a dead end's two directions stay apart), and no route ends on a or starts
    on b. Of two plain neighbours the shorter is taken (its density is the
    one the merged link's average stands for best), upstream first on a tie.

    Kinematic-wave theory, for both rules. A merged chain is one link whose storage and
    free travel time are its edges' sums and whose capacity is its narrowest edge's lanes
    / tau_f; measures are split back onto its edges by length (``output.per_edge``). A short
    edge with no plain neighbour (a stub inside a junction cluster: two or more ways in and
    out) keeps its own link: k_j L < 1 per lane cannot hold a vehicle, so it holds one per
    lane (``read_network``), the vehicle whose front is on it and whose body lies on the
    junction's internal lane. Its capacity stays lanes / tau_f: q_c (L / v + L / w) <= lanes
    holds for L < l_eff whenever tau_f >= l_eff / v + tau_j (the FD's capacity condition)."""
    starts = {r[0] for r in routes or ()}
    ends = {r[-1] for r in routes or ()}

    def plain(a: str, b: str) -> bool:
        moves = outgoing[a]
        return (len(moves) == 1 and moves[0][0].getID() == b and incoming[b] == [a] and a not in ends
                and b not in starts and not any(c.getTLSID() or c.getDirection() in "tT" for c in moves[0][1]))

    group_of = {lid: (lid,) for lid in roads}
    for lid in sorted(roads):
        group = group_of[lid]
        while sum(roads[e].getLength() for e in group) < effective_length:
            up = [a for a in incoming[group[0]] if plain(a, group[0]) and group_of[a] != group]
            down = [t.getID() for t, _ in outgoing[group[-1]] if plain(group[-1], t.getID())
                    and group_of[t.getID()] != group]
            options = [(sum(roads[e].getLength() for e in group_of[n]), k, n)
                       for k, n in enumerate(up + down)]
            if not options:
                break
            _, _, neighbour = min(options)
            other = group_of[neighbour]
            group = other + group if neighbour in up else group + other
            for e in group:
                group_of[e] = group
    return sorted(set(group_of.values()))


def _yield(node, indexes: dict, conn, connections, lid: str, edge_link: dict, programs: dict) -> Yield | None:
    """How the movement of ``connections`` (LIFT's signal and state are its first lane's,
    ``conn``) yields at ``node``, from SUMO's right of way (``priority``); None if it does
    not, or has nobody to yield to."""
    permissive, stop = None, False
    if signal_id(conn, programs):
        phases, offset = programs[conn.getTLSID()]
        if not any(state[conn.getTLLinkIndex()] == "g" for _, state in phases):
            return None
        permissive = Signal.of_states(phases, conn.getTLLinkIndex(), offset, {"g"})
    elif conn.getState() in MINOR:
        stop = conn.getState() in STOP
    else:
        return None
    foes = set()
    for c in connections:
        for other in prohibitors(node, indexes, c):
            a, b = edge_link.get(other.getFrom().getID()), edge_link.get(other.getTo().getID())
            if a is not None and b is not None and a != lid:
                foes.add((a, b))
    if not foes:
        return None
    return Yield(DIRECTIONS.get(conn.getDirection(), "straight"), tuple(sorted(foes)), permissive, stop,
                 bool(signal_id(conn, programs)))


def _first_connection(moves):
    """The connection a plain join's vehicles take (its one movement's first lane's)."""
    return min(moves[0][1], key=lambda c: c.getFromLane().getIndex())


def check_routes(network: Network, routes, source: str) -> None:
    """Refuse ``routes`` the engines cannot drive: an edge that is not a link (not a road
    edge: a footpath, a rail), or two edges the network does not connect."""
    for route in routes:
        missing = [e for e in route if e not in network.edge_link]
        if missing:
            raise UserError(f"{source}: a route uses edge {missing[0]!r}, which is not a road edge of the network")
        for a, b in zip(route, route[1:]):
            if not network.joins(a, b):
                raise UserError(f"{source}: a route goes from {a} to {b}, which the network does not connect")


def unusable_greens(network: Network, routes, reaction: float, dt: float,
                    signals_at_route_ends: bool) -> tuple[list[str], list[str]]:
    """The signalized movements ``routes`` take that no green lets a stopped vehicle leave
    by the rules: (never green: its vehicles wait for good, as SUMO's do with teleporting
    off; every green no longer than the start-up ``reaction`` plus one step ``dt``: LIFT
    fits the reaction to it, ``Signal.fitted``), each as "a -> b" or "the end of a"."""
    used = {}
    for route in routes:
        links = network.link_route(route)
        for a, b in zip(links, links[1:]):
            used.setdefault((a, b), network.movements[(a, b)].signal)
        if signals_at_route_ends and links[-1] in network.route_end_signals:
            used.setdefault((links[-1], None), network.route_end_signals[links[-1]])
    never, short = [], []
    for (a, b), signal in sorted(used.items(), key=lambda kv: (kv[0][0], kv[0][1] or "")):
        if signal is None:
            continue
        last = network.links[a].edges[-1].id  # the SUMO edge the movement leaves
        where = f"{last} -> {b}" if b else f"the end of {last}"
        longest = signal.longest_green()
        if longest <= 0:
            never.append(where)
        elif longest <= reaction + dt:
            short.append(where)
    return never, short


def signal_id(conn, programs: dict) -> str:
    """The traffic light whose program (``_programs``) controls ``conn``; "" if none does. A
    light the net has no program for is a rail crossing's or a rail signal's, whose logic
    SUMO builds from the trains it sees: liftbench runs no trains (it refuses rail
    vehicles), so their road links stay open, as in SUMO without trains (an OSM import with
    a railway: Wildau's, in SUMO's public scenarios)."""
    tls = conn.getTLSID()
    return tls if tls in programs else ""


def first_program(tls):
    """The program LIFT and lwr run for a traffic light: its first by id, as fixed-time
    (None if it has none)."""
    programs = tls.getPrograms()
    return programs[sorted(programs)[0]] if programs else None


def _programs(net) -> dict[str, tuple[list[tuple[float, str]], float]]:
    programs = {}
    for tls in net.getTrafficLights():
        chosen = first_program(tls)
        if chosen is None:
            continue
        phases = [(float(p.duration), p.state) for p in chosen.getPhases()]
        programs[tls.getID()] = (phases, float(chosen.getOffset()))
    return programs
