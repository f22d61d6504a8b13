"""What LIFT and lwr leave out on a given network, in words a results reader can act on.

Both serve every movement as soon as its signal is green and the next link has room, and
merge competing movements first come, first served (LIFT) or by capacity shares (lwr). lwr
keeps one queue per link, so a vehicle held at its movement holds those behind it on every
lane; LIFT lets a vehicle pass one held yielding or before a full link on a lane the held
one does not use, and, with ``lane_queues``, queues a turn in its own lanes (their share of
the room, passed at a red too, waited in on the links before). lwr's room is all a link's
lanes', and so is LIFT's without ``lane_queues``.
SUMO's models make some movements yield: permissive greens (``g``, e.g. a left turn
through oncoming traffic) and minor links at unsignalized junctions. Both also run every
signal's first program as fixed-time, where SUMO may run it actuated.
"""

from __future__ import annotations

from pathlib import Path

import sumolib

from ...sumo_tools import road_edges, road_movements
from .network import Network, first_program
from .priority import RULE_NAMES

PERMISSIVE = "g"
MINOR_STATES = set("m=swZ")  # minor link, equal, stop, all-way stop, zipper
EXAMPLES = 3
DIRECTION_WORDS = {"s": "straight", "l": "left", "L": "left", "r": "right", "R": "right", "t": "turnaround"}


def notes(net_file: Path, gaps: dict | None = None, rule_names: dict = RULE_NAMES,
          lane_queues: tuple[float, float] | None = None) -> list[str]:
    """``gaps`` (direction -> critical gap, follow-up, approach delay, rule, least lag, ...; None: lift and lwr do not
    yield); ``rule_names``: what the model calls each rule (lwr's "harders" is Harders'
    capacity, not LIFT's gate); ``lane_queues``: LIFT's look-ahead and its leftward factor
    where it queues turns in their own lanes (None: it pools them)."""
    net = sumolib.net.readNet(str(net_file), withPrograms=True)
    programs = {t.getID(): first_program(t) for t in net.getTrafficLights()}
    programs = {tls: p for tls, p in programs.items() if p is not None}
    out = []
    yielding = _yielding_movements(net, programs)
    if yielding:
        junctions = {j for _, _, j in yielding}
        shown = ", ".join(f"{a}->{b} at {j}" for a, b, j in yielding[:EXAMPLES])
        what = f"{len(yielding)} movement(s) at {len(junctions)} junction(s) yield in SUMO (permissive 'g' greens or " \
               f"minor links, e.g. {shown})"
        if gaps is None:
            out.append(f"{what}: lift and lwr have no yielding and serve them as unhindered, so a difference on "
                       "these links is a model limitation, not a bug")
        else:
            table = ", ".join((f"{d} ({rule_names[rule]}" if rule == "curve" else
                               f"{d} {c:g} s / {f:g} s ({rule_names[rule]}")
                              + (f", at least {lag:g} s after the last major vehicle" if lag else "") + ")"
                              for d, (c, f, _, rule, lag, *_) in gaps.items())
            out.append(f"{what}: lift and lwr yield there too, by gap acceptance against the movements SUMO's "
                       f"right of way puts first (critical gap / follow-up and the model's rule, per kind: {table}; "
                       "lwr's is Harders' capacity, or the preset's capacity curve where it has one, which calibrate "
                       "measures in micro); a stop sign stops first, and a zipper merges first come, first served")
    split = _lane_split_edges(net)
    if split:
        shown = "; ".join(f"{edge} ({', '.join(f'lane {k}: ' + '+'.join(d) for k, d in lanes.items())})"
                          for edge, lanes in split[:EXAMPLES])
        out.append(f"{len(split)} edge(s) of more than one lane give some of their movements lanes of their own "
                   f"(e.g. {shown}): lwr keeps one queue per edge, so a vehicle held at its movement (yielding, "
                   "at a red of its own, before a full next edge) holds every vehicle behind it on every lane, where "
                   "SUMO's pass it on another lane, and its room is all the edge's lanes'; where such vehicles wait "
                   "often, lwr can queue far more than micro (a netgenerate 4 x 4 grid of two-lane roads with "
                   "permissive lefts: lwr +194 % of micro's vehicle-hours, lift -5.5 %); " + _lift_lanes(lane_queues))
    actuated = sorted(tls for tls, p in programs.items() if p.getType() != "static")
    if actuated:
        out.append(
            f"{len(actuated)} traffic light(s) are not fixed-time ({', '.join(actuated[:EXAMPLES])}"
            f"{', ...' if len(actuated) > EXAMPLES else ''}): lift and lwr run their default program "
            "as fixed-time, SUMO's models run it as written"
        )
    return out


def _lift_lanes(lane_queues: tuple[float, float] | None) -> str:
    if lane_queues is None:
        return ("lift lets one that does not yield pass a vehicle held yielding or before a full edge on a lane the "
                "held one's movement does not use, but not one held at a red of its own, and neither chooses lanes: "
                "an edge's room and its straight traffic's capacity are all its lanes', where SUMO's vehicles keep to "
                "the lanes their turns further on need, so that one lane can fill and spill back while the others "
                "stay empty (a three-lane arterial of Luxembourg's OSM import: lift +5.7 % of micro's vehicle-hours "
                "before micro's first deadlock; lane_queues, which calibrate turns on, queues turns in their lanes)")
    lookahead, left = lane_queues
    return (f"lift queues such a movement in its own lanes (lane_queues): they store their share of the edge's room, "
            f"a vehicle held there (yielding, at a red of its own, before a full edge) is passed on the other lanes, "
            f"and on the edges before, a held vehicle waits in the lanes that lead there once they are within SUMO's "
            f"strategic look-ahead ({lookahead:g} s at the speed limit, x {left:g} leftwards); it changes no lanes "
            f"otherwise, so an edge's straight traffic has all its lanes' capacity")


def _yielding_movements(net, programs: dict) -> list[tuple[str, str, str]]:
    """(from, to, junction) of every movement none of whose lanes may always go unhindered:
    at a signal, some phase of the program LIFT runs (``programs``) gives all its
    connections only a permissive green; elsewhere, all its connections are minor links."""
    states = {tls: [p.state for p in prog.getPhases()] for tls, prog in programs.items()}
    found = []
    for edge in sorted(road_edges(net), key=lambda e: e.getID()):
        for target, connections in road_movements(edge):
            tls = connections[0].getTLSID()
            if tls:
                phases = states.get(tls, [])
                yields = any(all(s[c.getTLLinkIndex()] == PERMISSIVE for c in connections) for s in phases)
            else:
                yields = all(c.getState() in MINOR_STATES for c in connections)
            if yields:
                found.append((edge.getID(), target.getID(), edge.getToNode().getID()))
    return found


def _lane_split_edges(net) -> list[tuple[str, dict]]:
    """(edge, {lane index: its movements' directions}) of every road edge of two or more car
    lanes on which some movement does not use every lane that has a movement."""
    found = []
    for edge in sorted(road_edges(net), key=lambda e: e.getID()):
        movements = road_movements(edge)
        used = [{c.getFromLane().getIndex() for c in connections} for _, connections in movements]
        lanes = set().union(*used) if used else set()
        if len(lanes) < 2 or all(u == lanes for u in used):
            continue
        directions: dict[int, list[str]] = {k: [] for k in sorted(lanes)}
        for _, connections in movements:
            for c in connections:
                word = DIRECTION_WORDS.get(c.getDirection(), c.getDirection())
                if word not in directions[c.getFromLane().getIndex()]:
                    directions[c.getFromLane().getIndex()].append(word)
        found.append((edge.getID(), directions))
    return found


def short_edge_notes(network: Network) -> list[str]:
    """The short-edge rules applied on this network (``network.short_edges``,
    ``network.capacity_storage``), in words."""
    out = []
    if network.merged:
        shown = "; ".join(" + ".join(chain) for chain in network.merged[:EXAMPLES])
        out.append(f"{len(network.merged)} chain(s) of edges shorter than one vehicle and their plain neighbours are "
                   f"each one link in lift, lwr and uxsim ({shown}{'; ...' if len(network.merged) > EXAMPLES else ''}): "
                   "storage and travel time are the edges' sums, capacity the narrowest edge's, and the link's "
                   "measures are split onto its edges by length (evenly dense; where lift counts rears, as SUMO "
                   "counts a vehicle on every edge it overlaps, by length plus a vehicle's)")
    if network.raised:
        alone = len(network.one_vehicle)
        shown = ", ".join(network.raised[:EXAMPLES])
        out.append(f"{len(network.raised)} short link(s) ({alone} of them edges shorter than one vehicle) store more "
                   f"than k_j L in lift and lwr (e.g. {shown}{', ...' if len(network.raised) > EXAMPLES else ''}): "
                   "one vehicle per lane at least, and the vehicles that pass at capacity while driving from the "
                   "stop line upstream onto them, so that a link of a few metres keeps its capacity lanes / tau_f; "
                   "lwr runs links shorter than one step's travel as one-step cells")
    return out


def short_edge_facts(network: Network) -> dict:
    """The same, for the manifest: every merged chain, and every link whose storage is
    raised, with its storage."""
    return {"merged_chains": [list(chain) for chain in network.merged],
            "raised_storage": {lid: network.links[lid].storage for lid in network.raised}}


def green_notes(never: list[str], short: list[str], models: str, reaction: float | None) -> list[str]:
    """``network.unusable_greens`` in words."""
    out = []
    if never:
        shown = ", ".join(never[:EXAMPLES]) + (", ..." if len(never) > EXAMPLES else "")
        out.append(f"{len(never)} signalized movement(s) that routes take are never green in the program {models} "
                   f"run(s) (e.g. {shown}): their vehicles wait for good, as SUMO's do with teleporting off")
    if short and reaction is not None:
        shown = ", ".join(short[:EXAMPLES]) + (", ..." if len(short) > EXAMPLES else "")
        out.append(f"{len(short)} signalized movement(s) have no green longer than lift's start-up reaction "
                   f"({reaction:g} s) plus one step (e.g. {shown}): there lift starts a stopped vehicle after half "
                   "of what its longest green leaves after one step")
    return out
