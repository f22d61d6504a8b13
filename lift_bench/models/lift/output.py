"""Write a LIFT run as SUMO would: ``edgeData`` (meandata schema) and ``tripinfo`` XML."""

from __future__ import annotations

import math
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..tripinfo import Trip, write_tripinfo
from .engine import LiftResult
from .network import Network
from .trajectory import interval_sums


def edge_intervals(result: LiftResult, network: Network, period: float):
    """Per link and interval index: sampled seconds, distance, stationary time and counts;
    and per vehicle: [stationary time, time loss] summed over its links (for tripinfo)."""
    out: dict[str, dict[int, dict]] = {}
    per_vehicle = [[0.0, 0.0] for _ in result.departures]
    last_leg = [len(d.route) - 1 for d in result.departures]
    for lid, visits in result.visits.items():
        spec = network.links[lid]
        spacing = network.effective_length / spec.lanes
        table: dict[int, dict] = {}
        exits = [v.exit if v.exit is not None else math.inf for v in visits]
        gone = 0  # visits ahead that exited before the current one arrived (FIFO order)
        for i, visit in enumerate(visits):
            if visit.arrive >= result.horizon:
                continue
            while gone < i and exits[gone] <= visit.arrive:
                gone += 1
            end = min(exits[i], result.horizon)
            sums = interval_sums(visit.arrive, end, spec.speed, spec.length, spacing, exits[gone:i], period)
            for k, (time, dist, stand) in sums.items():
                row = _row(table, k)
                row["sampled"] += time
                row["distance"] += dist
                row["waiting"] += stand
                per_vehicle[visit.vehicle][0] += stand
                per_vehicle[visit.vehicle][1] += time - dist / spec.speed
            arrival_count = "departed" if visit.leg == 0 else "entered"
            _row(table, int(visit.arrive // period))[arrival_count] += 1
            if visit.exit is not None and visit.exit < result.horizon:
                leaving = "arrived" if visit.leg == last_leg[visit.vehicle] else "left"
                _row(table, int(visit.exit // period))[leaving] += 1
        out[lid] = table
    return out, per_vehicle


def _row(table: dict, k: int) -> dict:
    if k not in table:
        table[k] = {"sampled": 0.0, "distance": 0.0, "waiting": 0.0,
                    "departed": 0, "arrived": 0, "entered": 0, "left": 0}
    return table[k]


def write_outputs(folder: Path, result: LiftResult, network: Network, period: float, vehicle_length: float,
                  edgedata: str, tripinfo: str) -> None:
    intervals, per_vehicle = edge_intervals(result, network, period)
    write_edgedata(folder / edgedata, intervals, network.links, result.horizon, period, vehicle_length, "lift")
    write_tripinfo(folder / tripinfo, lift_trips(result, network, per_vehicle), result.horizon)


def write_edgedata(path: Path, intervals, links, horizon: float, period: float, vehicle_length: float,
                   model: str) -> None:
    """SUMO ``meandata`` XML: every link (a LinkSpec) in every period, from per-link dicts
    period index -> row (sampled, distance, waiting, departed, arrived, entered, left)."""
    n = int(math.ceil(horizon / period - 1e-9))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "", "<meandata>"]
    for k in range(n):
        begin, end = k * period, min((k + 1) * period, horizon)
        lines.append(f'    <interval begin="{begin:.2f}" end="{end:.2f}" id="{model}">')
        for lid, spec in links.items():
            row = intervals[lid].get(k) or _row({}, k)
            lines.append("        " + _edge_element(lid, spec, row, end - begin, vehicle_length))
        lines.append("    </interval>")
    lines.append("</meandata>")
    path.write_text("\n".join(lines) + "\n")


def _count(value) -> str:
    return str(value) if isinstance(value, int) else f"{value:.3f}"


def _edge_element(lid, spec, row, period, vehicle_length) -> str:
    sampled, dist = row["sampled"], row["distance"]
    counts = (f'departed="{_count(row["departed"])}" arrived="{_count(row["arrived"])}" '
              f'entered="{_count(row["entered"])}" left="{_count(row["left"])}" laneChangedFrom="0" laneChangedTo="0"')
    if sampled <= 0:
        return f'<edge id={quoteattr(lid)} sampledSeconds="0.00" {counts}/>'
    density = sampled / (period * spec.length) * 1000.0
    speed = dist / sampled
    occupancy = sampled * vehicle_length / (period * spec.length * spec.lanes) * 100.0
    traveltime = spec.length / speed if speed > 0 else period
    time_loss = sampled - dist / spec.speed
    return (
        f'<edge id={quoteattr(lid)} sampledSeconds="{sampled:.4f}" traveltime="{traveltime:.4f}" '
        f'density="{density:.4f}" laneDensity="{density / spec.lanes:.4f}" occupancy="{occupancy:.4f}" '
        f'waitingTime="{row["waiting"]:.4f}" timeLoss="{time_loss:.4f}" speed="{speed:.4f}" '
        f'speedRelative="{speed / spec.speed:.4f}" {counts}/>'
    )


def route_length(network: Network, route) -> float:
    """Length of a route: its links and the internal lanes between them."""
    internal = sum(network.movements[(a, b)].internal_length for a, b in zip(route, route[1:]))
    return internal + sum(network.links[lid].length for lid in route)


def lift_trips(result: LiftResult, network: Network, per_vehicle) -> list[Trip]:
    """LIFT's trips; a route's length counts only the links the vehicle reached (as SUMO)."""
    reached = [0] * len(result.departures)
    for visits in result.visits.values():
        for v in visits:
            reached[v.vehicle] = max(reached[v.vehicle], v.leg + 1)
    return [
        Trip(dep.id, dep.vtype, dep.depart, result.entered[i], result.arrived[i],
             route_length(network, dep.route[: reached[i]]) if reached[i] else 0.0, *per_vehicle[i])
        for i, dep in enumerate(result.departures)
    ]
