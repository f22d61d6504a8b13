"""The lane drop's merge in micro: the lane-change settings under which SUMO's vehicles pass
the bottleneck at its capacity.

With the paper's micro settings the two lanes merge into the one-lane bottleneck at about
half of lanes / tau_f: the right lane yields at the priority merge and, deciding once a
second, finds no gap; the left lane carries what SUMO inserts into it. The search below
runs the scenario's own lane-drop network (not its evaluation run) under a demand that
saturates both lanes for ``DEMAND_S``, for each candidate setting of ``CANDIDATES`` (the
action step, the lane-change cooperation) and each seed, and takes the highest 5-minute
flow out of the bottleneck. A setting counts only if no seed of it had a collision or an
emergency braking in SUMO's log; of those, the highest lowest-over-seeds discharge wins
(within 1 %, the earlier candidate: the nearer to the paper's settings).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from .. import edgedata
from ..config import LanedropLayout, Scenario
from ..models import EDGEDATA
from ..presets import MicroParams
from ..models.micro import run_micro
from ..models.sumo_run import console_to
from ..scenarios.common import BuiltScenario, element, vtype_element, write_xml
from ..scenarios.lanedrop import build_network
from ..scenarios.routes import read_vehicles, write_departures

# (action step s, lane-change parameters), the paper's first; each a micro setting tried
CANDIDATES: tuple[tuple[float, dict], ...] = (
    (1.0, {}), (1.0, {"lcCooperative": 0.5}), (0.5, {}), (0.5, {"lcCooperative": 0.5}),
    (0.25, {}), (0.25, {"lcCooperative": 0.7}), (0.25, {"lcCooperative": 0.5}), (0.25, {"lcCooperative": 0.3}),
)
DEMAND_S = 900.0  # s of saturating demand, then the queue drains
HORIZON_S = 1200.0
INSERT_EVERY_S = 0.5  # per lane: more than a lane takes in (SUMO inserts about one vehicle in 2 s per lane)
PERIOD_S = 300.0  # the discharge is the highest flow over one such period


@dataclass(frozen=True)
class MergeTrial:
    """One setting over the seeds: its lowest 5-minute discharge (veh/h) and what SUMO's log
    says went wrong, summed over the seeds."""

    action_step: float
    lane_change: dict
    discharge: float
    collisions: int
    emergency_brakings: int

    @property
    def safe(self) -> bool:
        return self.collisions == 0 and self.emergency_brakings == 0

    @property
    def label(self) -> str:
        changes = ", ".join(f"{k} {v:g}" for k, v in self.lane_change.items()) or "SUMO's lane changing"
        return f"action step {self.action_step:g} s, {changes}"

    def as_dict(self) -> dict:
        return {"action_step": self.action_step, "lane_change": dict(self.lane_change),
                "discharge_veh_h": round(self.discharge, 1), "collisions": self.collisions,
                "emergency_brakings": self.emergency_brakings}


def build_merge_test(scenario: Scenario, folder: Path, seed: int) -> BuiltScenario:
    """The scenario's lane-drop network, both lanes of its first edge fed faster than they
    take vehicles in for ``DEMAND_S``."""
    layout: LanedropLayout = scenario.layout
    folder.mkdir(parents=True, exist_ok=True)
    build_network(scenario, folder)
    first = layout.edges[0]
    route = " ".join(e.id for e in layout.edges)
    vehicles = [element("vehicle", id=f"v{k}", type="car", route="r", depart=round(k * INSERT_EVERY_S / first.lanes, 3),
                        departLane=k % first.lanes, departPos="base", departSpeed="max")
                for k in range(int(DEMAND_S * first.lanes / INSERT_EVERY_S))]
    write_xml(folder / f"{scenario.name}.rou.xml", "routes",
              [vtype_element(scenario), element("route", id="r", edges=route), *vehicles])
    built = BuiltScenario(scenario.name, folder, HORIZON_S, seed)  # the net build_network wrote
    write_departures(read_vehicles(built.routes)[0], built.departures)
    return built


def run_merge_trial(scenario: Scenario, micro: MicroParams, folder: Path, seed: int) -> tuple[float, int, int]:
    """Worker body: (highest 5-minute discharge out of the bottleneck in veh/h, collisions,
    emergency brakings) of one setting and seed."""
    built = build_merge_test(scenario, folder, seed)
    out = folder / "out"
    with console_to(out / "console.log"):
        run_micro(built, out, built.horizon, micro, lambda t: None, ("--collision.check-junctions", "true"))
    bottleneck = min(scenario.layout.edges, key=lambda e: e.lanes).id
    rows = edgedata.counts(out / EDGEDATA, [bottleneck])
    left = rows.groupby(rows["begin"] // PERIOD_S)["left"].sum()
    warnings = [line.lower() for line in (out / "sumo.log").read_text(errors="replace").splitlines()
                if line.startswith("Warning:")]
    return (float(left.max() * 3600.0 / PERIOD_S), sum("collision" in w for w in warnings),
            sum("emergency braking" in w for w in warnings))


def search_merge(scenario: Scenario, base: MicroParams, seeds: list[int], folder: Path, run_tasks) -> list[MergeTrial]:
    """Every candidate whose action step is a multiple of ``base``'s step, over every seed
    (``run_tasks`` runs the worker bodies, each in a fresh process), as MergeTrials in
    ``CANDIDATES``' order."""
    settings = [dataclasses.replace(base, action_step=step, lane_change=dict(changes)) for step, changes in CANDIDATES
                if step >= base.step and abs(step / base.step - round(step / base.step)) < 1e-9]  # as SUMO needs
    tasks = {f"merge trial {i}, seed {seed}": (run_merge_trial, (scenario, micro, folder / f"trial{i}-s{seed}", seed))
             for i, micro in enumerate(settings) for seed in seeds}
    results = run_tasks(tasks)
    trials = []
    for i, micro in enumerate(settings):
        runs = [results[f"merge trial {i}, seed {seed}"] for seed in seeds]
        trials.append(MergeTrial(micro.action_step, dict(micro.lane_change), min(r[0] for r in runs),
                                 sum(r[1] for r in runs), sum(r[2] for r in runs)))
    return trials


def best_trial(trials: list[MergeTrial]) -> MergeTrial | None:
    """The safe setting with the highest discharge (within 1 %, the earliest); None if none is safe."""
    safe = [t for t in trials if t.safe]
    if not safe:
        return None
    top = max(t.discharge for t in safe)
    return next(t for t in safe if t.discharge >= 0.99 * top)
