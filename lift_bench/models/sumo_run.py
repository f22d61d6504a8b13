"""Run one SUMO simulation through libsumo and write the outputs every model writes.

Outputs in the model's folder: ``edgedata.parquet`` (SUMO ``edgeData`` at the base period,
all edges in every interval, compacted to the columns liftbench reads; with ``xml`` SUMO's
``edgedata.xml`` too), ``tripinfo.xml`` (unfinished trips included, and vehicles SUMO
never inserted, see ``tripinfo.complete``), ``vehroutes.xml`` (each vehicle's route with
the time it left each edge), ``stays.csv`` derived from it, ``standstills.csv`` (the
vehicles standing still at the horizon for longer than ``standstills.DEADLOCK``: with
teleporting off, a deadlock) and ``sumo.log``.
libsumo holds one simulation per process: call this only in a worker process.
"""

from __future__ import annotations

import csv
import os
import sys
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from ..scenarios import BuiltScenario
from ..sumo_tools import binary
from ..standstills import DEADLOCK, STANDSTILL_COLUMNS, STANDSTILLS
from .. import edgedata
from . import BASE_PERIOD, EDGEDATA, EDGEDATA_XML, STAY_COLUMNS, STAYS, TRIPINFO, tripinfo

VEHROUTES = "vehroutes.xml"

Progress = Callable[[float], None]


@contextmanager
def console_to(path: Path):
    """Send this process's stdout and stderr (SUMO writes to the C-level streams) to a file.

    Only for worker processes: it replaces the file descriptors for good."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as log:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        yield


def edgedata_additional(folder: Path, xml: bool = False) -> Path:
    """SUMO's edgeData definition: Parquet (SUMO picks the format from the name), and with
    ``xml`` its XML of the same measures beside it."""
    path = folder / "edgedata.add.xml"
    also = f'    <edgeData id="base_xml" period="{BASE_PERIOD:g}" file="{EDGEDATA_XML}" excludeEmpty="false"/>\n'
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<additional>\n'
        f'    <edgeData id="base" period="{BASE_PERIOD:g}" file="{EDGEDATA}" excludeEmpty="false"/>\n'
        + (also if xml else "") + "</additional>\n"
    )
    return path


def run_sumo(
    built: BuiltScenario,
    out: Path,
    horizon: float,
    step: float,
    options: list[str],
    progress: Progress,
    setup: Callable[[object], None] | None = None,
    observe: Callable[[object, float], None] | None = None,
    additional: tuple[Path, ...] = (),
    xml: bool = False,
    routes: Path | None = None,
) -> None:
    """Simulate ``built`` until ``horizon`` with extra SUMO ``options``.

    ``setup(libsumo)`` runs after loading and before the first step (e.g. to set vType
    parameters that have no command-line option); ``observe(libsumo, t)``, if given, after
    every single step (otherwise SUMO runs a base period at a time); ``additional`` are
    more additional files (detectors) beside the edgeData definition; ``routes`` a route
    file read instead of the scenario's (its departures). Teleporting is off: a
    benchmark of congestion must not let jammed vehicles jump ahead.
    """
    import libsumo

    out.mkdir(parents=True, exist_ok=True)
    definition = edgedata_additional(out, xml)
    stops = (built.stops,) if built.stops else ()  # the scenario's stopping places, which its <stop>s name
    args = [
        binary("sumo"),
        "--net-file", str(built.net),
        "--route-files", str(routes or built.routes),
        "--additional-files", ",".join(str(p) for p in (definition, *additional, *stops)),
        "--begin", "0",
        "--end", f"{horizon:g}",
        "--step-length", f"{step:g}",
        "--seed", str(built.seed),
        "--time-to-teleport", "-1",
        "--precision", "4",
        "--tripinfo-output", str(out / TRIPINFO),
        "--tripinfo-output.write-unfinished", "true",
        "--vehroute-output", str(out / VEHROUTES),
        "--vehroute-output.exit-times", "true",
        "--vehroute-output.write-unfinished", "true",
        "--log", str(out / "sumo.log"),
        "--no-step-log", "true",
        "--duration-log.statistics", "true",
        *options,
    ]
    libsumo.start(args)
    try:
        if setup is not None:
            setup(libsumo)
        t, chunk = 0.0, BASE_PERIOD if observe is None else step
        while t < horizon - 1e-9:
            t = min(t + chunk, horizon)
            libsumo.simulationStep(t)
            if observe is not None:
                observe(libsumo, t)
            if observe is None or t % BASE_PERIOD < step / 2:
                progress(t)
        write_standstills(libsumo, out / STANDSTILLS, horizon)
    finally:
        libsumo.close()
    edgedata.compact(out / EDGEDATA)
    tripinfo.complete(out / TRIPINFO, built.departures, horizon)
    write_stays(out / VEHROUTES, out / STAYS)


def write_standstills(libsumo, path: Path, horizon: float) -> None:
    """The vehicles on the network that have stood still (SUMO's waiting time: below 0.1
    m/s without a break) for longer than ``DEADLOCK`` at the horizon: where they stand (edge,
    and the junction ahead: the one an internal edge belongs to, else the edge's end) and
    since when."""
    rows = []
    for vehicle in libsumo.vehicle.getIDList():
        waiting = libsumo.vehicle.getWaitingTime(vehicle)
        if waiting > DEADLOCK:
            edge = libsumo.vehicle.getRoadID(vehicle)
            junction = edge[1:].rsplit("_", 1)[0] if edge.startswith(":") else libsumo.edge.getToJunction(edge)
            rows.append((vehicle, edge, junction, f"{horizon - waiting:.2f}"))
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(STANDSTILL_COLUMNS)
        writer.writerows(sorted(rows, key=lambda r: (float(r[3]), r[0])))


def write_stays(vehroutes: Path, path: Path) -> None:
    """``stays.csv`` from SUMO's vehroute output with exit times: a vehicle comes onto the
    first edge of its route at its departure and onto each next one as it leaves the one
    before (-1: not left by the end; the first such edge is where it still is)."""
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(STAY_COLUMNS)
        for _, vehicle in ET.iterparse(vehroutes, events=("end",)):
            if vehicle.tag != "vehicle":
                continue
            route = vehicle.find("route")
            if route is not None and route.get("exitTimes"):
                came = vehicle.get("depart")
                for edge, left in zip(route.get("edges").split(), route.get("exitTimes").split()):
                    still_on = float(left) < 0
                    writer.writerow([vehicle.get("id"), edge, came, "" if still_on else left])
                    if still_on:
                        break
                    came = left
            vehicle.clear()
