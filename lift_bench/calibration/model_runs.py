"""LIFT's and lwr's own runs on the test junctions micro was measured on (``movements``):
the runs that choose LIFT's gap rule per yielding type, correcting its curve gate's curve
on the way, and the models' capacities the figure draws beside micro's. Each model runs
with micro's minor departures and micro's major stream as it reached the junction
(``junctions.models_feed``)."""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..models.lift.priority import gap_kind
from ..presets import LiftParams, ModelParams
from .gap_fits import misfit
from .junctions import MODELS
from .movements import LIFT_RULES, Row, Table, gap_folder

# the curve gate's corrections by LIFT's own runs (``corrected_curve``): its curve is fitted on
# a replay of the gate's integral, which leaves out LIFT's whole vehicles and, with the least
# lag, the lag; each pass scales it by micro's capacity over LIFT's at each flow
CURVE_PASSES = 2
# LIFT's own runs choose its rule by the largest relative error of a flow's capacity, at
# least 1 % of the free capacity (14 veh/h on one lane): the saturated end, where micro
# passes a handful of vehicles, still counts. With the fits' 3 % the test city's right turn
# joining took the curve gate, within 2.6 % to 1 500 veh/h but 8.0 against micro's 6.7 veh/h
# at 1 800 (+19 %), over the gate's 7.3 % at most
CHOICE_FLOOR = 0.01


def choose_lift_rules(table: Table, lift: LiftParams, folder: Path, seeds, warmup: float, measured: float) -> None:
    """Per yielding type not at a permissive green (which keeps the lag rule), LIFT itself
    run on the type's test junctions with each of its fitted rules (``LIFT_RULES``, its gaps
    for the type's kind), and the rule whose counts are nearer micro's (``misfit``: the largest
    error of a flow's mean, relative, at least ``CHOICE_FLOOR`` of the free capacity) kept in
    ``Row.lift_rule``, each rule's misfit in ``Row.lift_misfits``; a curve gate's curve is
    corrected by those runs ``CURVE_PASSES`` times (``corrected_curve``), its best kept in
    ``Row.lift_curve`` if it is chosen. The replays that fitted
    the rules choose first (``_fit_gap_rules``), but they leave out what LIFT adds (its
    headway clock, its green and room checks), and on the test city's minor turnaround the
    two disagreed: the replay chose the gate, 37 and 42 % short at 300 and 600 veh/h in
    LIFT's runs, where the lag rule is 19 and 40 % short."""
    from ..models import lift_model

    horizon = warmup + measured
    for row in table.rows:
        if not row.capacities or row.type.control == "permissive":
            continue
        kind = gap_kind(row.type.direction, False)
        runs = [(None, micro * measured / 3600.0) for micro in row.capacities.values() for _ in seeds]
        base = getattr(lift.gaps, kind)
        curves = {}
        for rule in LIFT_RULES if row.lift_curve else LIFT_RULES[:2]:
            curve = row.lift_curve
            for _ in range(1 + CURVE_PASSES if rule.startswith("curve") else 1):
                gap = row.lift_gap(base, rule, curve)
                trial = dataclasses.replace(lift, gaps=dataclasses.replace(lift.gaps, **{kind: gap}))
                counts = _minor_counts(row, lambda built: lift_model.simulate(built, trial, horizon)[1], table.flows,
                                       folder, seeds, warmup, horizon)
                score = misfit([n for q in table.flows for n in counts[q]], runs, len(seeds), CHOICE_FLOOR)
                if score < row.lift_misfits.get(rule, math.inf):
                    row.lift_misfits[rule], curves[rule] = score, curve
                curve = corrected_curve(curve, list(row.capacities.values()),
                                        [float(np.mean(counts[q])) / measured * 3600.0 for q in table.flows])
                if not curve:
                    break
        row.lift_rule = min(row.lift_misfits, key=lambda r: (row.lift_misfits[r], r != row.lift_rule))
        if row.lift_rule.startswith("curve"):
            row.lift_curve = curves[row.lift_rule]


def corrected_curve(curve, micro, lift) -> tuple:
    """A curve gate's curve corrected by LIFT's own run on the test junction: each point's
    capacity times micro's capacity over LIFT's at its flow (the curve has one point per
    test flow, in order, each at that flow's averaged major flow), then never rising with
    the flow; () where it has not one point per flow or LIFT passed nothing at a flow
    micro passed some."""
    if len(curve) != len(micro) or any(b <= 0.0 < a for a, b in zip(micro, lift)):
        return ()
    out, least = [], math.inf
    for (q, c), a, b in zip(curve, micro, lift):
        least = min(least, c * a / b if b > 0.0 else 0.0)
        out.append((q, round(least, 1)))
    return tuple(out)


def _minor_counts(row: Row, simulate, flows, folder: Path, seeds, warmup: float,
                  horizon: float) -> dict[float, list]:
    """Per major flow, the minor vehicles a model (``simulate``: a built test junction ->
    its result) lets arrive after the warm-up on each seed's test junction."""
    from ..scenarios.common import BuiltScenario

    counts: dict[float, list] = defaultdict(list)
    for q in flows:
        for seed in seeds:
            result = simulate(BuiltScenario("j", folder / gap_folder(row.type, q, seed) / MODELS, horizon, seed))
            counts[q].append(sum(1 for d, t in zip(result.departures, result.arrived)
                                 if d.id.startswith("m") and t is not None and t >= warmup))
    return counts


def model_capacities(table: Table, params: ModelParams, folder: Path, seeds, warmup: float,
                     measured: float) -> None:
    """LIFT's and lwr's capacities on every yielding type's test junctions (the ones micro
    ran on, with its minor departures and its major stream as it reached the junction:
    ``junctions.models_feed``), into ``Row.models``: minor vehicles arrived per hour after
    the warm-up (micro counts its stop-line crossings; saturated, both are the capacity)."""
    from ..models import lift_model, lwr_model

    horizon = warmup + measured
    models = {"lift": lambda built: lift_model.simulate(built, params.lift, horizon)[1],
              "lwr": lambda built: lwr_model.simulate(built, params, horizon)[1]}
    for row in table.rows:
        if not row.type.yields:
            continue
        row.models = {name: {q: float(np.mean(v)) / measured * 3600.0
                             for q, v in _minor_counts(row, simulate, table.flows, folder, seeds, warmup,
                                                       horizon).items()}
                      for name, simulate in models.items()}
