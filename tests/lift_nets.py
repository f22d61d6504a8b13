"""Small SUMO networks for LIFT tests, built with netconvert through our scenario builders."""

from __future__ import annotations

import math
from pathlib import Path

from lift_bench.config import (
    ChainEdge, CorridorLayout, CorridorSignals, Demand, LanedropLayout, Phase, RouteDemand, Scenario, Vehicle,
)
from lift_bench.models.lift import read_network
from lift_bench.scenarios import BuiltScenario, corridor, lanedrop
from lift_bench.scenarios.routes import read_vehicles, write_departures

L_EFF = 7.5


def _scenario(name: str, kind: str, layout) -> Scenario:
    demand = Demand(routes={"r": RouteDemand(edges=("x",), rates=(1.0,))})
    return Scenario(name=name, kind=kind, horizon=60.0, seed=0, vehicle=Vehicle(), demand=demand,
                    layout=layout, source="test")


def phases(*pairs) -> tuple[Phase, ...]:
    return tuple(Phase(duration=float(d), state=s) for s, d in pairs)


def corridor_net(folder: Path, links: int, cycle: float, plain, merge, minor_junction: int = 1,
                 link_length: float = 110.0, offset_step: float = 0.0) -> Path:
    """netconvert a corridor L1..Ln (12.5 m/s, 15 m intersections, minor street at J_minor)."""
    folder.mkdir(parents=True, exist_ok=True)
    layout = CorridorLayout(
        links=links, link_length=link_length, minor_junction=minor_junction,
        signals=CorridorSignals(cycle=cycle, offset_step=offset_step, plain=phases(*plain), merge=phases(*merge)),
    )
    return corridor.build_network(_scenario("c", "corridor", layout), folder)


def chain_net(folder: Path, edges, speed: float = 12.5) -> Path:
    """netconvert an unsignalized chain of (id, length, lanes) edges."""
    folder.mkdir(parents=True, exist_ok=True)
    layout = LanedropLayout(speed=speed, edges=tuple(ChainEdge(id=i, length=l, lanes=n) for i, l, n in edges))
    return lanedrop.build_network(_scenario("ch", "lanedrop", layout), folder)


def lift_network(net_file: Path, tau_j: float = 1.0, yellow_is_green: bool = False, tau_f: float | None = None):
    return read_network(net_file, L_EFF, tau_j, math.inf if yellow_is_green else 0.0, tau_f=tau_f)


def grid_net(folder: Path, cycle: int = 40) -> Path:
    """A 3x3 netgenerate grid with guessed traffic lights: merges, diverges and turns."""
    from lift_bench.sumo_tools import run_tool

    folder.mkdir(parents=True, exist_ok=True)
    run_tool(
        "netgenerate",
        ["--grid", "--grid.number", "3", "--grid.length", "60", "--grid.attach-length", "40",
         "--default-junction-type", "traffic_light", "--tls.cycle.time", str(cycle),
         "--no-turnarounds", "true", "--default.speed", "12.5", "-o", "grid.net.xml"],
        cwd=folder,
    )
    return folder / "grid.net.xml"


def grid_routes(net_file: Path, count: int = 8) -> list[tuple[str, ...]]:
    """Shortest routes between fringe edges of a grid, in a fixed order."""
    import sumolib

    net = sumolib.net.readNet(str(net_file))
    sources = sorted(e.getID() for e in net.getEdges() if not e.getIncoming())
    sinks = sorted(e.getID() for e in net.getEdges() if not e.getOutgoing())
    routes = []
    for a in sources:
        for b in sinks:
            path, _ = net.getShortestPath(net.getEdge(a), net.getEdge(b))
            if path and len(path) > 2:
                routes.append(tuple(e.getID() for e in path))
    return routes[:: max(1, len(routes) // count)][:count]


def tee_net(folder: Path, cycle_states, speed: float = 12.5) -> Path:
    """A -> J -> S (straight) and A -> J -> T (left turn), both signalized at J by the
    phases ``cycle_states`` ((duration, state) pairs, state characters: straight, turn)."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder.mkdir(parents=True, exist_ok=True)
    write_xml(folder / "t.nod.xml", "nodes", [
        element("node", id="a", x=0.0, y=0.0, type="priority"),
        element("node", id="J", x=100.0, y=0.0, type="traffic_light", tl="J"),
        element("node", id="b", x=200.0, y=0.0, type="priority"),
        element("node", id="c", x=100.0, y=100.0, type="priority"),
    ])
    write_xml(folder / "t.edg.xml", "edges", [
        element("edge", id=e, from_=f, to=t, numLanes=1, speed=speed) for e, f, t in
        (("A", "a", "J"), ("S", "J", "b"), ("T", "J", "c"))
    ])
    write_xml(folder / "t.con.xml", "connections", [
        element("connection", from_="A", to=to, fromLane=0, toLane=0) for to in ("S", "T")
    ])
    tll = [element("tlLogic", close=False, id="J", type="static", programID="0", offset=0.0)]
    tll += [element("phase", indent=2, duration=float(d), state=s) for d, s in cycle_states]
    tll += ["    </tlLogic>"]
    tll += [element("connection", from_="A", to=to, fromLane=0, toLane=0, tl="J", linkIndex=i)
            for i, to in enumerate(("S", "T"))]
    write_xml(folder / "t.tll.xml", "tlLogics", tll)
    return netconvert(folder, "t", {"node-files": "t.nod.xml", "edge-files": "t.edg.xml",
                                    "connection-files": "t.con.xml", "tllogic-files": "t.tll.xml"})


def turn_lane_net(folder: Path, lanes: int, state=None, upstream: float = 0.0) -> Path:
    """Approach S (``lanes`` lanes, 200 m, 13.89 m/s) into a signal C: straight on to Nout
    from every lane, left to Wout from its leftmost lane only; N's one lane straight on to
    Sout. ``upstream``: a link U of that length before S, lane to lane (0: none). ``state``:
    C's one phase, or its (duration, state) phases (None: netconvert's program, to read its
    link order)."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder.mkdir(parents=True, exist_ok=True)
    xy = {"c": (0.0, 0.0), "s": (0.0, -200.0), "n": (0.0, 200.0), "w": (-200.0, 0.0)}
    edges = [("S", "s", "c", lanes), ("Nout", "c", "n", lanes), ("Wout", "c", "w", 1), ("N", "n", "c", 1),
             ("Sout", "c", "s", 1)]
    connections = [element("connection", from_="S", to="Nout", fromLane=k, toLane=k) for k in range(lanes)]
    if upstream:
        xy["u"] = (0.0, -200.0 - upstream)
        edges.append(("U", "u", "s", lanes))
        connections += [element("connection", from_="U", to="S", fromLane=k, toLane=k) for k in range(lanes)]
    write_xml(folder / "t.nod.xml", "nodes", [element("node", id=k, x=x, y=y, type="traffic_light" if k == "c" else
                                                      "priority", **({"tl": "C"} if k == "c" else {}))
                                              for k, (x, y) in xy.items()])
    write_xml(folder / "t.edg.xml", "edges", [element("edge", id=e, from_=a, to=b, numLanes=n, speed=13.89)
                                              for e, a, b, n in edges])
    connections += [element("connection", from_="S", to="Wout", fromLane=lanes - 1, toLane=0),
                    element("connection", from_="N", to="Sout", fromLane=0, toLane=0)]
    write_xml(folder / "t.con.xml", "connections", connections)
    files = {"node-files": "t.nod.xml", "edge-files": "t.edg.xml", "connection-files": "t.con.xml"}
    if state is not None:
        phases = [(1000.0, state)] if isinstance(state, str) else state
        write_xml(folder / "t.tll.xml", "tlLogics",
                  [element("tlLogic", close=False, id="C", type="static", programID="0", offset=0.0)]
                  + [element("phase", indent=2, duration=float(d), state=st) for d, st in phases] + ["    </tlLogic>"])
        files["tllogic-files"] = "t.tll.xml"
    return netconvert(folder, "t", files)


def built_scenario(folder: Path, net: Path, departures, horizon: float, length: float = 5.0,
                   min_gap: float = 2.5) -> BuiltScenario:
    """A built scenario of our own on ``net``: a route file with one vehicle type and
    one vehicle per departure (its route inline), and the departures table derived from it."""
    name = net.name.removesuffix(".net.xml")
    lines = [f'    <vType id="car" length="{length}" minGap="{min_gap}"/>']
    for d in departures:
        lines.append(f'    <vehicle id="{d.id}" type="car" depart="{d.depart:.2f}"><route edges="{" ".join(d.route)}"/></vehicle>')
    routes = folder / f"{name}.rou.xml"
    routes.write_text("<routes>\n" + "\n".join(lines) + "\n</routes>\n")
    vehicles, _ = read_vehicles(routes)
    write_departures(vehicles, folder / "departures.csv")
    return BuiltScenario(name, folder, horizon, 0)


def cross_net(folder: Path, cycle_states, length: float = 300.0, speed: float = 12.5) -> Path:
    """W -> J -> E and S -> J -> N, crossing at J, signalized by the phases ``cycle_states``
    ((duration, state) pairs, state characters: W->E, S->N): a two-phase junction."""
    from lift_bench.scenarios.common import element, netconvert, write_xml

    folder.mkdir(parents=True, exist_ok=True)
    write_xml(folder / "x.nod.xml", "nodes", [
        element("node", id="w", x=-length, y=0.0, type="priority"),
        element("node", id="J", x=0.0, y=0.0, type="traffic_light", tl="J"),
        element("node", id="e", x=length, y=0.0, type="priority"),
        element("node", id="s", x=0.0, y=-length, type="priority"),
        element("node", id="n", x=0.0, y=length, type="priority"),
    ])
    write_xml(folder / "x.edg.xml", "edges", [
        element("edge", id=e, from_=f, to=t, numLanes=1, speed=speed) for e, f, t in
        (("W", "w", "J"), ("E", "J", "e"), ("S", "s", "J"), ("N", "J", "n"))
    ])
    moves = (("W", "E"), ("S", "N"))
    write_xml(folder / "x.con.xml", "connections", [
        element("connection", from_=a, to=b, fromLane=0, toLane=0) for a, b in moves
    ])
    tll = [element("tlLogic", close=False, id="J", type="static", programID="0", offset=0.0)]
    tll += [element("phase", indent=2, duration=float(d), state=s) for d, s in cycle_states]
    tll += ["    </tlLogic>"]
    tll += [element("connection", from_=a, to=b, fromLane=0, toLane=0, tl="J", linkIndex=i)
            for i, (a, b) in enumerate(moves)]
    write_xml(folder / "x.tll.xml", "tlLogics", tll)
    return netconvert(folder, "x", {"node-files": "x.nod.xml", "edge-files": "x.edg.xml",
                                    "connection-files": "x.con.xml", "tllogic-files": "x.tll.xml"})


def tables_of(rows, ids) -> dict[str, dict[int, list]]:
    """Columnar rows (``lift.trajectory.LinkRows``) as per-id tables: id -> period -> row."""
    tables: dict[str, dict[int, list]] = {i: {} for i in ids}
    for link, period, values in zip(rows.link.tolist(), rows.period.tolist(), rows.values.tolist()):
        tables[ids[link]][period] = values
    return tables
