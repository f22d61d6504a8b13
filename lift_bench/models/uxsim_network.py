"""The UXsim network of a SUMO net (``uxsim_model`` says how each part is mapped): a node
per junction, a link per road edge with its lead-in and its signal group, and the routes
UXsim can drive as given."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from ..sumo_tools import road_movements
from .lift import Network
from .lift.network import first_program
from .lift.signals import GREEN, GREEN_OR_YELLOW


@dataclass(frozen=True)
class PeerLink:
    edge: str  # the LIFT link (its first SUMO edge's id)
    start: str  # junction ids
    end: str
    lead_in: float  # m at the link's start before the edge proper: internal lane, and the step's travel
    signal_group: tuple[int, ...]  # phases of ``end``'s signal in which it may leave (() unsignalized)


@dataclass(frozen=True)
class Plan:
    """The UXsim network of a SUMO net: nodes (junction id -> (x, y, phase durations,
    offset), no phases if unsignalized) and links, in the net's edge order; and what it
    approximates: per link whose movements have different greens, the movement whose
    green it runs (``main``); the links lengthened to one step's travel (``lengthened``)."""

    nodes: dict[str, tuple[float, float, tuple[float, ...], float]]
    links: dict[str, PeerLink]
    main: dict[str, str] = field(default_factory=dict)  # link -> the SUMO edge its main movement goes to
    lengthened: tuple[str, ...] = ()


def plan(net_file: Path, network: Network, yellow_is_green: bool, step: float, routes=()) -> Plan:
    """``routes`` (of LIFT links, one per departure) decide a link's main movement: the one most
    of them take."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)
    allowed = GREEN_OR_YELLOW if yellow_is_green else GREEN
    programs = {tls.getID(): first_program(tls) for tls in net.getTrafficLights()}
    taken = Counter((a, b) for route in routes for a, b in zip(route, route[1:]))
    nodes, links, into, main, lengthened = {}, {}, {}, {}, []
    for (_, b), movement in network.movements.items():
        into.setdefault(b, []).append(movement)
    for lid, spec in network.links.items():
        first, last = net.getEdge(lid), net.getEdge(spec.edges[-1].id)
        for junction in (first.getFromNode(), last.getToNode()):
            x, y = junction.getCoord()
            nodes.setdefault(junction.getID(), (x, y, (), 0.0))
        greens = {}  # target -> (tls or None, group), from the connection LIFT's movement uses
        for target, connections in road_movements(last):
            conn = min(connections, key=lambda c: c.getFromLane().getIndex())
            program = programs.get(conn.getTLSID()) if conn.getTLSID() else None
            greens[target.getID()] = (None, ()) if program is None else (conn.getTLSID(), tuple(
                i for i, p in enumerate(program.getPhases()) if p.state[conn.getTLLinkIndex()] in allowed))
        chosen = (None, ())
        if greens:
            # the movement most routes take, else the straight one, else the first by id
            target = min(greens, key=lambda t: (-taken[(lid, network.edge_link[t])],
                                                network.movements[(lid, network.edge_link[t])].turn, t))
            chosen = greens[target]
            if len(set(greens.values())) > 1:
                main[lid] = target
        tls, group = chosen
        if tls is not None:
            program = programs[tls]
            junction = last.getToNode().getID()
            x, y, _, _ = nodes[junction]
            nodes[junction] = (x, y, tuple(float(p.duration) for p in program.getPhases()),
                               float(program.getOffset()))
        lead_in = _lead_in(into.get(lid, []))
        if lead_in + spec.length < spec.speed * step:  # UXsim needs a step on every link: shorter ones lose capacity
            lead_in = spec.speed * step - spec.length
            lengthened.append(lid)
        links[lid] = PeerLink(lid, first.getFromNode().getID(), last.getToNode().getID(), lead_in, group)
    return Plan(nodes, links, main, tuple(lengthened))


def _lead_in(movements) -> float:
    """The internal lane of the movements into a link that counts: the straight one's, else
    the longest."""
    return -min((m.turn, -m.internal_length) for m in movements)[1] if movements else 0.0


def interim_destinations(layout: Plan, departures) -> dict[int, int]:
    """UXsim ends a trip when its vehicle reaches its destination junction, so a route that
    passes that junction before its last link (a dead end's turnaround just before the end:
    out to the dead end and back) would end early. Per such departure (index), the link k
    of its route whose end junction serves as its destination until it gets there: one it
    reaches only once, after the last early pass; -1 where there is none."""
    out = {}
    for i, dep in enumerate(departures):
        ends = [layout.links[e].end for e in dep.route]
        final = ends[-1]
        passes = [j for j, node in enumerate(ends[:-1]) if node == final]
        if not passes:
            continue
        out[i] = next((k for k in range(len(ends) - 2, passes[-1], -1) if ends[k] not in ends[:k]), -1)
    return out


def notes(layout: Plan, network: Network, interim: dict, cpp: bool) -> list[str]:
    """What the plan approximates, in words for the run's notes."""
    out = []
    if layout.main:
        shown = ", ".join(f"{network.links[lid].edges[-1].id} (as ->{t})" for lid, t in list(layout.main.items())[:3])
        out.append(f"uxsim: {len(layout.main)} edge(s) give their movements different greens, which UXsim cannot "
                   f"express (it signals a whole link): each is signalled by its main movement's green (the one most "
                   f"routes take), e.g. {shown}")
    if layout.lengthened:
        shown = ", ".join(layout.lengthened[:3])
        out.append(f"uxsim: {len(layout.lengthened)} edge(s) are shorter than one UXsim step at free speed, which "
                   f"would cut their capacity (a vehicle spends at least a step on a link): each is lengthened to one "
                   f"step in its lead-in, which its measures leave out, e.g. {shown}")
    yielding = sorted(key for key, m in network.movements.items() if m.right is not None)
    if yielding:
        shown = ", ".join(f"{a}->{b}" for a, b in yielding[:3])
        out.append(f"uxsim: {len(yielding)} movement(s) yield in SUMO (permissive greens, minor links, e.g. {shown}); "
                   "UXsim has no yielding: it shares a merge by lanes and lets crossing streams pass unhindered")
    early = sum(1 for k in interim.values() if k < 0 or cpp)
    if early:
        why = "UXsim's C++ core cannot change a trip's destination" if cpp else "no junction on their way could stand in"
        out.append(f"uxsim: {early} trip(s) pass their destination junction before their last edge, where UXsim ends a "
                   f"trip, and {why}: they end there, early")
    return out
