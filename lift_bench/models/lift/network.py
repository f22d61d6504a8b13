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
from .signals import Signal


@dataclass(frozen=True)
class LinkSpec:
    id: str
    order: int
    length: float
    lanes: int
    speed: float
    storage: int  # N_max = lanes * floor(length / l_eff), see ``storage``
    space_tt: float  # tau_j * length / l_eff: a space's trip from stop line to upstream end
    predecessors: tuple[str, ...]


@dataclass(frozen=True)
class Movement:
    internal_length: float
    internal_time: float  # free travel time over the internal lane(s)
    signal: Signal | None


@dataclass(frozen=True)
class Network:
    links: dict[str, LinkSpec]
    movements: dict[tuple[str, str], Movement] = field(repr=False)
    effective_length: float


def storage(length: float, lanes: int, effective_length: float, stop_offset: float | None = None) -> int:
    """Vehicles a link stores: lanes * floor(L / l_eff), or, for a link that ends at a stop
    line and a measured ``stop_offset``, lanes * (floor((L - stop_offset) / l_eff) + 1): the
    first vehicle stands ``stop_offset`` before the line, each further one l_eff behind, and
    the last counts once its front is on the link (see LiftParams)."""
    if stop_offset is None:
        return lanes * math.floor(length / effective_length + 1e-9)
    if length <= stop_offset:
        return 0
    return lanes * (math.ceil((length - stop_offset) / effective_length - 1e-9))


def read_network(net_file: Path, effective_length: float, tau_j: float, yellow_is_green: bool,
                 stop_offset: float | None = None) -> Network:
    """Read links, movements and signal plans from ``net_file``."""
    net = sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)
    normal = [e for e in net.getEdges(withInternal=False)]
    links = {}
    for order, edge in enumerate(sorted(normal, key=lambda e: e.getID())):
        length, lanes = edge.getLength(), edge.getLaneNumber()
        # a queue head stands at a stop line only where a signal controls the link's exits;
        # across a plain join the queue runs on at jam spacing
        connections = [c for cs in edge.getOutgoing().values() for c in cs]
        stop_line = bool(connections) and all(c.getTLSID() for c in connections)
        capacity = storage(length, lanes, effective_length, stop_offset if stop_line else None)
        if capacity < 1:
            raise UserError(
                f"{net_file.name}: edge {edge.getID()} ({length:.2f} m) is shorter than one vehicle "
                f"({effective_length:g} m): LIFT cannot store a vehicle on it"
            )
        links[edge.getID()] = LinkSpec(
            id=edge.getID(), order=order, length=length, lanes=lanes, speed=edge.getSpeed(),
            storage=capacity, space_tt=tau_j * length / effective_length,
            predecessors=tuple(sorted(e.getID() for e in edge.getIncoming() if e.getFunction() == "")),
        )
    programs = _programs(net)
    movements = {}
    for edge in normal:
        for target, connections in sorted(edge.getOutgoing().items(), key=lambda kv: kv[0].getID()):
            conn = min(connections, key=lambda c: c.getFromLane().getIndex())
            length, time = _internal_path(net, conn)
            signal = None
            if conn.getTLSID():
                phases, offset = programs[conn.getTLSID()]
                signal = Signal.from_phases(phases, conn.getTLLinkIndex(), offset, yellow_is_green)
            movements[(edge.getID(), target.getID())] = Movement(length, time, signal)
    return Network(links=links, movements=movements, effective_length=effective_length)


def _programs(net) -> dict[str, tuple[list[tuple[float, str]], float]]:
    programs = {}
    for tls in net.getTrafficLights():
        progs = tls.getPrograms()
        if not progs:
            continue
        program = progs[sorted(progs)[0]]
        phases = [(float(p.duration), p.state) for p in program.getPhases()]
        programs[tls.getID()] = (phases, float(program.getOffset()))
    return programs


def _internal_path(net, conn) -> tuple[float, float]:
    """Length and free travel time of the internal lane chain of a connection (0 if none)."""
    length = time = 0.0
    via = conn.getViaLaneID()
    while via:
        lane = net.getLane(via)
        length += lane.getLength()
        time += lane.getLength() / lane.getSpeed()
        nxt = [c.getViaLaneID() for c in lane.getOutgoing() if c.getViaLaneID()]
        via = nxt[0] if nxt else ""
    return length, time
