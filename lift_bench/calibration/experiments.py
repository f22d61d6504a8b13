"""Micro test networks for calibration, built from the scenario's own vehicle and speed.

One experiment is a single-lane approach ``A`` ending at a fixed-time signal, then ``D``.
Vehicles are inserted faster than the signal can serve them, so a standing queue longer
than one green waits at every onset. Each green yields its onset, the stop-line crossings
it served (an induction loop 0.1 m before the stop line gives sub-step entry times) and the
start time of every vehicle standing in the queue at the onset.

Signalized scenarios use the scenario's own signal plan; unsignalized (motorway) ones a
long red to build the queue and a long green to discharge it: a saturated one-lane
bottleneck. Nothing here reads the scenario's evaluation results.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..config import CorridorLayout, Scenario
from ..presets import MesoParams, MicroParams
from ..models.meso import meso_options
from ..models.micro import run_micro
from ..models.sumo_run import VEHROUTES, console_to, run_sumo
from ..scenarios.common import BuiltScenario, element, netconvert, vtype_element, write_xml
from ..scenarios.routes import read_vehicles, write_departures
from .estimators import Green

MOVING = 0.1  # m/s: a standing vehicle has started once it is faster than this
DETECTOR = "stopline"


@dataclass(frozen=True)
class Experiment:
    """A saturated signal: phases (duration, state) repeating from t = 0."""

    approach: float  # m
    downstream: float  # m
    speed: float
    intersection: float | None  # forced internal lane length, or netconvert's
    phases: tuple[tuple[float, str], ...]
    cycles: int
    insert_every: float  # s between insertions (more than the signal can serve)
    skip: int = 4  # queued vehicles whose start-up is not yet saturated discharge
    warmup_cycles: int = 1

    @property
    def cycle(self) -> float:
        return sum(d for d, _ in self.phases)

    def greens(self) -> list[tuple[float, float]]:
        """(onset, green length) of every green after the warm-up."""
        out, t = [], 0.0
        for k in range(self.cycles):
            for duration, state in self.phases:
                if state == "G" and k >= self.warmup_cycles:
                    out.append((k * self.cycle + t, duration))
                t += duration
            t = 0.0
        return out


def experiment_for(scenario: Scenario, cycles: int | None = None) -> Experiment:
    layout = scenario.layout
    if isinstance(layout, CorridorLayout):
        plan = tuple((p.duration, p.state) for p in layout.signals.plain)
        return Experiment(approach=300.0, downstream=200.0, speed=layout.speed,
                          intersection=layout.intersection_length, phases=plan,
                          cycles=cycles or 12, insert_every=1.0)
    # at motorway speed the discharge headway settles only after about 20 vehicles have
    # accelerated (2.0 s -> 1.22 s); a long red queues about 100 of them
    return Experiment(approach=1200.0, downstream=600.0, speed=layout.speed, intersection=None,
                      phases=((240.0, "r"), (180.0, "G")), cycles=cycles or 4, insert_every=0.8, skip=20)


def build_experiment(scenario: Scenario, exp: Experiment, folder: Path, seed: int) -> BuiltScenario:
    folder.mkdir(parents=True, exist_ok=True)
    nodes = [
        element("node", id="a0", x=0.0, y=0.0, type="priority"),
        element("node", id="S", x=exp.approach, y=0.0, type="traffic_light", tl="S"),
        element("node", id="d", x=exp.approach + exp.downstream, y=0.0, type="priority"),
    ]
    edges = [
        element("edge", id="A", from_="a0", to="S", numLanes=1, speed=exp.speed, length=exp.approach),
        element("edge", id="D", from_="S", to="d", numLanes=1, speed=exp.speed, length=exp.downstream),
    ]
    connections = [element("connection", from_="A", to="D", fromLane=0, toLane=0,
                           length=exp.intersection, speed=exp.speed if exp.intersection else None)]
    tll = [element("tlLogic", close=False, id="S", type="static", programID="0", offset=0.0)]
    tll += [element("phase", indent=2, duration=float(d), state=s) for d, s in exp.phases]
    tll += ["    </tlLogic>", element("connection", from_="A", to="D", fromLane=0, toLane=0, tl="S", linkIndex=0)]
    for name, root, lines in (("exp.nod.xml", "nodes", nodes), ("exp.edg.xml", "edges", edges),
                              ("exp.con.xml", "connections", connections), ("exp.tll.xml", "tlLogics", tll)):
        write_xml(folder / name, root, lines)
    netconvert(folder, "exp", {"node-files": "exp.nod.xml", "edge-files": "exp.edg.xml",
                               "connection-files": "exp.con.xml", "tllogic-files": "exp.tll.xml"})
    horizon = exp.cycles * exp.cycle
    n = int(horizon / exp.insert_every)
    vehicles = [element("vehicle", id=f"v{k}", type="car", route="r", depart=k * exp.insert_every,
                        departLane=0, departPos="base", departSpeed="max") for k in range(n)]
    write_xml(folder / "exp.rou.xml", "routes", [vtype_element(scenario), element("route", id="r", edges="A D"), *vehicles])
    write_xml(folder / "detector.add.xml", "additional", [
        element("inductionLoop", id=DETECTOR, lane="A_0", pos=exp.approach - 0.1, period=horizon, file="detector.xml")
    ])
    built = BuiltScenario("exp", folder, horizon, seed)
    write_departures(read_vehicles(built.routes)[0], built.departures)  # as every build has it
    return built


class _Observer:
    """Per SUMO step: record stop-line crossings and the start of queued vehicles."""

    def __init__(self, exp: Experiment, step: float):
        self.exp = exp
        self.step = step
        self.greens = [Green(onset=t, green=g) for t, g in exp.greens()]
        self.crossings: dict[str, float] = {}
        self.queued: dict[str, Green] = {}  # vehicle -> the green at whose onset it stood
        self.waiting: dict[str, tuple[Green, float]] = {}  # standing at an onset, not started yet

    def __call__(self, libsumo, t: float) -> None:
        for vid, _, entry, _, _ in libsumo.inductionloop.getVehicleData(DETECTOR):
            if entry >= 0 and vid not in self.crossings:
                self.crossings[vid] = entry
        for green in self.greens:
            if abs(t - green.onset) < self.step / 2:
                for vid in libsumo.lane.getLastStepVehicleIDs("A_0"):
                    if libsumo.vehicle.getSpeed(vid) < MOVING:
                        distance = self.exp.approach - libsumo.vehicle.getLanePosition(vid)
                        self.waiting[vid] = (green, distance)
                        self.queued[vid] = green  # the last onset it stood at is the one that serves it
        for vid in list(self.waiting):
            if libsumo.vehicle.getSpeed(vid) >= MOVING:
                green, distance = self.waiting.pop(vid)
                green.starts.append((distance, t))

    def result(self) -> list[Green]:
        times = sorted(self.crossings.values())
        for g in self.greens:
            g.crossings = [c for c in times if g.onset <= c < g.onset + self.exp.cycle]
        for vid, green in self.queued.items():
            crossing = self.crossings.get(vid)
            if crossing is not None and green.onset <= crossing < green.onset + self.exp.cycle:
                green.queued.append(crossing)
        for g in self.greens:
            g.queued.sort()
        return self.greens


def meso_served_per_green(scenario: Scenario, meso: MesoParams, exp: Experiment, folder: Path, seed: int) -> float:
    """Worker body: MESO on the same test network; mean vehicles it serves per green.

    Exit times from the approach come from the vehroute output with exit times that every
    SUMO run writes (meso has no induction loops); -1 is an exit that did not happen."""
    import xml.etree.ElementTree as ET

    built = build_experiment(scenario, exp, folder, seed)
    with console_to(folder / "out" / "console.log"):
        run_sumo(built, folder / "out", built.horizon, meso.step, meso_options(meso), lambda t: None)
    exits = sorted(
        float(edges.get("exitTimes").split()[0])
        for edges in ET.parse(folder / "out" / VEHROUTES).getroot().iter("route") if edges.get("exitTimes")
    )
    counts = [sum(1 for t in exits if onset <= t < onset + exp.cycle) for onset, _ in exp.greens()]
    return sum(counts) / len(counts)


def run_experiment(scenario: Scenario, micro: MicroParams, exp: Experiment, folder: Path, seed: int) -> list[Green]:
    """Worker body: build and run one experiment with the benchmark's micro settings."""
    built = build_experiment(scenario, exp, folder, seed)
    observer = _Observer(exp, micro.step)
    with console_to(folder / "out" / "console.log"):
        run_micro(built, folder / "out", built.horizon, micro, lambda t: None, observe=observer,
                  additional=(folder / "detector.add.xml",))
    return observer.result()
