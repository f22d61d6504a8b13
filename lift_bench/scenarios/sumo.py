"""Scenario kind ``sumo``: a user's own network and demand, read and made self-contained.

Read: a ``.sumocfg`` (its net, route and additional files, begin, end and seed, as SUMO
reads them, through sumolib), or a kind ``sumo`` YAML naming either a sumocfg or a net and
route files. Built:

The net is copied into the build folder; the route files (and additional files, for the
demand and vehicle types they may hold) are copied into ``inputs/``, and the stopping
places the additional files define (bus stops, parking areas, ...) into
``<name>.stops.add.xml``, which SUMO's models load: a vehicle's ``<stop>`` names them.
Their signal programs replace the net's own of the same traffic light in the copied net,
which every model reads. SUMO's own ``duarouter`` expands trips, flows, route and type
distributions into one explicit ``<vehicle>`` per departure with its route written out,
seeded, so every model drives the same vehicles.

A configuration that begins late (a ``<begin>`` of 53 990 s, as SUMO's own scenarios
have) runs from its begin: the scenario's clock is moved back by it (departures, stops'
times, signal programs' offsets), so every model simulates the horizon from there and no
run carries hours of an empty network. Vehicles departing at or after the horizon are
dropped, as every model would never insert them. Each vehicle of a vType with a speed
spread gets its speed factor drawn (seeded) and written in, so that every model drives
the same desired speeds.
"""

from __future__ import annotations

import gzip
import math
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import sumolib

from ..config import BASE_PERIOD, MAX_DEPARTURES, Scenario, SumoFiles
from ..errors import UserError
from ..scenario_files import SumoBody, common_fields, existing_file, name_from_file
from ..schema import ConfigError, build as build_schema
from ..sumo_tools import road_edges, run_tool
from .common import STOPS_SUFFIX
from .routes import RouteGroups, write_speed_factors

INPUTS = "inputs"
STOPPING_PLACES = ("busStop", "trainStop", "containerStop", "chargingStation", "parkingArea")
# what of an additional file the scenario uses: its demand, vehicle types and routes
# (duarouter reads them there as SUMO does: Bologna's Pasubio defines its buses so), the
# stopping places and the signal programs
DEMAND = ("vehicle", "trip", "flow")
LOADED = {*DEMAND, "vType", "vTypeDistribution", "route", "routeDistribution", "tlLogic", *STOPPING_PLACES}


def from_sumocfg(path: Path, horizon: float | None) -> Scenario:
    """A ``.sumocfg`` given as the scenario: kind ``sumo``, named after the file; its end is
    the horizon unless ``horizon`` (the command line's) is given."""
    if not path.is_file():
        raise ConfigError(f"{path}: no such SUMO configuration file")
    files = read_sumocfg(path)
    return Scenario(name=name_from_file(path.name.removesuffix(".sumocfg")), kind="sumo",
                    horizon=_horizon(horizon, files, path.name), seed=files.seed or 0,
                    vehicle=None, demand=None, layout=files, source=path.name)


def from_yaml(path: Path, top, body: dict, horizon: float | None) -> Scenario:
    """A kind ``sumo`` YAML (``scenario_files.read_scenario_file``'s parts): its files resolved
    against its folder, a sumocfg's own paths against the sumocfg's."""
    given = build_schema(SumoBody, body, path.name)
    if given.sumocfg:
        files = read_sumocfg(existing_file(given.sumocfg, path.parent, path.name, "sumocfg"))
    else:
        files = SumoFiles(
            net=existing_file(given.net, path.parent, path.name, "net"),
            routes=tuple(existing_file(r, path.parent, path.name, f"routes[{i}]") for i, r in enumerate(given.routes)),
            additional=tuple(existing_file(a, path.parent, path.name, f"additional[{i}]")
                             for i, a in enumerate(given.additional)),
        )
    return Scenario(horizon=_horizon(top.horizon or horizon, files, path.name), vehicle=None, demand=None,
                    layout=files, **common_fields(top, path))


def read_sumocfg(path: Path) -> SumoFiles:
    """Net, route and additional files, begin/end and seed of a .sumocfg (read with sumolib)."""
    try:
        options = {o.name: o.value for o in sumolib.options.readOptions(str(path))}
    except Exception as exc:  # sumolib raises the XML parser's own errors
        raise ConfigError(f"{path.name}: not a readable SUMO configuration ({type(exc).__name__})") from None

    def files(key: str) -> tuple[Path, ...]:
        names = [n.strip() for n in options.get(key, "").split(",") if n.strip()]
        return tuple(existing_file(n, path.parent, path.name, key) for n in names)

    nets = files("net-file")
    if len(nets) != 1:
        raise ConfigError(f"{path.name}: net-file: exactly one network is required")
    routes = files("route-files")
    if not routes:
        raise ConfigError(f"{path.name}: route-files: the configuration has no routes (no vehicle would drive)")
    begin = _seconds(options.get("begin", "0"), path.name, "begin")
    end = options.get("end")
    seed = options.get("seed")
    if seed is not None and not (seed.isdigit() and int(seed) < 2**31):
        raise ConfigError(f"{path.name}: seed: {seed!r} must be an integer in [0, 2^31)")
    end = None if end is None else _seconds(end, path.name, "end")
    if end is not None and begin >= end:
        raise ConfigError(f"{path.name}: begin: {begin:g} s is not before end ({end:g} s): no vehicle would depart")
    return SumoFiles(sumocfg=path.resolve(), net=nets[0], routes=routes, additional=files("additional-files"),
                     begin=begin, end=end, seed=None if seed is None else int(seed))


def _seconds(value: str, source: str, key: str) -> float:
    try:
        return float(sumolib.miscutils.parseTime(value))
    except (ValueError, TypeError):
        raise ConfigError(f"{source}: {key}: {value!r} is not a time") from None


def _horizon(given: float | None, files: SumoFiles, source: str) -> float:
    """The time simulated, from the configuration's begin: ``given`` (the command line's or
    the YAML's), else its end less its begin, to the whole minute below (Wildau's 53 990 to
    61 000 s: 7 000 s), since every series is in minutes (the run's notes say so)."""
    if given is not None:
        return given
    if files.end is None:
        raise ConfigError(f"{source}: horizon: is required (the configuration has no end time; or give --horizon)")
    if files.end <= 0:
        raise ConfigError(f"{source}: end: {files.end:g} s must be > 0")
    horizon = math.floor((files.end - files.begin) / BASE_PERIOD + 1e-9) * BASE_PERIOD
    if horizon <= 0:
        raise ConfigError(f"{source}: end: the configuration runs {files.end - files.begin:g} s, less than the "
                          f"{BASE_PERIOD:g} s of one period of the edge series (or give --horizon)")
    return horizon


def build(scenario: Scenario, folder: Path) -> RouteGroups:
    """Copy and expand ``scenario``'s files into ``folder``; return the inputs' route groups."""
    files: SumoFiles = scenario.layout
    groups = input_groups((*files.routes, *files.additional), files.begin + scenario.horizon)
    net = copy_net(files.net, folder / f"{scenario.name}.net.xml")
    inputs = folder / INPUTS
    inputs.mkdir()
    routes = [copy_input(p, inputs, f"routes{i}") for i, p in enumerate(files.routes)]
    additional = [copy_input(p, inputs, f"additional{i}") for i, p in enumerate(files.additional)]
    given = [el for path in files.additional for el in _elements(path)]  # the user's additional files, parsed once
    apply_signal_programs(net, given, files.begin, scenario.source)
    try:
        expand_routes(net, routes, additional, folder / f"{scenario.name}.rou.xml", scenario.seed,
                      files.begin, scenario.horizon)
    except UserError as exc:
        raise UserError(f"{scenario.source}: routes: {exc}") from None
    write_stopping_places(given, folder / f"{scenario.name}{STOPS_SUFFIX}")
    return groups


def build_notes(files: SumoFiles, horizon: float) -> list[str]:
    """The run's notes on the user's files: where its clock starts, how much of the
    configuration's time it covers, and what of the additional files no model loads
    (detectors, ...), counted by element."""
    notes = []
    if files.begin > 0:
        notes.append(f"the configuration begins at {files.begin:g} s: every model runs it from there, and this "
                     f"run's times count from that begin (its 0 s is the scenario's {files.begin:g} s; the "
                     "departures, stops' times and signal programs' offsets are moved back by it)")
    if files.end is not None and files.begin + horizon < files.end:
        notes.append(f"the run covers {horizon:g} s of the configuration's {files.end - files.begin:g} s from its "
                     "begin (the horizon; the configuration's own, to the whole minute below, unless given)")
    return notes + _unloaded_notes(files.additional)


def _unloaded_notes(additional: tuple[Path, ...]) -> list[str]:
    counts: dict[str, int] = {}
    for path in additional:
        for el in _elements(path):
            if el.tag not in LOADED and isinstance(el.tag, str):
                counts[el.tag] = counts.get(el.tag, 0) + 1
    if not counts:
        return []
    what = ", ".join(f"{tag} x {n}" for tag, n in sorted(counts.items()))
    return [f"the additional files' {what} are not loaded by any model, so nothing writes outside the run "
            "(their vehicles, vehicle types, routes, stopping places and signal programs are)"]


def apply_signal_programs(net: Path, elements: list, begin: float, source: str) -> None:
    """Put the additional files' signal programs (``<tlLogic>``, among their top-level
    ``elements``, in file order) into the copied ``net`` in place of its own for the same
    traffic light: SUMO runs the last program it loads for a light, so the user's scenario
    runs those, and so must every model (LIFT and lwr read the net's). A program for a
    light the net does not have, or whose phases have another number of signals than the
    net's light, is the user's error. Where the scenario begins at ``begin`` > 0, which its
    runs count as 0 s, every program's offset is moved back by it: a light is at (t -
    offset) mod its cycle at time t in SUMO, as in LIFT, so each shows at 0 s what it showed
    at the begin."""
    programs = {el.get("id"): el for el in elements if el.tag == "tlLogic"}  # the last loaded is the one SUMO runs
    if not programs and begin <= 0:
        return
    tree = ET.parse(net)
    root = tree.getroot()
    lights = [i for i, el in enumerate(root) if el.tag == "tlLogic"]
    known = {root[i].get("id") for i in lights}
    unknown = sorted(set(programs) - known)
    if unknown:
        raise UserError(f"{source}: additional: a signal program for traffic light {unknown[0]!r}, which the net "
                        "does not have")
    for i in lights:
        light = root[i].get("id")
        if light in programs:
            size = {len(p.get("state", "")) for p in root[i].iter("phase")}
            given = {len(p.get("state", "")) for p in programs[light].iter("phase")}
            if not given or given != size:
                raise UserError(f"{source}: additional: the signal program for traffic light {light!r} has phases of "
                                f"{'/'.join(map(str, sorted(given))) or 'no'} signals, the net's light has "
                                f"{'/'.join(map(str, sorted(size)))}")
            root[i] = programs[light]
        if begin > 0:
            _move_offset(root[i], begin)
    tree.write(net, encoding="UTF-8", xml_declaration=True)


def _move_offset(program: ET.Element, begin: float) -> None:
    cycle = sum(float(sumolib.miscutils.parseTime(p.get("duration", "0"))) for p in program.iter("phase"))
    if cycle > 0:
        offset = float(sumolib.miscutils.parseTime(program.get("offset", "0")))
        program.set("offset", repr(round((offset - begin) % cycle, 6)))


def _elements(path: Path) -> list:
    """The top-level elements of a user's (optionally gzipped) XML file."""
    try:
        with (gzip.open(path) if path.suffix == ".gz" else open(path, "rb")) as fh:
            return list(ET.parse(fh).getroot())
    except (ET.ParseError, OSError, EOFError) as exc:
        raise UserError(f"{path.name}: not valid XML ({exc})") from None


def write_stopping_places(elements: list, out: Path) -> None:
    """Copy the stopping places among the additional files' top-level ``elements`` into
    ``out`` (none: no file). SUMO's
    models load it: a vehicle's ``<stop busStop=...>`` names one, and SUMO refuses a stop
    at a place it does not know. Detectors and the like stay out: they would write their
    outputs outside the run (``build_notes``); the signal programs are in the net
    (``apply_signal_programs``)."""
    places = [el for el in elements if el.tag in STOPPING_PLACES]
    if places:
        root = ET.Element("additional")
        root.extend(places)
        ET.indent(root)
        ET.ElementTree(root).write(out, encoding="UTF-8", xml_declaration=True)


def copy_net(source: Path, target: Path) -> Path:
    """Copy a (possibly gzipped) net and check that it is a road network."""
    opener = gzip.open if source.suffix == ".gz" else open
    with opener(source, "rb") as src, open(target, "wb") as dst:
        shutil.copyfileobj(src, dst)
    return check_net(target, source.name)


def check_net(net_file: Path, source: str) -> Path:
    """``net_file``, checked to be a readable SUMO network with roads for cars."""
    try:
        net = sumolib.net.readNet(str(net_file))
    except Exception as exc:  # sumolib passes on the XML parser's errors
        raise UserError(f"{source}: not a readable SUMO network ({type(exc).__name__}: {exc})") from None
    if not road_edges(net):
        raise UserError(f"{source}: the network has no normal edges that cars may use")
    return net_file


def copy_input(source: Path, folder: Path, stem: str) -> Path:
    """Copy under a fixed name (``routes0.xml``): user names may hold commas or spaces,
    which SUMO's file lists cannot take."""
    target = folder / (stem + ".xml" + (".gz" if source.suffix == ".gz" else ""))
    shutil.copyfile(source, target)
    return target


def expand_routes(net: Path, routes: list[Path], additional: list[Path], out: Path, seed: int,
                  begin: float, horizon: float) -> None:
    """Write ``out`` with one explicit vehicle per departure in [begin, begin + horizon),
    its times counted from ``begin``.

    All files are in ``out``'s folder (or below it) and passed by relative path: a user's
    folder names may hold commas, which SUMO takes as list separators."""
    args = [
        "--net-file", net.name,
        "--route-files", ",".join(str(p.relative_to(out.parent)) for p in routes),
        "--output-file", out.name,
        "--alternatives-output", out.with_suffix(".alt.xml").name,
        "--begin", repr(begin),
        "--end", repr(begin + horizon),
        "--seed", str(seed),
        "--unsorted-input", "true",
        "--no-step-log", "true",
        "--no-warnings", "true",
    ]
    if additional:
        args += ["--additional-files", ",".join(str(p.relative_to(out.parent)) for p in additional)]
    run_tool("duarouter", args, cwd=out.parent)
    out.with_suffix(".alt.xml").unlink(missing_ok=True)
    _finish_routes(out, horizon, seed, begin)


def input_groups(routes: tuple[Path, ...], end: float) -> RouteGroups:
    """Flow ids and vehicles' named routes, read from the user's route files and the
    additional files, which may hold demand too (so that an error names the user's file).
    Refuses files that ask for more than MAX_DEPARTURES departures before ``end`` (on the
    files' own clock: the begin plus the horizon), before duarouter would spend hours
    writing them."""
    flows, named, departures = set(), {}, 0.0
    for path in routes:
        try:
            for _, el in ET.iterparse(gzip.open(path) if path.suffix == ".gz" else path):
                if el.tag in ("person", "container", "personFlow", "containerFlow"):
                    raise UserError(f"{path.name}: {el.tag} {el.get('id')!r}: persons and containers are not supported")
                if el.tag == "flow":
                    flows.add(el.get("id"))
                    departures += flow_size(el, end)
                elif el.tag in ("vehicle", "trip"):
                    departures += 1
                    if el.get("route"):
                        named[el.get("id")] = el.get("route")
                if departures > MAX_DEPARTURES:
                    raise UserError(f"{path.name}: the demand asks for more than {MAX_DEPARTURES} departures "
                                    "before the horizon, more than liftbench runs")
        except (ET.ParseError, OSError, EOFError) as exc:
            raise UserError(f"{path.name}: not valid XML ({exc})") from None
    return RouteGroups(frozenset(flows), named)


def flow_size(flow: ET.Element, horizon: float) -> float:
    """Expected departures of a ``<flow>`` before ``horizon`` (0 where an attribute is not
    a number: duarouter reports that)."""
    try:
        begin = float(sumolib.miscutils.parseTime(flow.get("begin", "0")))
        end = min(float(sumolib.miscutils.parseTime(flow.get("end", f"{horizon}"))), horizon)
        span = max(0.0, end - begin)
        if flow.get("number") is not None:
            return float(flow.get("number"))
        if flow.get("vehsPerHour") is not None:
            return float(flow.get("vehsPerHour")) * span / 3600.0
        if flow.get("probability") is not None:
            return float(flow.get("probability")) * span
        period = flow.get("period")
        if period is not None:
            if period.startswith("exp("):  # exponential gaps at this rate (1/s)
                return float(period[4:-1]) * span
            return span / float(period)
    except (ValueError, TypeError, ZeroDivisionError):
        return 0.0
    return 0.0


# a stop's absolute times (SUMO's <stop>), which a late begin moves back with the departures
STOP_TIMES = ("until", "arrival", "started", "ended")


def _finish_routes(path: Path, horizon: float, seed: int, begin: float = 0.0) -> None:
    """Count the times from ``begin``, drop vehicles departing at or after the horizon and
    SUMO's header comment, put every vType first (duarouter writes each before its first
    vehicle, SUMO loads routes in steps, and the micro model sets its preset on every type at
    the start), and draw the speed factors (``write_speed_factors``)."""
    tree = ET.parse(path)
    root = tree.getroot()
    root.attrib.clear()  # the schema location: SUMO does not need it
    vtypes = [el for el in root if el.tag == "vType"]
    for el in vtypes:
        root.remove(el)
    root[:0] = vtypes
    for el in list(root):
        if el.tag != "vehicle":
            continue
        try:
            depart = float(el.get("depart", ""))
        except ValueError:
            raise UserError(f"vehicle {el.get('id')!r}: depart={el.get('depart')!r}: liftbench needs "
                            "numeric departure times") from None
        if begin > 0:
            depart -= begin
            el.set("depart", repr(round(depart, 6)))
            for stop in el.iter("stop"):
                for key in STOP_TIMES:
                    if stop.get(key) is not None:
                        stop.set(key, repr(round(float(sumolib.miscutils.parseTime(stop.get(key))) - begin, 6)))
        if depart >= horizon:
            root.remove(el)
    write_speed_factors(root, seed)
    ET.indent(tree, space="    ")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    with open(path, "a") as fh:
        fh.write("\n")
