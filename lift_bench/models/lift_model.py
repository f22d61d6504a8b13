"""Runner adapter for our LIFT engine: built scenario in, SUMO-schema outputs out.

Reads the network from the built ``.net.xml`` (sumolib), the departures from
``departures.csv`` and the vehicle size from the route file's vTypes (their demand-weighted
mean, see ``scenarios.routes.VehicleMix``), so it runs on any SUMO network.
"""

from __future__ import annotations

import csv
from pathlib import Path

from ..presets import LiftParams, ModelParams
from ..scenarios import BuiltScenario
from ..scenarios.common import BUILD_INFO, read_build_info
from ..scenarios.routes import feature_notes
from . import BASE_PERIOD, EDGEDATA, EDGEDATA_XML, STAYS_PARQUET, TRIPINFO, point_note
from .lift import Departure, Engine, Network, check_routes, read_network, unusable_greens
from .lift.output import EdgeSums, StayLog, write_outputs
from .lift.unmodelled import notes as unmodelled
from .lift.unmodelled import green_notes, short_edge_facts, short_edge_notes


# departSpeed values of a start from a standstill; none given is SUMO 1.28's default.departspeed
# "avg", the lane's average speed (its speed limit on an empty lane), not 0
STANDING = ("0", "0.0", "0.00")


def read_departures(path: Path, network=None, speed_factors: bool = False) -> list[Departure]:
    """The departures, vehicles on one route sharing its tuple (a route's edge ids are
    held once, not once per vehicle); with a ``network``, routes are of its links (a merged
    chain's edges are one link); with ``speed_factors``, each with its speed factor (else
    all at the limit)."""
    routes: dict[str, tuple[str, ...]] = {}

    def route(edges: str) -> tuple[str, ...]:
        if edges not in routes:
            sumo = tuple(edges.split())
            routes[edges] = sumo if network is None else network.link_route(sumo)
        return routes[edges]

    with open(path, newline="") as fh:
        return [Departure(row["id"], float(row["depart"]), route(row["edges"]), row["type"],
                          row.get("depart_speed", "") in STANDING,
                          float(row.get("speed_factor") or 1.0) if speed_factors else 1.0)
                for row in csv.DictReader(fh)]


def check(built: BuiltScenario, params: ModelParams) -> None:
    """Everything that can make a LIFT run fail on its input, checked before any model runs:
    routes it can drive (``lift.network.check_routes``)."""
    check_routes(network_of(built, params.lift), route_set(built.departures), built.net.name)


def describe(built: BuiltScenario, params: ModelParams) -> tuple[list[str], dict]:
    """What LIFT leaves out on this network and how it reads its short edges (notes, and
    the facts for the manifest)."""
    p = params.lift
    network = network_of(built, p)
    never, short = unusable_greens(network, route_set(built.departures), p.reaction, p.dt, built.signals_at_route_ends)
    gaps = p.gaps.table() if p.yielding else None
    modelled = ("speedFactor",) if p.speed_factors else ()
    notes = (unmodelled(built.net, gaps, lane_queues=p.lane_ahead) + vehicle_notes(built, modelled) + short_edge_notes(network)
             + green_notes(never, short, "lift and lwr", p.reaction) + ([] if p.rear_on_edge else [point_note("lift")]))
    return notes, {**short_edge_facts(network), "never_green": never, "reaction_fitted": short}


def vehicle_notes(built: BuiltScenario, modelled: tuple[str, ...] = ()) -> list[str]:
    """What the departures ask of SUMO that lift, lwr and uxsim do not do (``routes.FEATURES``
    but those the model does, ``modelled``; none known for a scenario put together without
    a build record)."""
    if not (built.folder / BUILD_INFO).is_file():
        return []
    features = read_build_info(built.folder).get("vehicle_features", {})
    return feature_notes({f: n for f, n in features.items() if f not in modelled})


def network_of(built: BuiltScenario, p: LiftParams, drivers: bool = True) -> Network:
    """The network as the LIFT-family models read it: the route file's vehicle size, the
    departures' routes (``read_network``), LIFT's FD; the stop offset and the kinematic
    yellow only with ``drivers`` (they are LIFT's calibration to micro's drivers, as its
    start-up is, not kinematic-wave theory)."""
    mix = built.vehicle_mix
    kinematic_yellow = drivers and p.yellow_kinematic and not p.yellow_is_green
    return read_network(built.net, mix.effective_length, p.tau_j, p.yellow_green,
                        p.stop_offset if drivers else None, route_set(built.departures), p.tau_f,
                        (mix.accel, mix.decel) if p.speed_changes else None,
                        mix.decel if kinematic_yellow else None)


def route_set(departures: Path) -> set[tuple[str, ...]]:
    """The distinct routes of ``departures.csv``."""
    with open(departures, newline="") as fh:
        return {tuple(row["edges"].split()) for row in csv.DictReader(fh)}


def simulate(built: BuiltScenario, p: LiftParams, horizon: float, progress=None, period: float | None = None,
             stays: Path | None = None):
    """(network, result, vehicle length, sums): with a ``period``, the edge sums are built
    as the engine runs (and ``stays``, if given, is written) and the result keeps no visits;
    without, it keeps them all."""
    mix = built.vehicle_mix
    network = network_of(built, p)
    departures = read_departures(built.departures, network, p.speed_factors)
    log = StayLog(stays, departures, network, horizon) if period and stays is not None else None
    rear = mix.length if p.rear_on_edge else 0.0
    sums = EdgeSums(network, period, horizon, departures, log, rear) if period else None
    engine = Engine(network, departures, p.tau_f, p.reaction, p.dt, tau_turn=p.tau_turn,
                    startup_headways=p.startup_headways, signals_at_route_ends=built.signals_at_route_ends,
                    observer=sums, movement_speeds=p.movement_speeds,
                    gaps=p.gaps.table() if p.yielding else None, turn_startup=p.turn_startup,
                    accel=mix.accel if p.speed_changes else None, major_window=p.major_window,
                    queue_starts=p.queue_starts, rear_length=rear, stop_offset=p.stop_offset or 0.0,
                    recovery=p.recovery, lane_queues=p.lane_queues,
                    lane_lookahead=p.lane_lookahead, lookahead_left=p.lookahead_left)
    return network, engine.run(horizon, progress), mix.length, sums


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress, xml: bool = False) -> None:
    out.mkdir(parents=True, exist_ok=True)
    network, result, vehicle_length, sums = simulate(built, params.lift, horizon, progress, BASE_PERIOD,
                                                     out / STAYS_PARQUET)
    write_outputs(out, result, network, sums, vehicle_length, EDGEDATA, TRIPINFO, EDGEDATA_XML if xml else None)
