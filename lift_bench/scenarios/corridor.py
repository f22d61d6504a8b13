"""The paper's signalized corridor: L1..Ln in a line, signals J1..J(n-1), a minor street M.

Nodes sit ``link_length + intersection_length`` apart; every edge gets an explicit
``length`` and every connection ``length=intersection_length``, so links are exactly 110 m
and internal lanes exactly 15 m whatever junction shapes netconvert computes. Signal plans
and link indices are written by us (``.tll.xml``), not guessed by netconvert: the main
movement of every junction is link 0, the minor street's (at J_minor) link 1.
"""

from __future__ import annotations

from pathlib import Path

from ..config import CorridorLayout, Phase, Scenario
from .common import element, netconvert, write_xml


def junction(i: int) -> str:
    return f"J{i}"


def link(i: int) -> str:
    return f"L{i}"


def build_network(scenario: Scenario, folder: Path) -> Path:
    layout: CorridorLayout = scenario.layout
    n, name = layout.links, scenario.name
    pitch = layout.link_length + layout.intersection_length
    nodes = ["n0", *(junction(i) for i in range(1, n)), "end"]
    node_lines = [
        element(
            "node", id=node_id, x=float(k * pitch), y=0.0,
            type="traffic_light" if node_id.startswith("J") else "priority",
            tl=node_id if node_id.startswith("J") else None,
        )
        for k, node_id in enumerate(nodes)
    ]
    minor_node = junction(layout.minor_junction)
    node_lines.append(element("node", id="m0", x=float(layout.minor_junction * pitch), y=-layout.minor_length, type="priority"))
    edge_lines = [
        element("edge", id=link(i), from_=nodes[i - 1], to=nodes[i], numLanes=1, speed=layout.speed, length=layout.link_length)
        for i in range(1, n + 1)
    ]
    if layout.entry_length > 0:
        node_lines.append(element("node", id="e0", x=-layout.entry_length, y=0.0, type="priority"))
        edge_lines.append(element("edge", id=link(0), from_="e0", to="n0", numLanes=1, speed=layout.speed,
                                  length=layout.entry_length))
    edge_lines.append(element("edge", id="M", from_="m0", to=minor_node, numLanes=1, speed=layout.speed, length=layout.minor_length))
    minor_to = link(layout.minor_junction + 1)
    movements = [(link(i), link(i + 1), junction(i), 0) for i in range(1, n)]
    movements.append(("M", minor_to, minor_node, 1))
    con_lines = [
        element(
            "connection", from_=a, to=b, fromLane=0, toLane=0,
            length=layout.intersection_length, speed=layout.speed,
        )
        for a, b, _, _ in movements
    ]
    tll_lines = []
    for i in range(1, n):
        plan = layout.signals.merge if junction(i) == minor_node else layout.signals.plain
        tll_lines += _tl_logic(junction(i), plan, (i - 1) * layout.signals.offset_step)
    tll_lines += [
        element("connection", from_=a, to=b, fromLane=0, toLane=0, tl=tl, linkIndex=idx)
        for a, b, tl, idx in movements
    ]
    write_xml(folder / f"{name}.nod.xml", "nodes", node_lines)
    write_xml(folder / f"{name}.edg.xml", "edges", edge_lines)
    write_xml(folder / f"{name}.con.xml", "connections", con_lines)
    write_xml(folder / f"{name}.tll.xml", "tlLogics", tll_lines)
    return netconvert(
        folder, name,
        {
            "node-files": f"{name}.nod.xml",
            "edge-files": f"{name}.edg.xml",
            "connection-files": f"{name}.con.xml",
            "tllogic-files": f"{name}.tll.xml",
        },
    )


def _tl_logic(tl_id: str, plan: tuple[Phase, ...], green_start: float) -> list[str]:
    """A static program whose first phase starts ``green_start`` seconds into the cycle.

    SUMO runs a program with offset o at cycle position (t - o) mod cycle, so the offset
    is the start of the first phase (checked against libsumo in the tests).
    """
    lines = [element("tlLogic", close=False, id=tl_id, type="static", programID="0", offset=float(green_start))]
    lines += [element("phase", indent=2, duration=p.duration, state=p.state) for p in plan]
    lines.append("    </tlLogic>")
    return lines
