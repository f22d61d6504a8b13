"""What every scenario builder shares: plain-XML writing, netconvert, seeded departures.

A build folder holds the plain XML inputs, ``<name>.net.xml``, ``<name>.rou.xml`` with one
``<vehicle>`` per departure, ``departures.csv`` (the same departures for engines that do not
read SUMO routes, see ``routes``) and ``build.json``. Every file is a pure function of the scenario config:
no dates, no unordered iteration, so a rebuild is byte-identical.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import sumolib

from ..config import Scenario
from ..errors import UserError
from ..sumo_tools import run_tool, strip_header
from .routes import VehicleMix, vehicle_mix


BUILD_INFO = "build.json"


@dataclass(frozen=True)
class Departure:
    id: str
    route: str
    depart: float
    lane: int


STOPS_SUFFIX = ".stops.add.xml"  # a scenario's stopping places (``sumo.write_stopping_places``)


@dataclass(frozen=True)
class BuiltScenario:
    """Paths of a built scenario; everything a model run needs.

    ``vehicle_mix`` is read from the route file once per object and travels with it to
    the worker processes (a cached property lives in the pickled ``__dict__``), so the
    checks, the manifest and the LIFT and lwr runs do not each parse the route file.
    """

    name: str
    folder: Path
    horizon: float
    seed: int
    signals_at_route_ends: bool = False  # the scenario switch LIFT and lwr honour (see Scenario)

    @property
    def net(self) -> Path:
        return self.folder / f"{self.name}.net.xml"

    @property
    def routes(self) -> Path:
        return self.folder / f"{self.name}.rou.xml"

    @property
    def departures(self) -> Path:
        return self.folder / "departures.csv"

    @property
    def stops(self) -> Path | None:
        """The stopping places SUMO's models load (a ``sumo`` scenario's; None: it has none)."""
        path = self.folder / f"{self.name}{STOPS_SUFFIX}"
        return path if path.is_file() else None

    @cached_property
    def vehicle_mix(self) -> VehicleMix:
        return vehicle_mix(self.routes)


def fmt(value) -> str:
    """Attribute formatting: floats with 2 decimals, everything else as str."""
    if isinstance(value, float):
        return f"{value:.2f}"
    return str(value)


def element(tag: str, indent: int = 1, close: bool = True, **attrs) -> str:
    body = " ".join(f'{k.rstrip("_")}={quoteattr(fmt(v))}' for k, v in attrs.items() if v is not None)
    return f"{'    ' * indent}<{tag} {body}{'/' if close else ''}>"


def write_xml(path: Path, root: str, lines: list[str]) -> None:
    text = '<?xml version="1.0" encoding="UTF-8"?>\n' + f"<{root}>\n" + "\n".join(lines) + f"\n</{root}>\n"
    path.write_text(text)


def netconvert(folder: Path, name: str, inputs: dict[str, str]) -> Path:
    """Run netconvert on the plain-XML files named in ``inputs`` (option -> file)."""
    args = []
    for option, file in inputs.items():
        args += [f"--{option}", file]
    args += [
        "--output-file", f"{name}.net.xml",
        "--no-turnarounds", "true",
        "--offset.disable-normalization", "true",
        "--tls.discard-simple", "false",
        "--junctions.join", "false",
        "--geometry.remove", "false",
    ]
    run_tool("netconvert", args, cwd=folder)
    net = folder / f"{name}.net.xml"
    strip_header(net)
    return net


def poisson_departures(scenario: Scenario, first_edge_lanes: dict[str, int]) -> list[Departure]:
    """Seeded Poisson departures with piecewise-constant rates, cut at the horizon.

    Each route draws from its own stream (seed, crc32 of its name), so editing one route's
    rates leaves the other routes' departures unchanged. Restarting the exponential gaps at
    every interval boundary is exact for a Poisson process (memorylessness). A route's k-th
    vehicle departs on lane k mod (lanes of its first edge): SUMO's ``best`` would put all
    vehicles on one lane. Times are rounded to 0.01 s so that every model reads the same
    numbers from the files.
    """
    demand = scenario.demand
    departures = []
    for name, route in demand.routes.items():
        rng = np.random.default_rng([scenario.seed, zlib.crc32(name.encode())])
        lanes = first_edge_lanes[route.edges[0]]
        times = []
        for k, rate in enumerate(route.rates):
            start, end = k * demand.interval, (k + 1) * demand.interval
            if rate <= 0:
                continue
            t = start
            while True:
                t += rng.exponential(3600.0 / rate)
                if t >= end:
                    break
                times.append(round(t, 2))
        times = [t for t in times if t < scenario.horizon]
        departures += [Departure(f"{name}.{i}", name, t, i % lanes) for i, t in enumerate(times)]
    order = {name: i for i, name in enumerate(demand.routes)}
    departures.sort(key=lambda d: (d.depart, order[d.route], d.id))
    return departures


def write_demand(scenario: Scenario, folder: Path) -> None:
    """Write the route file of a corridor or lanedrop ``scenario`` into a folder with its net."""
    net = sumolib.net.readNet(str(folder / f"{scenario.name}.net.xml"))
    for name, route in scenario.demand.routes.items():
        _check_route(net, name, route.edges, scenario.source)
    lanes = {r.edges[0]: net.getEdge(r.edges[0]).getLaneNumber() for r in scenario.demand.routes.values()}
    departures = poisson_departures(scenario, lanes)
    lines = [vtype_element(scenario)]
    lines += [element("route", id=n, edges=" ".join(r.edges)) for n, r in scenario.demand.routes.items()]
    lines += [
        element(
            "vehicle", id=d.id, type="car", route=d.route, depart=d.depart,
            departLane=d.lane, departPos="base", departSpeed="max",
        )
        for d in departures
    ]
    write_xml(folder / f"{scenario.name}.rou.xml", "routes", lines)


def vtype_element(scenario: Scenario) -> str:
    """The scenario's single vehicle type: no speed heterogeneity (speedDev 0)."""
    v = scenario.vehicle
    return element(
        "vType", id="car", length=v.length, minGap=v.min_gap, desiredMaxSpeed=scenario.speed,
        speedFactor="1", speedDev="0", startupDelay=v.startup_delay, accel=v.accel, decel=v.decel,
    )


def _check_route(net, name: str, edges: tuple[str, ...], source: str) -> None:
    for edge_id in edges:
        if not net.hasEdge(edge_id):
            raise UserError(f"{source}: demand.routes.{name}.edges: edge {edge_id!r} is not in the network")
    for a, b in zip(edges, edges[1:]):
        if net.getEdge(b) not in net.getEdge(a).getOutgoing():
            raise UserError(f"{source}: demand.routes.{name}.edges: the network has no connection from {a} to {b}")


def check_observed_edges(scenario: Scenario, net) -> None:
    for edge_id in scenario.observed_edges:
        if not net.hasEdge(edge_id):
            raise UserError(f"{scenario.source}: observed_edges: edge {edge_id!r} is not in the network")


def write_build_info(scenario: Scenario, folder: Path, vehicles: int, notes: list[str],
                     features: dict[str, int] | None = None) -> None:
    """``notes``: what a reader of the results must know about this build (vehicle types);
    ``vehicle_features``: how many vehicles ask SUMO for what LIFT, lwr and uxsim do not
    do (``routes.FEATURES``)."""
    info = {
        "scenario": scenario.name,
        "kind": scenario.kind,
        "source": scenario.source,
        "seed": scenario.seed,
        "horizon": scenario.horizon,
        "vehicles": vehicles,
        "signals_at_route_ends": scenario.signals_at_route_ends,
        "notes": notes,
        "vehicle_features": features or {},
    }
    (folder / BUILD_INFO).write_text(json.dumps(info, indent=2, sort_keys=True) + "\n")


def read_build_info(folder: Path) -> dict:
    return json.loads((folder / BUILD_INFO).read_text())
