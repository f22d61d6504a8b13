"""Runner adapter for our LIFT engine: built scenario in, SUMO-schema outputs out.

Reads the network from the built ``.net.xml`` (sumolib), the departures from
``departures.csv`` and the vehicle length and minGap from the route file's vType, so it runs
on any SUMO network that comes with those two files.
"""

from __future__ import annotations

import csv
from pathlib import Path

import sumolib

from ..config import LiftParams, ModelParams
from ..errors import UserError
from ..scenarios import BuiltScenario
from . import BASE_PERIOD, EDGEDATA, TRIPINFO
from .lift import Departure, Engine, read_network
from .lift.output import write_outputs

SUMO_DEFAULT_VTYPE = (5.0, 2.5)  # length, minGap of SUMO's default passenger car


def read_departures(path: Path) -> list[Departure]:
    with open(path, newline="") as fh:
        return [Departure(row["id"], float(row["depart"]), tuple(row["edges"].split())) for row in csv.DictReader(fh)]


def vehicle_dimensions(routes: Path) -> tuple[float, float]:
    """(length, minGap) of the single vType in a route file (SUMO's defaults if none)."""
    vtypes = list(sumolib.xml.parse_fast(str(routes), "vType", ["id", "length", "minGap"]))
    if len(vtypes) > 1:
        raise UserError(f"{routes.name}: LIFT needs one vehicle type, found {len(vtypes)}")
    if not vtypes:
        return SUMO_DEFAULT_VTYPE
    return float(vtypes[0].length), float(vtypes[0].minGap)


def simulate(built: BuiltScenario, p: LiftParams, horizon: float, progress=None):
    length, min_gap = vehicle_dimensions(built.routes)
    network = read_network(built.net, length + min_gap, p.tau_j, p.yellow_is_green, p.stop_offset)
    engine = Engine(network, read_departures(built.departures), p.tau_f, p.reaction, p.dt, tau_turn=p.tau_turn,
                    startup_headways=p.startup_headways, signals_at_route_ends=built.signals_at_route_ends)
    return network, engine.run(horizon, progress), length


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress) -> None:
    if params.lift is None:
        raise UserError("the parameter preset has no 'lift' section for this scenario")
    out.mkdir(parents=True, exist_ok=True)
    network, result, vehicle_length = simulate(built, params.lift, horizon, progress)
    write_outputs(out, result, network, BASE_PERIOD, vehicle_length, EDGEDATA, TRIPINFO)
