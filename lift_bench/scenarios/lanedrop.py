"""The paper's motorway lane drop: a straight chain of edges whose lane count may drop.

Where lanes drop, every upstream lane connects to the rightmost downstream lanes and the
left lane gets priority (the paper does this to avoid collisions in the merge), so right-lane
vehicles yield instead of forcing in.
"""

from __future__ import annotations

from pathlib import Path

from ..config import LanedropLayout, Scenario
from .common import element, netconvert, write_xml


def build_network(scenario: Scenario, folder: Path) -> Path:
    layout: LanedropLayout = scenario.layout
    name = scenario.name
    xs = [0.0]
    for e in layout.edges:
        xs.append(xs[-1] + e.length)
    node_lines = [element("node", id=f"a{k}", x=x, y=0.0, type="priority") for k, x in enumerate(xs)]
    edge_lines = [
        element("edge", id=e.id, from_=f"a{k}", to=f"a{k + 1}", numLanes=e.lanes, speed=layout.speed, length=e.length)
        for k, e in enumerate(layout.edges)
    ]
    con_lines = []
    for up, down in zip(layout.edges, layout.edges[1:]):
        for lane in range(up.lanes):
            to_lane = min(lane, down.lanes - 1)
            merging = up.lanes > down.lanes and lane >= down.lanes - 1
            yields = merging and lane < up.lanes - 1
            con_lines.append(
                element(
                    "connection", from_=up.id, to=down.id, fromLane=lane, toLane=to_lane,
                    **({"pass": "true"} if merging and not yields else {}),
                )
            )
    write_xml(folder / f"{name}.nod.xml", "nodes", node_lines)
    write_xml(folder / f"{name}.edg.xml", "edges", edge_lines)
    write_xml(folder / f"{name}.con.xml", "connections", con_lines)
    return netconvert(
        folder, name,
        {"node-files": f"{name}.nod.xml", "edge-files": f"{name}.edg.xml", "connection-files": f"{name}.con.xml"},
    )
