"""Runner adapter for the lwr model: built scenario in, SUMO-schema outputs out.

It shares LIFT's network reader, departures and fundamental diagram (the preset's ``lift``
section: tau_f, tau_j, yellow_is_green; the route file's vehicle length), so lift and lwr
are judged on one FD, the one ``fd`` draws. A stop offset is LIFT's calibration to micro's
stop-line storage, not kinematic-wave theory, so lwr stores k_j L everywhere; the kinematic
yellow (``yellow_kinematic``, micro's drivers who cannot stop) is too, the counterpart of the
start-up lwr does not have either, so lwr's greens end with the yellow's onset (plus
``yellow_used``, a plan's explicit effective green).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ..presets import ModelParams
from ..scenarios import BuiltScenario
from . import BASE_PERIOD, EDGEDATA, EDGEDATA_XML, TRIPINFO, point_note
from .lift import check_routes, unusable_greens
from .lift.unmodelled import notes as unmodelled
from .lift.unmodelled import green_notes, short_edge_facts, short_edge_notes
from .lift_model import network_of, read_departures, route_set, vehicle_notes
from .lwr import LwrEngine
from .lwr.engine import time_step
from .lwr.output import write_outputs


def check(built: BuiltScenario, params: ModelParams) -> None:
    """Everything that can make an lwr run fail on its input, checked before any model runs."""
    check_routes(network_of(built, params.lift, drivers=False), route_set(built.departures), built.net.name)


def describe(built: BuiltScenario, params: ModelParams) -> tuple[list[str], dict]:
    """What lwr leaves out on this network and how it reads its short edges (as LIFT)."""
    p = params.lift
    network = network_of(built, p, drivers=False)
    never, _ = unusable_greens(network, route_set(built.departures), 0.0, 0.0, built.signals_at_route_ends)
    notes = (unmodelled(built.net, _gaps(params), RULES, p.lane_ahead) + vehicle_notes(built)
             + short_edge_notes(network)
             + green_notes(never, [], "lift and lwr", None) + [point_note("lwr")])
    return notes, {**short_edge_facts(network), "never_green": never}


def simulate(built: BuiltScenario, params: ModelParams, horizon: float, progress=None):
    p = params.lift
    mix = built.vehicle_mix
    network = network_of(built, p, drivers=False)
    dt = time_step(network, params.lwr.max_step, BASE_PERIOD, params.lwr.min_step)
    engine = LwrEngine(network, read_departures(built.departures, network), p.tau_f, dt, horizon,
                       built.signals_at_route_ends, period=BASE_PERIOD, movement_speeds=p.movement_speeds,
                       gaps=_gaps(params), major_window=params.lwr.major_window, curves=_curves(params))
    return network, engine.run(progress), mix.length


# what lwr's note calls its rules (LIFT's gate is another "harders")
RULES = {"harders": "Harders' capacity", "curve": "the preset's capacity curve"}


def _gaps(params: ModelParams) -> dict | None:
    """lwr's gap table (its own section's, else the lift section's): each kind by its
    capacity curve where it has one, else by Harders' capacity, whatever LIFT's rule for it
    is; None without yielding."""
    if not params.lift.yielding:
        return None
    gaps = _own_gaps(params)
    return {kind: (gap, follow, approach, "curve" if getattr(gaps, kind).curve else "harders", 0.0)
            for kind, (gap, follow, approach, *_) in gaps.table().items()}


def _own_gaps(params: ModelParams):
    """lwr's gaps: its own section's, else the lift section's."""
    return params.lwr.gaps or params.lift.gaps


def _curves(params: ModelParams) -> dict:
    """Per kind with a capacity curve: (major flows, capacities per lane), veh/s."""
    gaps = _own_gaps(params)
    return {f.name: tuple(np.array(side, dtype=float) / 3600.0 for side in zip(*getattr(gaps, f.name).curve))
            for f in dataclasses.fields(gaps) if getattr(gaps, f.name).curve}


def run(built: BuiltScenario, params: ModelParams, horizon: float, out: Path, progress, xml: bool = False) -> None:
    out.mkdir(parents=True, exist_ok=True)
    network, result, vehicle_length = simulate(built, params, horizon, progress)
    write_outputs(out, result, network, BASE_PERIOD, vehicle_length, EDGEDATA, TRIPINFO, EDGEDATA_XML if xml else None)
