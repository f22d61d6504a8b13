"""Scenarios: one module per kind, each writing a SUMO network and a route file.

``load_scenario`` turns what a user names (a built-in scenario, a YAML, a ``.sumocfg``, an
OpenStreetMap file) into a ``config.Scenario``: the YAML through ``config``, a user's SUMO
files through ``sumo``.

``corridor`` and ``lanedrop`` write plain XML for netconvert and their own Poisson
departures; ``grid``, ``sumo`` and ``osm`` end in SUMO's duarouter. ``build`` adds what every kind
shares: ``departures.csv`` derived from the route file, and the build record.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import sumolib

from .. import staging
from .. import scenario_files
from ..config import MAX_DEPARTURES, OSM_SUFFIXES, Scenario
from ..scenario_files import SCENARIO_SUFFIXES
from ..errors import UserError
from . import corridor, grid, lanedrop, osm, sumo
from .common import BuiltScenario, check_observed_edges, write_build_info, write_demand
from .routes import RouteGroups, check_depart_lanes, feature_counts, mix_of, read_vehicles, write_departures

def load_scenario(name_or_path: str | Path, horizon: float | None = None) -> Scenario:
    """Load a built-in scenario by name (``corridor``), any scenario YAML by path, a
    ``.sumocfg`` (a scenario of kind ``sumo`` named after the file) or an OpenStreetMap
    file (kind ``osm``, random trips, named after the file). ``horizon`` (the command
    line's) stands in for a file that has none; ``config.with_overrides`` applies it."""
    if Path(name_or_path).suffix == ".sumocfg":
        return sumo.from_sumocfg(Path(name_or_path), horizon)
    if str(name_or_path).endswith(OSM_SUFFIXES):
        return scenario_files.osm_scenario(Path(name_or_path), horizon)
    path, top, body = scenario_files.read_scenario_file(name_or_path)
    if top.kind == "sumo":
        return sumo.from_yaml(path, top, body, horizon)
    return scenario_files.scenario_from(path, top, body, horizon)


def scenario_name(target: str) -> str:
    """The scenario a command-line target names: a scenario file's ``name``, else ``target``
    itself (a built-in scenario, or one whose runs are in the results folder)."""
    is_file = Path(target).suffix in SCENARIO_SUFFIXES or target.endswith(OSM_SUFFIXES)
    return load_scenario(target).name if is_file else target


NETWORK_BUILDERS = {"corridor": corridor.build_network, "lanedrop": lanedrop.build_network}
# kinds whose builder writes net and routes itself and returns the inputs' route groups
ROUTED_BUILDERS = {"grid": grid.build, "sumo": sumo.build, "osm": osm.build}


def build(scenario: Scenario, folder: Path) -> BuiltScenario:
    """Build ``scenario`` into ``folder`` (replaced as a whole; never left half-written:
    the build goes to a hidden sibling, which a killed build leaves to the next to remove)."""
    with staging.replacing(folder) as tmp:
        if scenario.kind in NETWORK_BUILDERS:
            NETWORK_BUILDERS[scenario.kind](scenario, tmp)
            write_demand(scenario, tmp)
            groups = RouteGroups()
        else:
            groups = ROUTED_BUILDERS[scenario.kind](scenario, tmp)
        built = BuiltScenario(scenario.name, tmp, scenario.horizon, scenario.seed, scenario.signals_at_route_ends)
        net = sumolib.net.readNet(str(built.net))
        check_observed_edges(scenario, net)
        vehicles, vtypes = read_vehicles(built.routes, groups)
        check_depart_lanes(vehicles, net, f"{scenario.source}: routes")
        if not vehicles:
            raise UserError(f"{scenario.source}: demand: no vehicle departs before the horizon "
                            f"({scenario.horizon:g} s)")
        if len(vehicles) > MAX_DEPARTURES:
            raise UserError(f"{scenario.source}: demand: {len(vehicles)} departures before the horizon, more "
                            f"than the {MAX_DEPARTURES} liftbench runs")
        write_departures(vehicles, built.departures)
        note = mix_of(vehicles, vtypes).note()
        notes = [note] if note else []
        if scenario.kind == "sumo":
            notes += sumo.build_notes(scenario.layout, scenario.horizon)
        write_build_info(scenario, tmp, len(vehicles), notes, feature_counts(vehicles))
    return dataclasses.replace(built, folder=Path(folder))


__all__ = ["BuiltScenario", "build"]
