"""Typed, validated scenario definitions: what to simulate.

A scenario YAML (``scenarios/<name>.yaml``) says what to simulate: the kind, the layout,
the signal plans, the vehicle type, the demand, the horizon and the seed; for kind
``sumo``, which of a user's own files to use (``scenarios.sumo`` reads them, and
``scenarios.load_scenario`` takes any target a user names). This module holds the types and
the checks of a scenario as a whole (``with_overrides``); ``scenario_files`` reads the files
into them. How each model is parameterised is a preset's job (``presets``).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from pathlib import Path

from .schema import (ConfigError, all_of, at_most, between, each, field, non_empty, non_negative, positive, sumo_id,
                     zero_or)

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = PACKAGE_ROOT / "scenarios"
SIGNAL_STATES = set("GgyrsuoO")
REFERENCE_MODELS = ("micro", "lwr")
# a scenario's name is a folder name in the results store: no '/', no leading '.' or '-'
SCENARIO_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")

# Upper bounds on what a scenario may ask for. Each is far beyond any study we know of and
# keeps a typo (a rate of 1e7 veh/h, a horizon of 600000000 s) from running for days or
# filling the disk before anything fails.
MAX_HORIZON = 7 * 86400.0  # s
BASE_PERIOD = 60.0  # s: every model's edge series come in minutes, so a horizon is whole minutes
MAX_SEED = 2**31 - 1  # SUMO's --seed is a C int
MAX_DEPARTURES = 2_000_000
MAX_RATE = 36_000.0  # veh/h per route: ten a second
MAX_LANES = 16
MAX_LENGTH = 100_000.0  # m, any one edge
MAX_SPEED = 100.0  # m/s
MAX_VEHICLE = 50.0  # m, length or gap


def _bounded(limit: float, why: str = ""):
    return all_of(positive, at_most(limit, why))


LENGTH = between(1.0, MAX_LENGTH, " m")
SPEED = between(0.5, MAX_SPEED, " m/s")
GRID_SIZE = between(2, 40)  # junctions per side


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """The single vehicle type of a scenario (the paper has no speed heterogeneity)."""

    length: float = field(5.0, check=between(0.5, MAX_VEHICLE, " m"))
    min_gap: float = field(2.5, check=all_of(non_negative, at_most(MAX_VEHICLE)))
    startup_delay: float = field(0.75, check=all_of(non_negative, at_most(60.0)))
    accel: float = field(2.6, check=between(0.1, 20.0, " m/s^2"))
    decel: float = field(4.5, check=between(0.1, 20.0, " m/s^2"))

    @property
    def effective_length(self) -> float:
        return self.length + self.min_gap


@dataclass(frozen=True, kw_only=True)
class RouteDemand:
    """One route and its piecewise-constant departure rates (veh/h per demand interval)."""

    edges: list[str] = field(check=all_of(non_empty, each(sumo_id)))
    rates: list[float] = field(check=all_of(non_empty, each(all_of(non_negative, at_most(MAX_RATE, " veh/h")))))


@dataclass(frozen=True, kw_only=True)
class Demand:
    interval: float = field(900.0, check=_bounded(MAX_HORIZON), doc="length of one rate interval (s)")
    routes: dict[str, RouteDemand] = field(check=non_empty)

    def validate(self) -> str | None:
        for name in self.routes:
            problem = sumo_id(name)
            if problem:
                return f"routes: route name {problem}"
        if all(sum(r.rates) == 0 for r in self.routes.values()):
            return "routes: every rate is zero: the demand is empty"
        return None

    def expected_departures(self, horizon: float) -> float:
        """Mean number of departures before ``horizon`` (the Poisson rates' integral)."""
        total = 0.0
        for route in self.routes.values():
            for k, rate in enumerate(route.rates):
                start = k * self.interval
                if start >= horizon:
                    break
                total += rate * (min(start + self.interval, horizon) - start) / 3600.0
        return total


@dataclass(frozen=True, kw_only=True)
class Phase:
    duration: float = field(check=_bounded(3600.0))
    state: str = field(check=non_empty)

    def validate(self) -> str | None:
        bad = set(self.state) - SIGNAL_STATES
        if bad:
            return f"state: unknown signal state {''.join(sorted(bad))!r} (use G g y r)"
        return None


def _plan_problem(name: str, plan: tuple[Phase, ...], cycle: float, links: int) -> str | None:
    total = sum(p.duration for p in plan)
    if abs(total - cycle) > 1e-9:
        return f"{name}: phases add up to {total:g} s, not the cycle of {cycle:g} s"
    for i, p in enumerate(plan):
        if len(p.state) != links:
            return f"{name}[{i}].state: {p.state!r} must have {links} character(s), one per movement"
    for m in range(links):
        if not any(p.state[m] in "Gg" for p in plan):
            which = f"movement {m + 1} ({'main' if m == 0 else 'minor street'})" if links > 1 else "the movement"
            return f"{name}: {which} is never green (G or g): its vehicles would wait forever"
    return None


@dataclass(frozen=True, kw_only=True)
class CorridorSignals:
    """Fixed-time plans: ``plain`` for one-movement junctions, ``merge`` for the minor street's.

    Junction J_i runs its plan shifted by ``(i - 1) * offset_step`` seconds. In ``merge``
    states, the first character is the main movement, the second the minor street's.
    """

    cycle: float = field(check=_bounded(7200.0))
    offset_step: float = field(0.0, check=all_of(non_negative, at_most(7200.0)))
    plain: list[Phase] = field(check=non_empty)
    merge: list[Phase] = field(check=non_empty)

    def validate(self) -> str | None:
        return _plan_problem("plain", self.plain, self.cycle, 1) or _plan_problem(
            "merge", self.merge, self.cycle, 2
        )


@dataclass(frozen=True, kw_only=True)
class CorridorLayout:
    """A one-way single-lane corridor L1..Ln with signals J1..J(n-1) and one minor street.

    ``entry_length`` > 0 adds an unsignalized entry edge L0 where the main demand is
    inserted, so that L1, like every observed link, is filled by the network and not by
    SUMO's insertion (the paper's LIFT code has such "external" links; see docs/scenarios.md).
    """

    links: int = field(6, check=lambda n: None if 2 <= n <= 200 else "must be in [2, 200]")
    link_length: float = field(110.0, check=LENGTH)
    intersection_length: float = field(15.0, check=between(0.1, 1000.0, " m"))
    speed: float = field(12.5, check=SPEED)
    minor_length: float = field(200.0, check=LENGTH)
    minor_junction: int = field(3, check=positive, doc="index i of the junction J_i it joins")
    entry_length: float = field(0.0, check=zero_or(LENGTH),
                                doc="entry edge L0 before L1 (0: none)")
    signals: CorridorSignals = field()

    def validate(self) -> str | None:
        if self.minor_junction > self.links - 1:
            return f"minor_junction: J{self.minor_junction} does not exist (J1..J{self.links - 1})"
        return None


@dataclass(frozen=True, kw_only=True)
class ChainEdge:
    id: str = field(check=sumo_id)
    length: float = field(check=LENGTH)
    lanes: int = field(check=_bounded(MAX_LANES))


@dataclass(frozen=True, kw_only=True)
class LanedropLayout:
    """A straight unsignalized motorway: a chain of edges whose lane count may drop."""

    speed: float = field(35.0, check=SPEED)
    edges: list[ChainEdge] = field(check=lambda e: None if len(e) >= 2 else "needs >= 2 edges")

    def validate(self) -> str | None:
        ids = [e.id for e in self.edges]
        if len(set(ids)) != len(ids):
            return "edges: edge ids must be unique"
        return None


GRID_TLS_LAYOUTS = ("incoming", "opposites")


@dataclass(frozen=True, kw_only=True)
class GridSignals:
    """The fixed-time plan netconvert writes for every grid junction (``--tls.*``).

    ``incoming``: each approach has its own green, so no movement ever has to yield.
    ``opposites``: opposite approaches share a green and left turns are permissive (``g``):
    SUMO makes them yield to oncoming traffic, and LIFT and lwr do, by gap acceptance (the run notes it).
    """

    layout: str = field("incoming", check=lambda v: None if v in GRID_TLS_LAYOUTS else
                        f"must be one of {', '.join(GRID_TLS_LAYOUTS)}")
    green: float = field(20.0, check=_bounded(600.0), doc="green of each phase (s)")
    yellow: float = field(3.0, check=_bounded(60.0))
    all_red: float = field(0.0, check=all_of(non_negative, at_most(600.0)))


@dataclass(frozen=True, kw_only=True)
class GridLayout:
    """A ``netgenerate`` grid of ``size`` x ``size`` signalized junctions, each fringe
    junction with an entry and an exit edge of ``attach_length``."""

    size: int = field(4, check=GRID_SIZE)
    link_length: float = field(200.0, check=LENGTH)
    attach_length: float = field(200.0, check=LENGTH)
    lanes: int = field(1, check=_bounded(MAX_LANES))
    speed: float = field(13.89, check=SPEED)
    signals: GridSignals = field(GridSignals())


@dataclass(frozen=True, kw_only=True)
class TurnShares:
    left: float = field(0.2, check=between(0.0, 1e6))
    straight: float = field(0.6, check=between(0.0, 1e6))
    right: float = field(0.2, check=between(0.0, 1e6))

    def validate(self) -> str | None:
        if self.left + self.straight + self.right <= 0:
            return "straight: the turn shares add up to zero"
        return None


@dataclass(frozen=True, kw_only=True)
class GridDemand:
    """``vehicles`` random walks through the grid, spread over time by ``profile``.

    The profile's weights (one per ``interval``) split the vehicles into intervals exactly;
    within one, departures are uniform. Each vehicle enters on a random entry edge and
    turns at every junction with the ``turns`` shares (renormalised over the turns the
    junction offers, never back onto an edge it used), until it leaves the grid.
    """

    vehicles: int = field(check=_bounded(MAX_DEPARTURES))
    interval: float = field(600.0, check=_bounded(MAX_HORIZON))
    profile: list[float] = field([1.0], check=all_of(non_empty, each(between(0.0, 1e6))))
    turns: TurnShares = field(TurnShares())

    def validate(self) -> str | None:
        if sum(self.profile) <= 0:
            return "profile: every weight is zero: the demand is empty"
        return None


@dataclass(frozen=True, kw_only=True)
class SumoFiles:
    """A user's own SUMO files: a ``.sumocfg`` or a net plus route files (paths absolute).

    ``additional`` files may hold demand, vehicle types, stopping places and signal programs
    (``scenarios.sumo``); detectors and the rest are not used. A scenario runs from
    ``begin``, its times counted from it.
    """

    sumocfg: Path | None = None
    net: Path
    routes: tuple[Path, ...]
    additional: tuple[Path, ...] = ()
    begin: float = 0.0  # its clock's start (s): departures before it are dropped, as SUMO drops them
    end: float | None = None
    seed: int | None = None  # the sumocfg's random seed, if it sets one


OSM_SIGNALS = ("static", "actuated", "delay_based")
OSM_SUFFIXES = (".osm", ".osm.xml", ".osm.gz", ".osm.xml.gz")  # the last: osmWebWizard's osm_bbox.osm.xml.gz


@dataclass(frozen=True, kw_only=True)
class RandomTrips:
    """Seeded random demand on an imported network: SUMO's ``randomTrips.py`` with these
    options (``--validate``: only trips that have a route), then duarouter as for kind
    ``sumo``."""

    period: float = field(1.0, check=between(0.01, 3600.0, " s"), doc="seconds between departures (-p)")
    fringe_factor: float = field(5.0, check=between(1.0, 1e6), doc="weight of edges at the network's fringe")
    min_distance: float = field(300.0, check=between(0.0, 1e6, " m"), doc="least straight distance of a trip")
    begin: float = field(0.0, check=between(0.0, MAX_HORIZON, " s"))
    end: float | None = field(None, check=between(0.0, MAX_HORIZON, " s"), doc="s [default: the horizon]")

    def validate(self) -> str | None:
        if self.end is not None and self.end <= self.begin:
            return f"end: {self.end:g} s must be after begin ({self.begin:g} s)"
        return None


@dataclass(frozen=True, kw_only=True)
class OsmFiles:
    """An OpenStreetMap file imported with netconvert (``scenarios.osm`` pins the options),
    and its demand: seeded random trips, or the user's own route files (paths absolute)."""

    osm: Path
    signals: str = "static"
    trips: RandomTrips | None = RandomTrips()
    routes: tuple[Path, ...] = ()


LAYOUTS = {"corridor": CorridorLayout, "lanedrop": LanedropLayout, "grid": GridLayout, "sumo": SumoFiles,
           "osm": OsmFiles}


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """What to simulate. ``vehicle`` and ``demand`` are None for kind ``sumo``, whose
    ``layout`` is the user's files; ``grid`` has a GridDemand."""

    name: str
    kind: str
    horizon: float
    seed: int
    vehicle: Vehicle | None
    demand: Demand | GridDemand | None
    layout: CorridorLayout | LanedropLayout | GridLayout | SumoFiles | OsmFiles
    source: str
    observed_edges: tuple[str, ...] = ()
    reference: str = "micro"
    signals_at_route_ends: bool = False

    @property
    def speed(self) -> float:
        return self.layout.speed


def with_overrides(scenario: Scenario, seed: int | None = None, horizon: float | None = None) -> Scenario:
    """The scenario with a command line's --seed and --horizon applied, checked as a whole."""
    if seed is not None:
        if not 0 <= seed <= MAX_SEED:
            raise ConfigError(f"--seed {seed}: must be in [0, {MAX_SEED}]")
        scenario = dataclasses.replace(scenario, seed=seed)
    if horizon is not None:
        if not 0 < horizon <= MAX_HORIZON:  # also refuses nan
            raise ConfigError(f"--horizon {horizon:.15g}: must be in (0, {MAX_HORIZON:g}] s")
        scenario = dataclasses.replace(scenario, horizon=float(horizon))
    return _checked(scenario)


def _checked(scenario: Scenario) -> Scenario:
    """What only the scenario as a whole can say: its horizon (a sumocfg's end less its begin) and the
    number of departures its rates ask for before the horizon, both bounded."""
    if not 0 < scenario.horizon <= MAX_HORIZON:
        raise ConfigError(f"{scenario.source}: horizon: {scenario.horizon:g} s must be in (0, {MAX_HORIZON:g}]")
    if isinstance(scenario.demand, Demand):
        expected = scenario.demand.expected_departures(scenario.horizon)
        if expected > MAX_DEPARTURES:
            raise ConfigError(f"{scenario.source}: demand: the rates ask for {expected:.3g} departures before the "
                              f"horizon, more than the {MAX_DEPARTURES:g} liftbench runs")
    return scenario
