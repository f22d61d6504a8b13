"""Typed, validated configuration: scenario definitions and model parameter presets.

A scenario YAML (``scenarios/<name>.yaml``) says what to simulate: the layout, the signal
plans, the vehicle type, the demand, the horizon and the seed. A preset YAML
(``configs/<preset>.yaml``) says how each model is parameterised, per scenario name (with an
optional ``default`` section for scenarios the preset does not name).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from . import schema
from .schema import ConfigError, all_of, each, field, non_empty, non_negative, positive

PACKAGE_ROOT = Path(__file__).resolve().parent.parent
SCENARIO_DIR = PACKAGE_ROOT / "scenarios"
PRESET_DIR = PACKAGE_ROOT / "configs"
SIGNAL_STATES = set("GgyrsuoO")
REFERENCE_MODELS = ("micro", "lwr")


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """The single vehicle type of a scenario (the paper has no speed heterogeneity)."""

    length: float = field(5.0, check=positive)
    min_gap: float = field(2.5, check=non_negative)
    startup_delay: float = field(0.75, check=non_negative)
    accel: float = field(2.6, check=positive)
    decel: float = field(4.5, check=positive)

    @property
    def effective_length(self) -> float:
        return self.length + self.min_gap


@dataclass(frozen=True, kw_only=True)
class RouteDemand:
    """One route and its piecewise-constant departure rates (veh/h per demand interval)."""

    edges: list[str] = field(check=non_empty)
    rates: list[float] = field(check=all_of(non_empty, each(non_negative)))


@dataclass(frozen=True, kw_only=True)
class Demand:
    interval: float = field(900.0, check=positive, doc="length of one rate interval (s)")
    routes: dict[str, RouteDemand] = field(check=non_empty)

    def validate(self) -> str | None:
        if all(sum(r.rates) == 0 for r in self.routes.values()):
            return "routes: every rate is zero: the demand is empty"
        return None


@dataclass(frozen=True, kw_only=True)
class Phase:
    duration: float = field(check=positive)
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
    return None


@dataclass(frozen=True, kw_only=True)
class CorridorSignals:
    """Fixed-time plans: ``plain`` for one-movement junctions, ``merge`` for the minor street's.

    Junction J_i runs its plan shifted by ``(i - 1) * offset_step`` seconds. In ``merge``
    states, the first character is the main movement, the second the minor street's.
    """

    cycle: float = field(check=positive)
    offset_step: float = field(0.0, check=non_negative)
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
    SUMO's insertion (the paper's LIFT code has such "external" links; see the README).
    """

    links: int = field(6, check=lambda n: None if n >= 2 else "must be >= 2")
    link_length: float = field(110.0, check=positive)
    intersection_length: float = field(15.0, check=positive)
    speed: float = field(12.5, check=positive)
    minor_length: float = field(200.0, check=positive)
    minor_junction: int = field(3, check=positive, doc="index i of the junction J_i it joins")
    entry_length: float = field(0.0, check=non_negative, doc="entry edge L0 before L1 (0: none)")
    signals: CorridorSignals = field()

    def validate(self) -> str | None:
        if self.minor_junction > self.links - 1:
            return f"minor_junction: J{self.minor_junction} does not exist (J1..J{self.links - 1})"
        return None


@dataclass(frozen=True, kw_only=True)
class ChainEdge:
    id: str = field(check=non_empty)
    length: float = field(check=positive)
    lanes: int = field(check=positive)


@dataclass(frozen=True, kw_only=True)
class LanedropLayout:
    """A straight unsignalized motorway: a chain of edges whose lane count may drop."""

    speed: float = field(35.0, check=positive)
    edges: list[ChainEdge] = field(check=lambda e: None if len(e) >= 2 else "needs >= 2 edges")

    def validate(self) -> str | None:
        ids = [e.id for e in self.edges]
        if len(set(ids)) != len(ids):
            return "edges: edge ids must be unique"
        return None


LAYOUTS = {"corridor": CorridorLayout, "lanedrop": LanedropLayout}


@dataclass(frozen=True, kw_only=True)
class Scenario:
    name: str
    kind: str
    horizon: float
    seed: int
    vehicle: Vehicle
    demand: Demand
    layout: CorridorLayout | LanedropLayout
    source: str
    observed_edges: tuple[str, ...] = ()
    reference: str = "micro"
    signals_at_route_ends: bool = False

    @property
    def speed(self) -> float:
        return self.layout.speed


@dataclass(frozen=True, kw_only=True)
class _ScenarioFile:
    name: str = field(check=non_empty)
    kind: str = field(check=lambda k: None if k in LAYOUTS else f"must be one of {', '.join(LAYOUTS)}")
    horizon: float = field(check=positive, doc="simulated seconds")
    seed: int = field(0, check=non_negative)
    vehicle: Vehicle = field(Vehicle())
    demand: Demand = field()
    observed_edges: list[str] = field([], doc="edges that compare and fd show by default")
    reference: str = field("micro", check=lambda m: None if m in REFERENCE_MODELS else
                           f"must be one of {', '.join(REFERENCE_MODELS)}",
                           doc="the model compare, fd and report judge the others against")
    signals_at_route_ends: bool = field(
        False, doc="a vehicle whose route ends on a signalized edge waits for its green (LIFT and lwr; "
                   "SUMO's vehicles arrive before the stop line)",
    )


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a built-in scenario by name (``corridor``) or any scenario YAML by path."""
    path = _resolve(name_or_path, SCENARIO_DIR, "scenario")
    raw = schema.read_yaml(path)
    if not isinstance(raw, dict):
        raise ConfigError(f"{path.name}: <top level>: must be a mapping of keys")
    body = {k: v for k, v in raw.items() if k != "layout"}
    top = schema.build(_ScenarioFile, body, path.name)
    if "layout" not in raw:
        raise ConfigError(f"{path.name}: layout: is required")
    layout = schema.build(LAYOUTS[top.kind], raw["layout"], path.name, "layout")
    return Scenario(
        name=top.name, kind=top.kind, horizon=top.horizon, seed=top.seed,
        vehicle=top.vehicle, demand=top.demand, layout=layout, source=path.name,
        observed_edges=top.observed_edges, reference=top.reference,
        signals_at_route_ends=top.signals_at_route_ends,
    )


def with_overrides(scenario: Scenario, seed: int | None = None, horizon: float | None = None) -> Scenario:
    """The scenario with a command line's --seed and --horizon applied (validated)."""
    if seed is not None:
        if seed < 0:
            raise ConfigError(f"--seed {seed}: must be >= 0")
        scenario = dataclasses.replace(scenario, seed=seed)
    if horizon is not None:
        if horizon <= 0:
            raise ConfigError(f"--horizon {horizon:g}: must be > 0")
        scenario = dataclasses.replace(scenario, horizon=float(horizon))
    return scenario


def _resolve(name_or_path: str | Path, folder: Path, what: str) -> Path:
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ConfigError(f"{path}: no such {what} file")
        return path
    candidate = folder / f"{name_or_path}.yaml"
    if not candidate.is_file():
        known = ", ".join(sorted(p.stem for p in folder.glob("*.yaml"))) or "none"
        raise ConfigError(f"unknown {what} {str(name_or_path)!r} (built-in: {known})")
    return candidate


# --- model parameter presets -------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class MicroParams:
    """SUMO micro (Krauss). ``sigma`` 0 removes driver imperfection, as in the paper."""

    step: float = field(0.25, check=positive)
    action_step: float = field(1.0, check=positive)
    sigma: float = field(0.0, check=lambda s: None if 0 <= s <= 1 else "must be in [0, 1]")
    tau: float = field(1.0, check=positive)


@dataclass(frozen=True, kw_only=True)
class MesoParams:
    """SUMO MESO (Eissfeldt). ``tau*`` are SUMO's net time gaps in seconds."""

    step: float = field(0.25, check=positive)
    edgelength: float = field(150.0, check=positive)
    tauff: float = field(1.13, check=positive)
    taufj: float = field(1.13, check=positive)
    taujf: float = field(1.73, check=positive)
    taujj: float = field(1.4, check=positive)
    jam_threshold: float = field(-1.0)
    junction_control: bool = field(True)
    tls_penalty: float = field(0.0, check=non_negative)
    multi_queue: bool = field(True)
    lane_queue: bool = field(True)


@dataclass(frozen=True, kw_only=True)
class LiftParams:
    """Our LIFT engine: minimum headway, unit backward-space travel time, start-up reaction.

    Storage per lane is L / l_eff (``stop_offset`` None), real-valued: every standing
    vehicle, the first included, takes l_eff, and the fraction is room the receiving
    condition uses. In SUMO micro the first one stops ``stop_offset`` (about 1 m) before the
    stop line and needs no gap ahead, and a vehicle counts on the link once its front is on
    it, so a lane holds floor((L - stop_offset) / l_eff) + 1: 15 instead of 14.67 on a 110 m
    link. ``calibrate`` measures it.
    """

    tau_f: float = field(check=positive)
    tau_j: float = field(check=positive)
    reaction: float = field(1.0, check=non_negative)
    dt: float = field(0.25, check=non_negative, doc="step; 0 = exact continuous-time events")
    yellow_is_green: bool = field(False)
    stop_offset: float | None = field(
        None, check=non_negative,
        doc="front of the first standing vehicle to the stop line (m); None: the paper's storage rule",
    )
    tau_turn: float | None = field(
        None, check=positive,
        doc="minimum exit headway (s) on movements whose SUMO direction is not straight; None: tau_f",
    )
    startup_headways: list[float] = field(
        [], check=each(positive),
        doc="exit headways (s) of the 2nd, 3rd, ... vehicle of a queue that started at a red; then tau_f",
    )


@dataclass(frozen=True, kw_only=True)
class LwrParams:
    """The exact kinematic-wave reference. Its fundamental diagram is LIFT's (tau_f, tau_j
    and the vehicle length of the ``lift`` section), so only the time step is its own."""

    max_step: float = field(1.0, check=positive, doc="largest time step (s); also capped by the shortest free travel time")


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    micro: MicroParams = field(MicroParams())
    meso: MesoParams = field(MesoParams())
    lift: LiftParams | None = field(None)
    lwr: LwrParams = field(LwrParams())


@dataclass(frozen=True, kw_only=True)
class Preset:
    name: str
    source: str
    by_scenario: dict[str, ModelParams]
    provenance: dict | None = None  # how a generated preset was made (calibrate writes it)

    def for_scenario(self, scenario: str) -> ModelParams:
        if scenario in self.by_scenario:
            return self.by_scenario[scenario]
        if "default" in self.by_scenario:
            return self.by_scenario["default"]
        known = ", ".join(self.by_scenario)
        raise ConfigError(f"{self.source}: no parameters for scenario {scenario!r} (has: {known})")


def load_preset(name_or_path: str | Path, scenario: str | None = None) -> Preset:
    """Load a preset by name (``paper``), by path, or, for ``scenario``, the preset
    ``configs/<scenario>-<name>.yaml`` that ``calibrate`` writes (``--params calibrated``)."""
    specific = PRESET_DIR / f"{scenario}-{name_or_path}.yaml"
    if scenario and Path(name_or_path).suffix not in (".yaml", ".yml") and specific.is_file():
        path = specific
    else:
        path = _resolve(name_or_path, PRESET_DIR, "parameter preset")
    raw = schema.read_yaml(path)
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{path.name}: <top level>: must map scenario names to model parameters")
    provenance = raw.get("provenance")
    if provenance is not None and not isinstance(provenance, dict):
        raise ConfigError(f"{path.name}: provenance: must be a mapping")
    body = {k: v for k, v in raw.items() if k != "provenance"}
    by_scenario = schema.build(dict[str, ModelParams], body, path.name)
    return Preset(name=path.stem, source=path.name, by_scenario=by_scenario, provenance=provenance)


__all__ = ["ConfigError", "Scenario", "Preset", "load_scenario", "load_preset"]
