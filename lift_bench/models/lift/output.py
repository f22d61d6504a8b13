"""Write a LIFT run as SUMO would: ``edgeData`` (meandata schema) and ``tripinfo`` XML."""

from __future__ import annotations

import math
from pathlib import Path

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
    _write_edgedata(folder / edgedata, intervals, result, network, period, vehicle_length)
    _write_tripinfo(folder / tripinfo, result, network, per_vehicle)


def _write_edgedata(path: Path, intervals, result: LiftResult, network: Network, period: float,
                    vehicle_length: float) -> None:
    n = int(math.ceil(result.horizon / period - 1e-9))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "", "<meandata>"]
    for k in range(n):
        begin, end = k * period, min((k + 1) * period, result.horizon)
        lines.append(f'    <interval begin="{begin:.2f}" end="{end:.2f}" id="lift">')
        for lid, spec in network.links.items():
            row = intervals[lid].get(k) or _row({}, k)
            lines.append("        " + _edge_element(lid, spec, row, end - begin, vehicle_length))
        lines.append("    </interval>")
    lines.append("</meandata>")
    path.write_text("\n".join(lines) + "\n")


def _edge_element(lid, spec, row, period, vehicle_length) -> str:
    sampled, dist = row["sampled"], row["distance"]
    counts = (f'departed="{row["departed"]}" arrived="{row["arrived"]}" entered="{row["entered"]}" '
              f'left="{row["left"]}" laneChangedFrom="0" laneChangedTo="0"')
    if sampled <= 0:
        return f'<edge id="{lid}" sampledSeconds="0.00" {counts}/>'
    density = sampled / (period * spec.length) * 1000.0
    speed = dist / sampled
    occupancy = sampled * vehicle_length / (period * spec.length * spec.lanes) * 100.0
    traveltime = spec.length / speed if speed > 0 else period
    time_loss = sampled - dist / spec.speed
    return (
        f'<edge id="{lid}" sampledSeconds="{sampled:.4f}" traveltime="{traveltime:.4f}" '
        f'density="{density:.4f}" laneDensity="{density / spec.lanes:.4f}" occupancy="{occupancy:.4f}" '
        f'waitingTime="{row["waiting"]:.4f}" timeLoss="{time_loss:.4f}" speed="{speed:.4f}" '
        f'speedRelative="{speed / spec.speed:.4f}" {counts}/>'
    )


def _write_tripinfo(path: Path, result: LiftResult, network: Network, per_vehicle) -> None:
    """One ``<tripinfo>`` per departed vehicle; unfinished trips as SUMO writes them
    (arrival -1, duration so far); vehicles never admitted get depart -1."""
    route_length = {}
    for lid, visits in result.visits.items():
        for v in visits:
            route = result.departures[v.vehicle].route
            internal = network.movements[(route[v.leg - 1], lid)].internal_length if v.leg else 0.0
            route_length[v.vehicle] = route_length.get(v.vehicle, 0.0) + internal + network.links[lid].length
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "", "<tripinfos>"]
    for index, dep in enumerate(result.departures):
        if dep.depart >= result.horizon:
            continue
        entered, arrived = result.entered[index], result.arrived[index]
        start = entered if entered is not None else -1.0
        delay = (entered if entered is not None else result.horizon) - dep.depart
        end = arrived if arrived is not None else result.horizon
        duration = end - entered if entered is not None else -1.0
        waiting, loss = per_vehicle[index]
        lines.append(
            f'    <tripinfo id="{dep.id}" depart="{start:.2f}" departDelay="{delay:.2f}" '
            f'arrival="{arrived if arrived is not None else -1.0:.2f}" duration="{duration:.2f}" '
            f'routeLength="{route_length.get(index, 0.0):.2f}" waitingTime="{waiting:.2f}" '
            f'timeLoss="{loss:.2f}" vType="car"/>'
        )
    lines.append("</tripinfos>")
    path.write_text("\n".join(lines) + "\n")
