"""The LIFT view of a SUMO network, read from a built ``.net.xml`` with sumolib.

A link is a normal SUMO edge; a movement is a pair of links joined at a junction, with the
length and speed of its internal lane(s) and, if signalized, the fixed-time signal of its
``linkIndex``. Nothing here knows about a particular scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import sumolib

from ...errors import UserError
from ...sumo_tools import internal_path, road_edges, road_lanes, road_movements
from .signals import Signal


@dataclass(frozen=True, slots=True)
class LinkSpec:
    id: str
    order: int
    length: float
    lanes: int
    speed: float
    storage: float  # S = lanes * length / l_eff, real-valued, see ``storage``
    space_tt: float  # tau_j * length / l_eff: a space's trip from stop line to upstream end
    predecessors: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Movement:
    internal_length: float
    internal_time: float  # free travel time over the internal lane(s)
    signal: Signal | None
    turn: bool = False  # SUMO's connection direction is not straight ('s')


@dataclass(frozen=True)
class Network:
    links: dict[str, LinkSpec]
    movements: dict[tuple[str, str], Movement] = field(repr=False)
    effective_length: float
    # per link, the signal at its end that a vehicle whose route ends there obeys when the
    # scenario asks for it: that of its straight movement, else of its first signalized one
    route_end_signals: dict[str, Signal] = field(default_factory=dict, repr=False)


def storage(length: float, lanes: int, effective_length: float, stop_offset: float | None = None) -> float:
    """Vehicles a link stores: kinematic-wave theory's k_j L = lanes * L / l_eff, real-valued
    (the engine's receiving condition uses the fraction, so a short link keeps its capacity).

    With a measured ``stop_offset``, a link that ends at a stop line stores what SUMO micro
    stores there, lanes * (floor((L - stop_offset) / l_eff) + 1): the first vehicle stands
    ``stop_offset`` before the line, each further one l_eff behind, and the last counts once
    its front is on the link (see LiftParams). That count stays an integer: it is micro's,
    and on the corridor the real-valued (L - stop_offset) / l_eff + 1 puts the bottleneck
    link L4 about 8 veh/km above micro on every seed (README, "The LIFT engine")."""
    if stop_offset is None:
        return lanes * length / effective_length
    if length <= stop_offset:
        return 0.0
    return float(lanes * math.ceil((length - stop_offset) / effective_length - 1e-9))


def read_network(net_file: Path, effective_length: float, tau_j: float, yellow_is_green: bool,
                 stop_offset: float | None = None) -> Network:
    """Read links (the net's road edges: their car lanes only), movements between them
    and signal plans from ``net_file``."""
    net = sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)
    normal = road_edges(net)
    roads = {e.getID() for e in normal}
    links = {}
    for order, edge in enumerate(sorted(normal, key=lambda e: e.getID())):
        length, lanes = edge.getLength(), road_lanes(edge)
        # a queue head stands at a stop line only where a signal controls the link's exits;
        # across a plain join the queue runs on at jam spacing
        connections = [c for _, cs in road_movements(edge) for c in cs]
        stop_line = bool(connections) and all(c.getTLSID() for c in connections)
        capacity = storage(length, lanes, effective_length, stop_offset if stop_line else None)
        if capacity < lanes - 1e-9:
            raise UserError(
                f"{net_file.name}: edge {edge.getID()} ({length:.2f} m) is shorter than one vehicle "
                f"({effective_length:g} m): LIFT cannot store a vehicle on it"
            )
        links[edge.getID()] = LinkSpec(
            id=edge.getID(), order=order, length=length, lanes=lanes, speed=edge.getSpeed(),
            storage=capacity, space_tt=tau_j * length / effective_length,
            predecessors=tuple(sorted(e.getID() for e in edge.getIncoming() if e.getID() in roads)),
        )
    programs = _programs(net)
    movements, route_end_signals = {}, {}
    for edge in normal:
        signalized = []
        for target, connections in road_movements(edge):
            conn = min(connections, key=lambda c: c.getFromLane().getIndex())
            length, time = internal_path(net, conn)
            signal = None
            if conn.getTLSID():
                phases, offset = programs[conn.getTLSID()]
                signal = Signal.from_phases(phases, conn.getTLLinkIndex(), offset, yellow_is_green)
            turn = conn.getDirection() != "s"
            movements[(edge.getID(), target.getID())] = Movement(length, time, signal, turn)
            if signal is not None:
                signalized.append((turn, signal))
        if signalized:
            route_end_signals[edge.getID()] = min(signalized, key=lambda ts: ts[0])[1]
    return Network(links=links, movements=movements, effective_length=effective_length,
                   route_end_signals=route_end_signals)


def check_routes(network: Network, routes, reaction: float, dt: float, signals_at_route_ends: bool,
                 source: str) -> None:
    """Refuse ``routes`` the engines cannot drive: an edge that is not a link (not a road
    edge: a footpath, a rail), two edges the network does not connect, or a signal that
    can never let a vehicle go: never green for a movement a route takes, or with every
    green too short for the start-up ``reaction`` plus one step ``dt``. Without this check
    those vehicles would wait forever, or the engine would search the signal's future for
    a usable green."""
    used = {}
    for route in routes:
        missing = [lid for lid in route if lid not in network.links]
        if missing:
            raise UserError(f"{source}: a route uses edge {missing[0]!r}, which is not a road edge of the network")
        for a, b in zip(route, route[1:]):
            if (a, b) not in used:
                movement = network.movements.get((a, b))
                if movement is None:
                    raise UserError(f"{source}: a route goes from {a} to {b}, which the network does not connect")
                used[(a, b)] = movement.signal
        if signals_at_route_ends and route[-1] in network.route_end_signals:
            used.setdefault((route[-1], None), network.route_end_signals[route[-1]])
    for (a, b), signal in sorted(used.items(), key=lambda kv: (kv[0][0], kv[0][1] or "")):
        if signal is None:
            continue
        where = f"the movement {a} -> {b}" if b else f"the end of edge {a}"
        longest = signal.longest_green()
        if longest <= 0:
            raise UserError(f"{source}: {where} is never green: its vehicles would wait forever")
        if longest <= reaction + dt:
            raise UserError(f"{source}: {where} has no green longer than the start-up reaction plus one step "
                            f"({longest:g} s <= {reaction:g} + {dt:g} s): a stopped vehicle could never leave")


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
