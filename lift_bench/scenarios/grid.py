"""Built-in scenario ``grid``: a signalized ``netgenerate`` grid with seeded random walks.

netgenerate builds ``size`` x ``size`` junctions, ``link_length`` apart, each a fixed-time
signal whose plan netconvert derives from ``signals`` (green, yellow, all-red, layout), and
one entry and one exit edge of ``attach_length`` at every fringe junction. The demand is
drawn here (numpy, seeded) and written as explicit routes, then goes through the ``sumo``
kind's path (duarouter, the departures table), so the grid exercises that path too.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import sumolib

from ..config import GridDemand, GridLayout, Scenario
from ..errors import UserError
from ..sumo_tools import run_tool, strip_header
from . import sumo
from .common import element, vtype_element, write_xml
from .routes import RouteGroups

TURNS = {"l": "left", "L": "left", "s": "straight", "r": "right", "R": "right"}


def build(scenario: Scenario, folder: Path) -> RouteGroups:
    """Net and expanded routes into ``folder``; no route groups (each walk is its own)."""
    net = build_network(scenario.layout, folder / f"{scenario.name}.net.xml")
    inputs = folder / sumo.INPUTS
    inputs.mkdir()
    walks = write_walks(scenario, sumolib.net.readNet(str(net)), inputs / "walks.rou.xml")
    sumo.expand_routes(net, [walks], [], folder / f"{scenario.name}.rou.xml", scenario.seed, 0.0, scenario.horizon)
    return RouteGroups()


def build_network(layout: GridLayout, net: Path) -> Path:
    s = layout.signals
    run_tool("netgenerate", [
        "--grid", "--grid.number", str(layout.size), "--grid.length", f"{layout.link_length:g}",
        "--grid.attach-length", f"{layout.attach_length:g}",
        "--default.lanenumber", str(layout.lanes), "--default.speed", f"{layout.speed:g}",
        "--default-junction-type", "traffic_light", "--tls.default-type", "static",
        "--tls.layout", s.layout, "--tls.green.time", f"{s.green:g}", "--tls.yellow.time", f"{s.yellow:g}",
        "--tls.allred.time", f"{s.all_red:g}",
        "--no-turnarounds", "true", "--offset.disable-normalization", "true",
        "--output-file", net.name,
    ], cwd=net.parent)
    strip_header(net)
    return net


def departure_times(demand: GridDemand, rng: np.random.Generator) -> np.ndarray:
    """``vehicles`` times: the profile's shares, rounded so they add up exactly (largest
    remainder), uniform within each interval, sorted, to 0.01 s."""
    weights = np.asarray(demand.profile, dtype=float)
    exact = demand.vehicles * weights / weights.sum()
    counts = np.floor(exact).astype(int)
    counts[np.argsort(-(exact - counts), kind="stable")[: demand.vehicles - counts.sum()]] += 1
    times = [rng.uniform(k * demand.interval, (k + 1) * demand.interval, n) for k, n in enumerate(counts)]
    return np.sort(np.round(np.concatenate(times), 2))


def random_walk(entry, shares: dict[str, float], rng: np.random.Generator) -> list[str]:
    """Edges from ``entry`` turning with ``shares`` until an exit (or no unused edge is left)."""
    path, edge = [entry.getID()], entry
    while True:
        options = {}
        for target, connections in sorted(edge.getOutgoing().items(), key=lambda kv: kv[0].getID()):
            turn = TURNS.get(connections[0].getDirection())
            if turn and target.getID() not in path and shares[turn] > 0:
                options[target] = shares[turn]
        if not options:
            return path
        targets = list(options)
        weights = np.array([options[t] for t in targets])
        edge = targets[rng.choice(len(targets), p=weights / weights.sum())]
        path.append(edge.getID())


def write_walks(scenario: Scenario, net, path: Path) -> Path:
    """One vehicle per departure, entering on a random fringe edge, its route written out."""
    demand: GridDemand = scenario.demand
    entries = sorted((e for e in net.getEdges(withInternal=False) if e.getFromNode().getType() == "dead_end"),
                     key=lambda e: e.getID())
    if not entries:
        raise UserError(f"{scenario.source}: layout: the grid has no entry edges")
    rng = np.random.default_rng([scenario.seed, zlib.crc32(b"grid")])
    shares = {"left": demand.turns.left, "straight": demand.turns.straight, "right": demand.turns.right}
    lines = [vtype_element(scenario)]
    for i, depart in enumerate(departure_times(demand, rng)):
        route = random_walk(entries[rng.integers(len(entries))], shares, rng)
        lines.append(element("vehicle", close=False, id=f"v{i}", type="car", depart=float(depart),
                             departLane="best", departPos="base", departSpeed="max"))
        lines.append(element("route", indent=2, edges=" ".join(route)))
        lines.append("    </vehicle>")
    write_xml(path, "routes", lines)
    return path
