"""The UXsim network of a SUMO net (``uxsim_model`` says how each part is mapped): a node
per junction, a link per road edge with its lead-in and its signal group, and the routes
UXsim can drive as given."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..sumo_tools import road_movements
from .lift import Network
from .lift.network import first_program
from .lift.signals import GREEN, GREEN_OR_YELLOW


@dataclass(frozen=True)
class PeerLink:
    edge: str
    start: str  # junction ids
    end: str
    lead_in: float  # m of internal lane at the link's start, before the edge proper
    signal_group: tuple[int, ...]  # phases of ``end``'s signal in which it may leave (() unsignalized)


@dataclass(frozen=True)
class Plan:
    """The UXsim network of a SUMO net: nodes (junction id -> (x, y, phase durations,
    offset), no phases if unsignalized) and links, in the net's edge order."""

    nodes: dict[str, tuple[float, float, tuple[float, ...], float]]
    links: dict[str, PeerLink]


def plan(net_file: Path, network: Network, yellow_is_green: bool) -> Plan:
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)
    allowed = GREEN_OR_YELLOW if yellow_is_green else GREEN
    programs = {tls.getID(): first_program(tls) for tls in net.getTrafficLights()}
    nodes, links, into = {}, {}, {}
    for (_, b), movement in network.movements.items():
        into.setdefault(b, []).append(movement)
    for lid in network.links:
        edge = net.getEdge(lid)
        for junction in (edge.getFromNode(), edge.getToNode()):
            x, y = junction.getCoord()
            nodes.setdefault(junction.getID(), (x, y, (), 0.0))
        groups, tls_ids = set(), set()
        for target, connections in road_movements(edge):
            if target.getID() not in network.links:
                continue
            for conn in connections:
                program = programs.get(conn.getTLSID()) if conn.getTLSID() else None
                if program is None:
                    groups.add(())
                    continue
                tls_ids.add(conn.getTLSID())
                groups.add(tuple(i for i, p in enumerate(program.getPhases())
                                 if p.state[conn.getTLLinkIndex()] in allowed))
        if len(groups) > 1 or len(tls_ids) > 1:
            raise UserError(f"edge {lid}: its movements have different greens; UXsim signals a whole link and "
                            "cannot express a movement-level plan")
        group = next(iter(groups), ())
        if tls_ids:
            program = programs[next(iter(tls_ids))]
            junction = edge.getToNode().getID()
            x, y, _, _ = nodes[junction]
            nodes[junction] = (x, y, tuple(float(p.duration) for p in program.getPhases()),
                               float(program.getOffset()))
        links[lid] = PeerLink(lid, edge.getFromNode().getID(), edge.getToNode().getID(),
                              _lead_in(into.get(lid, [])), group)
    return Plan(nodes, links)


def _lead_in(movements) -> float:
    """The internal lane of the movements into a link that counts: the straight one's, else
    the longest."""
    return -min((m.turn, -m.internal_length) for m in movements)[1] if movements else 0.0


def check_routes(layout: Plan, departures) -> None:
    for dep in departures:
        ends = [layout.links[e].end for e in dep.route]
        if ends[-1] in ends[:-1]:
            raise UserError(f"vehicle {dep.id}: its route passes its last junction {ends[-1]} before its end, "
                            "where UXsim would end its trip")
