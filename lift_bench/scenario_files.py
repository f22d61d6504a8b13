"""Reading scenario files: a scenario YAML of any kind, or an OpenStreetMap file given as
the scenario, into ``config.Scenario``.

``read_scenario_file`` splits a YAML into the keys every kind has and the kind's body;
``scenario_from`` builds any kind but ``sumo`` from them (``scenarios.sumo`` reads a user's
SUMO files, with ``common_fields`` and ``existing_file`` from here). The types the files
describe, and the checks of a scenario as a whole, are ``config``'s.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

from . import schema
from .config import (LAYOUTS, MAX_HORIZON, MAX_SEED, OSM_SIGNALS, OSM_SUFFIXES, REFERENCE_MODELS, SCENARIO_DIR,
                     SCENARIO_NAME, Demand, GridDemand, GridLayout, OsmFiles, RandomTrips, Scenario, Vehicle)
from .schema import ConfigError, all_of, at_most, each, field, non_negative, positive, sumo_id


@dataclass(frozen=True, kw_only=True)
class _OsmBody:
    osm: str = field(doc="the OpenStreetMap file (.osm, .osm.xml or .osm.gz)")
    signals: str = field("static", check=lambda v: None if v in OSM_SIGNALS else
                         f"must be one of {', '.join(OSM_SIGNALS)}", doc="the type of every guessed signal")
    trips: RandomTrips = field(RandomTrips(), doc="random demand (unless routes are given)")
    routes: list[str] = field([], doc="your own route files on the imported network, instead of random trips")

    def validate(self) -> str | None:
        if not self.osm.endswith(OSM_SUFFIXES):
            return f"osm: {self.osm}: must be an OpenStreetMap file ({', '.join(OSM_SUFFIXES)})"
        return None


@dataclass(frozen=True, kw_only=True)
class _BuiltinBody:
    vehicle: Vehicle = field(Vehicle())
    demand: Demand = field()


@dataclass(frozen=True, kw_only=True)
class _GridBody:
    vehicle: Vehicle = field(Vehicle())
    demand: GridDemand = field()
    layout: GridLayout = field(GridLayout())


@dataclass(frozen=True, kw_only=True)
class SumoBody:
    """The body of a kind ``sumo`` YAML: the user's files as written (``scenarios.sumo`` reads
    them)."""

    sumocfg: str | None = field(None, doc=".sumocfg whose net, routes, additional files and begin/end are used")
    net: str | None = field(None, doc="a .net.xml (with routes, instead of sumocfg)")
    routes: list[str] = field([], doc="route files: vehicles, trips, flows, route distributions")
    additional: list[str] = field([], doc="additional files holding vehicle types")

    def validate(self) -> str | None:
        if self.sumocfg and (self.net or self.routes):
            return "sumocfg: give either sumocfg or net and routes, not both"
        if not self.sumocfg and not self.net:
            return "net: is required (or sumocfg)"
        if self.net and not self.routes:
            return "routes: is required with net (one or more route files)"
        return None


@dataclass(frozen=True, kw_only=True)
class _ScenarioFile:
    """The keys every scenario kind has; the rest of the file is the kind's body."""

    name: str = field(check=lambda n: None if SCENARIO_NAME.fullmatch(n) else
                      "must be 1 to 100 letters, digits, '_', '-' or '.', not starting with '.' or '-'")
    kind: str = field(check=lambda k: None if k in LAYOUTS else f"must be one of {', '.join(LAYOUTS)}")
    horizon: float | None = field(None, check=all_of(positive, at_most(MAX_HORIZON)), doc="simulated seconds (kind sumo: the sumocfg's end; kind osm: 3600)")
    seed: int = field(0, check=all_of(non_negative, at_most(MAX_SEED)))
    observed_edges: list[str] = field([], check=each(sumo_id), doc="edges that compare and fd show by default")
    reference: str = field("micro", check=lambda m: None if m in REFERENCE_MODELS else
                           f"must be one of {', '.join(REFERENCE_MODELS)}",
                           doc="the model compare, fd and report judge the others against")
    signals_at_route_ends: bool = field(
        False, doc="a vehicle whose route ends on a signalized edge waits for its green (LIFT and lwr; "
                   "SUMO's vehicles arrive before the stop line)",
    )


_COMMON_KEYS = {f.name for f in dataclasses.fields(_ScenarioFile)}


def read_scenario_file(name_or_path: str | Path) -> tuple[Path, _ScenarioFile, dict]:
    """A built-in scenario by name (``corridor``) or any scenario YAML by path: its file, the
    keys every kind has (validated) and the rest, the kind's body (``scenario_from``, or for
    kind ``sumo`` ``scenarios.sumo``, which reads the user's SUMO files)."""
    path = schema.find_yaml(name_or_path, SCENARIO_DIR, "scenario")
    raw = schema.read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path.name}: <top level>: must be a mapping of keys")
    top = schema.build(_ScenarioFile, {k: v for k, v in raw.items() if k in _COMMON_KEYS}, path.name)
    return path, top, {k: v for k, v in raw.items() if k not in _COMMON_KEYS}


def common_fields(top: _ScenarioFile, path: Path) -> dict:
    """The Scenario fields a file's common keys give."""
    return dict(name=top.name, kind=top.kind, seed=top.seed, source=path.name, observed_edges=top.observed_edges,
                reference=top.reference, signals_at_route_ends=top.signals_at_route_ends)


def scenario_from(path: Path, top: _ScenarioFile, body: dict, horizon: float | None = None) -> Scenario:
    """The scenario of a YAML of any kind but ``sumo``; ``horizon`` (the command line's)
    stands in for a file that has none (``with_overrides`` applies it)."""
    if top.kind == "sumo":
        raise ValueError("kind sumo: its files are read by scenarios.sumo.from_yaml")
    common = common_fields(top, path)
    given = top.horizon or horizon
    if top.kind == "osm":
        osm = schema.build(_OsmBody, body, path.name)
        files = OsmFiles(osm=existing_file(osm.osm, path.parent, path.name, "osm"), signals=osm.signals,
                         trips=None if osm.routes else osm.trips,
                         routes=tuple(existing_file(r, path.parent, path.name, f"routes[{i}]")
                                      for i, r in enumerate(osm.routes)))
        return Scenario(horizon=given or OSM_HORIZON, vehicle=None, demand=None, layout=files, **common)
    if given is None:
        raise ConfigError(f"{path.name}: horizon: is required")
    if top.kind == "grid":
        grid = schema.build(_GridBody, body, path.name)
        return Scenario(horizon=given, vehicle=grid.vehicle, demand=grid.demand, layout=grid.layout, **common)
    layout_raw = body.pop("layout", None)
    if layout_raw is None:
        raise ConfigError(f"{path.name}: layout: is required")
    builtin = schema.build(_BuiltinBody, body, path.name)
    layout = schema.build(LAYOUTS[top.kind], layout_raw, path.name, "layout")
    return Scenario(horizon=given, vehicle=builtin.vehicle, demand=builtin.demand, layout=layout, **common)


def existing_file(path: str, base: Path, source: str, key: str) -> Path:
    """``path`` (a file's ``key``) resolved against ``base``; it must be a file."""
    resolved = (base / path).resolve()
    if not resolved.is_file():
        raise ConfigError(f"{source}: {key}: {path}: no such file")
    return resolved


OSM_HORIZON = 3600.0  # s: an OpenStreetMap file or osm YAML without a horizon


def osm_scenario(path: Path, horizon: float | None) -> Scenario:
    """An OpenStreetMap file given as the scenario: kind ``osm``, random trips, named after it."""
    if not path.is_file():
        raise ConfigError(f"{path}: no such OpenStreetMap file")
    stem = next(path.name.removesuffix(s) for s in sorted(OSM_SUFFIXES, key=len, reverse=True)
                if path.name.endswith(s))
    return Scenario(name=name_from_file(stem), kind="osm", horizon=horizon or OSM_HORIZON, seed=0, vehicle=None,
                    demand=None, layout=OsmFiles(osm=path.resolve()), source=path.name)


def name_from_file(stem: str) -> str:
    """A scenario name from a file's name: what a results folder may be called."""
    return re.sub(r"[^A-Za-z0-9_.-]", "_", stem).lstrip(".-")[:100] or "sumo"


SCENARIO_SUFFIXES = (".yaml", ".yml", ".sumocfg")
