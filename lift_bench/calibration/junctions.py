"""Micro test junctions built from a network's own movements, and the experiments the
movement table measures on them.

A test junction is a cross (or, for a minor road joining a major one, the same cross with
the major road through it): 300 m arms of the network's lane count and approach speed, and
the measured movement's internal lane forced to the network's own length and speed
(netconvert's connection ``length`` and ``speed``), so that a turn drives as it does in the
network. ``saturation``: the approach S discharges a standing queue through one movement
at a long green (its saturation headway and start-up loss, as the corridor's calibration
measures them). ``gap_acceptance``: a saturated minor stream from S against a Poisson major
stream of a given flow on the road it must yield to (its capacity against that flow), and
the same test as LIFT and lwr run it, with micro's major stream (``models_feed``).
``mixed_saturation``: S's one-lane queue through a straight movement and a turn, every
fifth vehicle turning (how far behind a turner a straight vehicle is slowed). ``free_flow``:
lone vehicles through the movement.
Nothing here reads a run's results.
"""

from __future__ import annotations

import dataclasses
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..presets import MicroParams
from ..models.micro import run_micro
from ..models.sumo_run import console_to
from ..scenarios.common import BuiltScenario, element, netconvert, write_xml
from ..scenarios.routes import read_vehicles, write_departures
from .estimators import Green

ARM = 300.0  # m
MODELS = "models"  # the folder of a gap-acceptance test as LIFT and lwr run it (``models_feed``)
MOVING = 0.1  # m/s
# where each direction of the measured movement goes from the approach S
TARGETS = {"straight": "N", "left": "W", "right": "E", "uturn": "S"}
MIXED_EVERY = 5  # the mixed stream's every n-th vehicle turns (``mixed_saturation``)
# the major streams a minor movement from S yields to at a priority junction (the major
# road runs W-E both ways): a right turn merges into W->E; a left turn crosses W->E and merges
# into E->W; straight on crosses both (a turnaround: ``major_routes``)
MAJORS = {"right": ("W",), "left": ("W", "E"), "straight": ("W", "E")}


@dataclass(frozen=True)
class JunctionMovement:
    """A movement type of a network, as its test junction rebuilds it."""

    direction: str  # straight, left, right, uturn
    control: str  # signalized, permissive, priority (the major road), minor
    speed: float  # m/s on the approach and the other arms
    lanes: int
    internal_length: float  # m, the movement's internal lane
    internal_speed: float  # m/s on it


@dataclass(frozen=True)
class Vehicle:
    length: float
    min_gap: float
    accel: float = 2.6
    decel: float = 4.5

    @property
    def effective_length(self) -> float:
        return self.length + self.min_gap

    def element(self) -> str:
        return element("vType", id="car", length=self.length, minGap=self.min_gap, accel=self.accel,
                       decel=self.decel, speedFactor="1", speedDev="0")


def build(folder: Path, m: JunctionMovement, vehicle: Vehicle, vehicles: list[str], signal: tuple | None,
          horizon: float, traffic_light: bool = False, also: JunctionMovement | None = None) -> BuiltScenario:
    """The cross junction C with arms S (the measured approach), N, W and E, each an edge in
    and an edge out; ``signal`` ((duration, state) phases over the links of C, in netconvert's
    link order) makes C a traffic light (``traffic_light`` alone: one with netconvert's own
    program), else a priority junction whose major road runs W-E (the minor road S-N
    yields, as SUMO decides it), or S-N for a movement of control ``priority`` (the major
    road's). ``vehicles``: the route file's lines; ``also``: a second movement from S, of
    another direction, with its own internal lane (``mixed_saturation``)."""
    folder.mkdir(parents=True, exist_ok=True)
    arms = {"S": (0.0, -ARM), "N": (0.0, ARM), "W": (-ARM, 0.0), "E": (ARM, 0.0)}
    traffic_light = traffic_light or signal is not None
    kind = "traffic_light" if traffic_light else "priority"
    nodes = [element("node", id="C", x=0.0, y=0.0, type=kind, **({"tl": "C"} if traffic_light else {}))]
    nodes += [element("node", id=a.lower(), x=x, y=y, type="priority") for a, (x, y) in arms.items()]
    major = {"S", "N"} if m.control == "priority" else {"W", "E"}
    edges = []
    for a in arms:
        priority = 2 if a in major else 1
        edges.append(element("edge", id=a, from_=a.lower(), to="C", numLanes=m.lanes, speed=m.speed,
                             priority=priority))
        edges.append(element("edge", id=f"{a}out", from_="C", to=a.lower(), numLanes=m.lanes, speed=m.speed,
                             priority=priority))
    connections = [element("connection", from_="S", to=f"{TARGETS[x.direction]}out", fromLane=k, toLane=k,
                           length=x.internal_length, speed=x.internal_speed)
                   for x in (m, also) if x is not None for k in range(m.lanes)]
    files = {"node-files": "j.nod.xml", "edge-files": "j.edg.xml", "connection-files": "j.con.xml"}
    write_xml(folder / "j.nod.xml", "nodes", nodes)
    write_xml(folder / "j.edg.xml", "edges", edges)
    write_xml(folder / "j.con.xml", "connections", connections)
    if signal:
        tll = [element("tlLogic", close=False, id="C", type="static", programID="0", offset=0.0)]
        tll += [element("phase", indent=2, duration=float(d), state=s) for d, s in signal]
        write_xml(folder / "j.tll.xml", "tlLogics", tll + ["    </tlLogic>"])
        files["tllogic-files"] = "j.tll.xml"
    netconvert(folder, "j", files)
    write_xml(folder / "j.rou.xml", "routes", [vehicle.element(), *vehicles])
    built = BuiltScenario("j", folder, horizon, 0)
    write_departures(read_vehicles(built.routes)[0], built.departures)
    return built


def link_states(net_file: Path, green: set[tuple[str, str]], permissive: set[tuple[str, str]] = frozenset()) -> str:
    """A signal state over C's links: 'G' for the (from, to) edges in ``green``, 'g' for
    those in ``permissive``, 'r' for the rest, in the net's link order."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withPrograms=True)
    (tls,) = net.getTrafficLights()
    links = sorted((index, a.getEdge().getID(), b.getEdge().getID()) for a, b, index in tls.getConnections())
    size = max(i for i, _, _ in links) + 1
    state = ["r"] * size
    for i, a, b in links:
        state[i] = "g" if (a, b) in permissive else "G" if (a, b) in green else state[i]
    return "".join(state)


class _Crossings:
    """Per step: the crossings of the stop lines of ``lanes`` and, at each green onset, the
    vehicles standing on them and when they start. A crossing is the step a vehicle left S, less the time
    it took to drive what it is past the line by then (a loop before the line would count a
    vehicle that stopped on it at the red before the green). Each lane's discharge at an
    onset is a green of its own (``result``): the estimators read one queue's headways,
    start-up and standing spacing, and a queue of two lanes, pooled, has half of each."""

    def __init__(self, lanes: list[str], onsets: list[float], step: float, green: float = 0.0):
        self.lanes = lanes
        self.step = step
        self.greens = {(t, lane): Green(onset=t, green=green) for t in onsets for lane in lanes}
        self.crossings: dict[str, float] = {}
        self.crossed_from: dict[str, str] = {}  # vehicle -> the lane it crossed the line from
        self.on_s: dict[str, str] = {}  # vehicle -> its lane, last step
        self.queued: dict[str, Green] = {}
        self.waiting: dict[str, tuple[Green, float]] = {}  # standing at an onset, not started yet

    def __call__(self, libsumo, t: float) -> None:
        now = {vid: lane for lane in self.lanes for vid in libsumo.lane.getLastStepVehicleIDs(lane)}
        for vid in self.on_s.keys() - now.keys():
            if vid in self.crossings:
                continue
            try:
                past, speed = libsumo.vehicle.getLanePosition(vid), libsumo.vehicle.getSpeed(vid)
            except libsumo.TraCIException:  # arrived within the step
                past, speed = 0.0, 1.0
            self.crossings[vid] = max(t - self.step, t - past / speed) if speed > 0 else t
            self.crossed_from[vid] = self.on_s[vid]
        self.on_s = now
        for (onset, lane), green in self.greens.items():
            if abs(t - onset) < self.step / 2:
                length = libsumo.lane.getLength(lane)
                for vid in libsumo.lane.getLastStepVehicleIDs(lane):
                    if libsumo.vehicle.getSpeed(vid) < MOVING:
                        self.queued[vid] = green
                        self.waiting[vid] = (green, length - libsumo.vehicle.getLanePosition(vid))
        for vid in list(self.waiting):
            if vid not in now or libsumo.vehicle.getSpeed(vid) >= MOVING:
                green, distance = self.waiting.pop(vid)
                green.starts.append((distance, t))

    def result(self, cycle: float) -> list[Green]:
        """One green per onset and lane: the crossings from that lane until the next onset,
        and those of the vehicles standing on it at the onset."""
        for (onset, lane), g in self.greens.items():
            g.crossings = sorted(c for v, c in self.crossings.items()
                                 if self.crossed_from[v] == lane and onset <= c < onset + cycle)
            g.queued = sorted(self.crossings[v] for v, green in self.queued.items()
                              if green is g and v in self.crossings and onset <= self.crossings[v] < onset + cycle)
        return list(self.greens.values())


def saturation(m: JunctionMovement, vehicle: Vehicle, micro: MicroParams, folder: Path, seed: int,
               red: float = 60.0, green: float = 60.0, cycles: int = 6, yellow: float = 0.0) -> list[Green]:
    """Worker body: S's queue discharging through the movement at a long green and the
    ``yellow`` after it, every cycle after the first (a saturated stream: a vehicle a second
    on each lane)."""
    cycle = red + green + yellow
    horizon = cycles * cycle
    route = ["S", f"{TARGETS[m.direction]}out"]
    vehicles = [element("route", id="r", edges=" ".join(route))]
    vehicles += [element("vehicle", id=f"v{k}.{lane}", type="car", route="r", depart=float(k), departLane=lane,
                         departPos="base", departSpeed="max") for k in range(int(horizon)) for lane in range(m.lanes)]
    probe = build(folder / "probe", m, vehicle, vehicles, None, 1.0, traffic_light=True)  # C's link order
    state = link_states(probe.net, {tuple(route)})
    phases = ((red, "r" * len(state)), (green, state)) + (((yellow, state.replace("G", "y")),) if yellow > 0 else ())
    built = build(folder, m, vehicle, vehicles, phases, horizon)
    onsets = [k * cycle + red for k in range(1, cycles)]
    observer = _Crossings(_lanes("S", m.lanes), onsets, micro.step, green)
    with console_to(folder / "out" / "console.log"):
        run_micro(built, folder / "out", horizon, micro, lambda t: None, observe=observer)
    return observer.result(cycle)


def mixed_saturation(straight: JunctionMovement, turn: JunctionMovement, vehicle: Vehicle, micro: MicroParams,
                     folder: Path, seed: int, every: int = MIXED_EVERY, red: float = 60.0, green: float = 60.0,
                     cycles: int = 6, yellow: float = 0.0) -> list[tuple[float, list[tuple[float, bool]]]]:
    """Worker body: a one-lane approach S whose standing queue discharges through a straight
    movement and a turn at one long green, every ``every``-th vehicle turning (each
    movement with its own internal lane): per green after the first, its onset and each
    crossing (time, whether a turner), in order. How far behind a turner a straight vehicle
    is still slowed is LIFT's ``recovery``."""
    one = dataclasses.replace(straight, lanes=1)
    cycle = red + green + yellow
    horizon = cycles * cycle
    routes = {"s": ["S", f"{TARGETS[straight.direction]}out"], "t": ["S", f"{TARGETS[turn.direction]}out"]}
    vehicles = [element("route", id=k, edges=" ".join(r)) for k, r in routes.items()]
    kinds = ["t" if k % every == every - 1 else "s" for k in range(int(horizon))]
    vehicles += [element("vehicle", id=f"{kind}{k}", type="car", route=kind, depart=float(k), departLane=0,
                         departPos="base", departSpeed="max") for k, kind in enumerate(kinds)]
    probe = build(folder / "probe", one, vehicle, vehicles, None, 1.0, traffic_light=True, also=turn)
    state = link_states(probe.net, {tuple(r) for r in routes.values()})
    phases = ((red, "r" * len(state)), (green, state)) + (((yellow, state.replace("G", "y")),) if yellow > 0 else ())
    built = build(folder, one, vehicle, vehicles, phases, horizon, also=turn)
    onsets = [k * cycle + red for k in range(1, cycles)]
    observer = _Crossings(_lanes("S", 1), onsets, micro.step, green)
    with console_to(folder / "out" / "console.log"):
        run_micro(built, folder / "out", horizon, micro, lambda t: None, observe=observer)
    return [(onset, sorted((c, vid.startswith("t")) for vid, c in observer.crossings.items()
                           if onset <= c < onset + cycle)) for onset in onsets]


def gap_acceptance(m: JunctionMovement, vehicle: Vehicle, micro: MicroParams, folder: Path, seed: int,
                   major_flow: float, warmup: float = 300.0, measured: float = 1800.0) -> dict:
    """Worker body: the minor movement's capacity (veh/h) against ``major_flow`` (veh/h,
    Poisson, seeded, split evenly over its major streams ``major_routes``): the crossings of S's
    stop line per hour of a saturated minor stream, after a warm-up; and the times the
    major vehicles crossed their stop lines (the stream the minor one saw, no longer
    Poisson once the road has spaced it). A permissive movement
    is a green 'g' against the opposite approach N's straight 'G' (SUMO makes it yield); a
    minor one crosses the priority junction's major road W-E."""
    horizon = warmup + measured
    rng = np.random.default_rng(seed)
    target = f"{TARGETS[m.direction]}out"
    streams = major_routes(m)
    majors = tuple(streams)
    routes = {"minor": f"S {target}", **{f"major{arm}": streams[arm] for arm in majors}}
    departures = [(float(t), f"m{k}", "minor", k % m.lanes)  # saturated: a vehicle a second on each lane
                  for k, t in enumerate(np.arange(0.0, horizon, 1.0 / m.lanes))]
    for arm in majors:
        rate = major_flow / len(majors) / 3600.0
        t, k = 0.0, 0
        while rate > 0:
            t += rng.exponential(1.0 / rate)
            if t >= horizon:
                break
            departures.append((round(t, 2), f"{arm}{k}", f"major{arm}", k % m.lanes))
            k += 1
    departures.sort()
    lines = _route_lines(routes, departures)
    signal = None
    if m.control == "permissive":
        probe = build(folder / "probe", m, vehicle, lines, None, 1.0, traffic_light=True)
        signal = ((horizon, link_states(probe.net, {("N", "Sout")}, {("S", target)})),)
    built = build(folder, m, vehicle, lines, signal, horizon)
    observer = _Crossings([lane for arm in ("S", *majors) for lane in _lanes(arm, m.lanes)], [], micro.step)
    with console_to(folder / "out" / "console.log"):
        run_micro(built, folder / "out", horizon, micro, lambda t: None, observe=observer)
    minor = [t for vid, t in observer.crossings.items() if vid.startswith("m") and t >= warmup]
    crossed = sorted(round(t, 2) for vid, t in observer.crossings.items() if not vid.startswith("m"))
    models_feed(built, folder / MODELS, vehicle, routes, departures, observer.crossings)
    return {"capacity": len(minor) / measured * 3600.0, "majors": crossed}


def models_feed(built: BuiltScenario, folder: Path, vehicle: Vehicle, routes: dict[str, str],
                departures: list[tuple], crossings: dict[str, float]) -> None:
    """The gap-acceptance test as LIFT and lwr run it (in ``folder``): micro's net and minor
    stream (``routes``: id -> edges; ``departures``: (time, id, route, lane) as micro's), and
    each major vehicle that crossed its stop line in micro departing so that, at
    free speed, its front reaches the line when micro's did (those that did not cross are
    left out). SUMO's insertion, not the junction, shapes micro's major stream at high flows:
    it inserts a lane's vehicles at full speed no closer than about 2 s, so at 1 800 veh/h
    they queue at the source and reach the junction as a saturated platoon. A model fed the
    same departures admits them a tau_f apart and leaves gaps micro's stream has not, so its
    minor capacity would measure the insertion, not the gap acceptance. In a network, major
    streams come from upstream links, and insertion delays are negligible (a mean of 0.03 s
    per vehicle in the test city)."""
    import sumolib

    folder.mkdir(parents=True, exist_ok=True)
    net = sumolib.net.readNet(str(built.net))
    first = {route: net.getEdge(edges.split()[0]) for route, edges in routes.items()}
    fed = []
    for t, vid, route, lane in departures:
        if route != "minor":
            if vid not in crossings:
                continue
            edge = first[route]
            t = round(max(0.0, crossings[vid] - (edge.getLength() - vehicle.length) / edge.getSpeed()), 2)
        fed.append((t, vid, route, lane))
    fed.sort()
    shutil.copyfile(built.net, folder / built.net.name)
    feed = BuiltScenario(built.name, folder, built.horizon, built.seed)
    write_xml(feed.routes, "routes", [vehicle.element(), *_route_lines(routes, fed)])
    write_departures(read_vehicles(feed.routes)[0], feed.departures)


def _route_lines(routes: dict[str, str], departures: list[tuple]) -> list[str]:
    """A gap-acceptance test's route file lines: its routes (id -> edges), then a vehicle
    per (time, id, route, lane) departure, at the start of its lane at full speed."""
    lines = [element("route", id=route, edges=edges) for route, edges in routes.items()]
    return lines + [element("vehicle", id=vid, type="car", route=route, depart=t, departLane=lane, departPos="base",
                            departSpeed="max") for t, vid, route, lane in departures]


def major_routes(m: JunctionMovement) -> dict[str, str]:
    """The route (its edges) of each major arm fed in ``m``'s gap-acceptance test: a
    permissive movement's the opposite approach N's straight on; a minor one's the major
    road W-E straight through (``MAJORS``), or, for a turnaround into Sout, the major road's
    turns into Sout."""
    if m.control != "minor":
        return {"N": "N Sout"}
    if m.direction == "uturn":
        return {"W": "W Sout", "E": "E Sout"}
    return {arm: {"W": "W Eout", "E": "E Wout"}[arm] for arm in MAJORS[m.direction]}


def _lanes(arm: str, lanes: int) -> list[str]:
    return [f"{arm}_{k}" for k in range(lanes)]


def free_flow(m: JunctionMovement, vehicle: Vehicle, micro: MicroParams, folder: Path, seed: int,
              every: float = 20.0, count: int = 20) -> dict:
    """Worker body: lone vehicles through the movement (one every ``every`` s, inserted at
    S's start at full speed): their mean time to the end of the exit edge, and the free-flow
    time of that path at the edges' and the internal lane's speeds."""
    import sumolib

    horizon = every * count + 120.0
    target = f"{TARGETS[m.direction]}out"
    lines = [element("route", id="r", edges=f"S {target}")]
    lines += [element("vehicle", id=f"v{k}", type="car", route="r", depart=every * k, departLane=0, departPos="base",
                      departSpeed="max") for k in range(count)]
    signal = None
    if m.control in ("signalized", "permissive"):
        probe = build(folder / "probe", m, vehicle, lines, None, 1.0, traffic_light=True)
        state = link_states(probe.net, {("S", target)} if m.control == "signalized" else set(),
                            {("S", target)} if m.control == "permissive" else set())
        signal = ((horizon, state),)
    built = build(folder, m, vehicle, lines, signal, horizon)
    with console_to(folder / "out" / "console.log"):
        run_micro(built, folder / "out", horizon, micro, lambda t: None)
    import xml.etree.ElementTree as ET

    durations = [float(t.get("duration")) for t in ET.parse(folder / "out" / "tripinfo.xml").getroot()
                 if float(t.get("arrival")) >= 0]
    net = sumolib.net.readNet(str(built.net), withInternal=True)
    s, out = net.getEdge("S"), net.getEdge(target)
    conn = s.getOutgoing()[out][0]
    from ..sumo_tools import internal_path

    length, time = internal_path(net, conn)
    # from the insertion (the rear at S's start: the front a length in) to the end of the exit edge
    free = (s.getLength() - vehicle.length) / s.getSpeed() + time + out.getLength() / out.getSpeed()
    return {"duration": float(np.mean(durations)), "free": free, "n": len(durations)}
