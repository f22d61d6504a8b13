"""Model parameter presets: how each model is parameterised, per scenario.

A preset YAML (``configs/<preset>.yaml``) maps scenario names to model parameters, with an
optional ``default`` section; a scenario uses its own section, else its kind's, else
``default`` (``Preset.for_scenario``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

from . import schema
from .config import PACKAGE_ROOT
from .schema import ConfigError, all_of, at_most, between, each, field, non_negative, positive, zero_or

PRESET_DIR = PACKAGE_ROOT / "configs"


def _seconds(limit: float = 60.0, zero: bool = False):
    """A time parameter: positive (or >= 0) and at most ``limit`` s."""
    return all_of(non_negative if zero else positive, at_most(limit, " s"))


def _step(zero: bool = False):
    """A simulation step: 0.01 to 10 s (a 1e-9 s step would never finish), or 0 if allowed."""
    return zero_or(between(0.01, 10.0, " s or 0")) if zero else between(0.01, 10.0, " s")


# The lane-change parameters of SUMO's LC2013 model a preset may set, with the values SUMO
# accepts (its documentation's ranges; 1000 for "no upper bound", as a typo guard)
LANE_CHANGE_PARAMETERS = {
    "lcStrategic": (0.0, 1000.0), "lcCooperative": (0.0, 1.0), "lcSpeedGain": (0.0, 1000.0),
    "lcKeepRight": (0.0, 1000.0), "lcOvertakeRight": (0.0, 1.0), "lcAssertive": (0.01, 1000.0),
    "lcLookaheadLeft": (0.01, 1000.0), "lcSpeedGainRight": (0.01, 1000.0), "lcPushy": (0.0, 1.0),
    "lcImpatience": (-1.0, 1.0), "lcSigma": (0.0, 1000.0),
}


def _lane_change(values: dict) -> str | None:
    for name, value in values.items():
        if name not in LANE_CHANGE_PARAMETERS:
            return f"{name}: not a lane-change parameter (one of {', '.join(LANE_CHANGE_PARAMETERS)})"
        lo, hi = LANE_CHANGE_PARAMETERS[name]
        if not lo <= value <= hi:
            return f"{name}: {value:g} must be in [{lo:g}, {hi:g}]"
    return None


@dataclass(frozen=True, kw_only=True)
class MicroParams:
    """SUMO micro (Krauss). ``sigma`` 0 removes driver imperfection, as in the paper."""

    step: float = field(0.25, check=_step())
    action_step: float = field(1.0, check=_step())
    sigma: float = field(0.0, check=between(0.0, 1.0))
    tau: float = field(1.0, check=_seconds())
    lane_change: dict[str, float] = field(
        {}, check=_lane_change, doc="SUMO's lane-change parameters (LC2013) on every vehicle type, e.g. "
                                    "{lcCooperative: 0.5} [default: none, SUMO's own]",
    )

    def validate(self) -> str | None:
        ratio = self.action_step / self.step
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            return f"action_step: {self.action_step:g} s must be a multiple of step ({self.step:g} s)"
        return None


@dataclass(frozen=True, kw_only=True)
class MesoParams:
    """SUMO MESO (Eissfeldt). ``tau*`` are SUMO's net time gaps in seconds."""

    step: float = field(0.25, check=_step())
    edgelength: float = field(150.0, check=between(1.0, 100_000.0, " m"))
    tauff: float = field(1.13, check=_seconds())
    taufj: float = field(1.13, check=_seconds())
    taujf: float = field(1.73, check=_seconds())
    taujj: float = field(1.4, check=_seconds())
    jam_threshold: float = field(-1.0, check=at_most(1000.0))
    junction_control: bool = field(True)
    tls_penalty: float = field(0.0, check=between(0.0, 1.0))
    multi_queue: bool = field(True)
    lane_queue: bool = field(True)
    lane_queue_guard: bool = field(
        True, doc="run without lane queues on a network where SUMO 1.28 crashes with them (the run says so; "
                  "docs/known-sumo-issues.md)",
    )


def _one_of(options):
    def check(value) -> str | None:
        return None if value in options else f"must be one of {', '.join(options)}"

    return check


GAP_RULES = ("lag", "harders", "curve")


def _capacity_curve(points) -> str | None:
    """(major flow, capacity per lane) pairs in veh/h: flows rising from 0 or more,
    capacities never rising; none, or at least two."""
    if not points:
        return None
    if any(len(p) != 2 for p in points):
        return "each point is [major flow veh/h, capacity veh/h per lane]"
    if len(points) < 2:
        return "needs at least two points (or none: Harders' formula)"
    flows, capacities = [p[0] for p in points], [p[1] for p in points]
    if flows[0] < 0 or any(b <= a for a, b in zip(flows, flows[1:])):
        return f"major flows must rise from 0 or more, got {', '.join(f'{q:g}' for q in flows)}"
    if any(c < 0 for c in capacities) or any(b > a for a, b in zip(capacities, capacities[1:])):
        got = ", ".join(f"{c:g}" for c in capacities)
        return f"capacities must be >= 0 and never rise with the major flow, got {got}"
    return None


@dataclass(frozen=True, kw_only=True)
class Gap:
    """Gap acceptance of a yielding movement: the lag it needs after the last vehicle of a
    movement it lets go first, the headway of those that follow it into one gap, the time a
    lone vehicle loses approaching it beyond its speed changes (SUMO's vehicles slow down
    before a link they must yield at, whether a foe comes or not), and LIFT's rule with them:
    ``lag`` (a vehicle crosses a critical gap after the last major one), ``harders`` (its
    stream's headway is that of Harders' capacity against the major streams' recent flow)
    or ``curve`` (the same gate with the capacity of ``curve`` instead of the formula's;
    ``calibrate`` takes the one whose LIFT runs are nearest micro's measured curve). lwr
    uses the formula, or ``curve`` where one is given, whatever the rule: micro's measured
    capacities as a function of the flow the model averages (``calibrate`` fits LIFT's and
    lwr's each over its own averaging window). With a gate (``harders``, ``curve``),
    ``min_lag`` is the least time after the last major vehicle at which one crosses: a flow
    sees no gaps, and a major stream near its capacity (its vehicles a saturation headway
    apart) has a flow the formula gives gaps to but hardly a gap; 0 for none."""

    critical_gap: float = field(check=_seconds())
    follow_up: float = field(check=_seconds())
    approach_delay: float = field(0.0, check=_seconds(zero=True))
    rule: str = field("lag", check=_one_of(GAP_RULES))
    min_lag: float = field(0.0, check=_seconds(zero=True))
    curve: list[list[float]] = field(
        [], check=_capacity_curve,
        doc="capacity per lane (veh/h) against the major streams' averaged flow (veh/h): [flow, capacity] points, "
            "linear between them and held beyond; lwr's wherever given, LIFT's with rule curve; none: Harders' "
            "formula (calibrate measures one)",
    )

    def validate(self) -> str | None:
        if self.min_lag and self.rule == "lag":
            return "min_lag: only with rule harders or curve (the lag rule's critical gap is its lag)"
        if self.rule == "curve" and not self.curve:
            return "rule curve: needs a curve (its [flow, capacity] points)"
        return None


@dataclass(frozen=True, kw_only=True)
class Gaps:
    """Per yielding movement: a minor link's by its direction (a turnaround's ``uturn``), a
    permissive green's apart (``permissive``: a turn through the opposite stream;
    ``permissive_uturn``: a turnaround). The defaults are SUMO micro's
    (Krauss, the paper's micro settings) on urban test junctions at 50 km/h, fitted to
    Harders' formula (a minor turnaround's, on the test city, to its lag rule; a permissive
    one's on a netgenerate grid; both at 3.65 m/s); a right minor link (a minor road joining a
    major one) takes LIFT's ``harders`` rule, whose curve is micro's there, the lag rule's is
    not (``liftbench calibrate`` measures both on a network's own geometry and chooses per
    kind; a permissive green keeps the lag rule)."""

    straight: Gap = field(Gap(critical_gap=6.8, follow_up=2.5, approach_delay=1.5))
    left: Gap = field(Gap(critical_gap=7.7, follow_up=2.9, approach_delay=0.9))
    right: Gap = field(Gap(critical_gap=9.3, follow_up=2.5, approach_delay=1.1, rule="harders"))
    permissive: Gap = field(Gap(critical_gap=6.3, follow_up=2.5, approach_delay=0.9))
    uturn: Gap = field(Gap(critical_gap=14.2, follow_up=3.4, approach_delay=1.1))
    permissive_uturn: Gap = field(Gap(critical_gap=9.9, follow_up=3.0, approach_delay=1.1))

    def table(self) -> dict[str, tuple[float, float, float, str, float, tuple]]:
        """kind (each field's name) -> (critical gap, follow-up, approach delay (s), LIFT's
        rule, its gate's least lag (s), its capacity curve: (major flows, capacities per
        lane) in veh/s, or () without one)."""
        return {f.name: (g.critical_gap, g.follow_up, g.approach_delay, g.rule, g.min_lag,
                         tuple(tuple(v / 3600.0 for v in side) for side in zip(*g.curve)))
                for f in dataclasses.fields(self) for g in (getattr(self, f.name),)}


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

    tau_f: float = field(check=_seconds())
    tau_j: float = field(check=_seconds())
    reaction: float = field(1.0, check=_seconds(zero=True))
    dt: float = field(0.25, check=_step(zero=True), doc="step; 0 = exact continuous-time events")
    yellow_is_green: bool = field(False, doc="every yellow counts as green")
    yellow_used: float = field(
        0.0, check=_seconds(zero=True),
        doc="seconds of the yellow after a green that count as green (micro's vehicles that cannot stop go on; "
            "calibrate measures it); yellow_is_green counts all of it",
    )
    yellow_kinematic: bool = field(
        False, doc="a signal's yellow counts as green for as long as a vehicle at its link's speed can no longer "
                   "stop before the line (its braking distance at the vehicles' decel), per movement; over "
                   "yellow_used",
    )
    stop_offset: float | None = field(
        None, check=all_of(non_negative, at_most(50.0, " m")),
        doc="front of the first standing vehicle to the stop line (m); None: the paper's storage rule",
    )
    tau_turn: float | None = field(
        None, check=_seconds(),
        doc="minimum exit headway (s) on movements whose SUMO direction is not straight; None: tau_f",
    )
    startup_headways: list[float] = field(
        [], check=each(_seconds()),
        doc="exit headways (s) of the 2nd, 3rd, ... vehicle of a queue that started at a red; then tau_f",
    )
    turn_startup: bool = field(
        True, doc="with tau_turn and startup_headways, a turning vehicle's start-up headway is at least tau_turn "
                  "(the authors' code)",
    )
    movement_speeds: bool = field(
        True, doc="a movement's exit headway is at least its own FD's, l_eff / v + tau_j at its internal lane's speed",
    )
    recovery: float = field(
        0.0, check=between(0.0, 0.95),
        doc="with movement_speeds, on a one-lane link, the share of its leader's excess headway (over its own "
            "movement's) a vehicle in a saturated discharge keeps: a slow turner slows the few vehicles behind "
            "it, not only the next (calibrate measures it on a mixed stream); 0: only its leader's movement "
            "headway binds it",
    )
    lane_queues: bool = field(
        False, doc="a movement that leaves from some of a link's lanes queues in them: its vehicles have those "
                   "lanes' share of the link's storage and others pass them on the other lanes; on the links "
                   "before, a vehicle held waits in the lanes leading into them once they are within "
                   "lane_lookahead (SUMO's strategic lane change), and must use them across stubs shorter than "
                   "two vehicle lengths (a queued vehicle's); False: a link's lanes are pooled, as in the paper",
    )
    lane_lookahead: float = field(
        10.0, check=between(0.0, 1000.0, " s"),
        doc="with lane_queues, how far ahead, in seconds at the link's speed (times lookahead_left leftwards, "
            "plus two vehicle lengths), a vehicle moves to the lanes its route needs: SUMO's LC2013 looks "
            "10 s x lcStrategic ahead",
    )
    lookahead_left: float = field(
        2.0, check=between(0.1, 10.0),
        doc="with lane_queues, lane_lookahead's factor for a change leftwards (SUMO's lcLookaheadLeft)",
    )
    speed_changes: bool = field(
        True, doc="a vehicle loses the time of braking to a movement's lower speed and of accelerating after it, "
                  "and of a start from standing (the vehicles' accel and decel)",
    )
    queue_starts: bool = field(
        False, doc="with speed_changes, a vehicle that left a queue at a red loses, after the stop line, the time "
                   "of accelerating from the speed it reached in the queue to its movement's (the n-th of a "
                   "discharge from n - 1 jam spacings back)",
    )
    rear_on_edge: bool = field(
        False, doc="a vehicle counts on the link it leaves until its rear is off it, as SUMO's edgeData counts "
                   "micro's (sampledSeconds runs from the front's entry to the rear's exit): its length at its "
                   "movement's speed after the stop line, slower for the first of a queue that started at a red, "
                   "and departs whole on its first link; off: a point, as kinematic-wave theory counts it",
    )
    speed_factors: bool = field(
        True, doc="each vehicle drives its links at its own desired speed, its speedFactor (the scenario draws one, "
                  "seeded, for each vehicle of a vType with a spread, SUMO's default speedDev 0.1 where a type sets "
                  "none, and writes it into the route file, so micro drives the same); a fast vehicle behind a slow "
                  "one waits behind it; off: every vehicle at the speed limit",
    )
    yielding: bool = field(True, doc="movements yield as SUMO's right of way says (gap acceptance, ``gaps``)")
    gaps: Gaps = field(Gaps(), doc="critical gap and follow-up time of yielding movements, per direction")
    major_window: float = field(60.0, check=_seconds(600.0), doc="with a gap rule ``harders``: the time (s) over "
                                                            "which a yielding movement averages its major streams' "
                                                            "flow (an exponential average)")


    @property
    def yellow_green(self) -> float:
        """Seconds of a yellow that LIFT's signals count as green."""
        return math.inf if self.yellow_is_green else self.yellow_used

    @property
    def lane_ahead(self) -> tuple[float, float] | None:
        """(lane_lookahead, lookahead_left) where lane queues are on (None: lanes pooled), as
        the run notes say them."""
        return (self.lane_lookahead, self.lookahead_left) if self.lane_queues else None


@dataclass(frozen=True, kw_only=True)
class LwrParams:
    """The exact kinematic-wave reference. Its fundamental diagram is LIFT's (tau_f, tau_j
    and the vehicle length of the ``lift`` section; with ``movement_speeds`` and ``yielding``
    each movement's own capacity and gap acceptance), so only the time step, the yielding's
    averaging and, if given, the gaps of its capacity formula are its own (``calibrate``
    fits LIFT's gaps to LIFT's rules, and lwr's to Harders' formula with micro's capacity
    curve beside it, which lwr then uses)."""

    max_step: float = field(1.0, check=_step(), doc="largest time step (s); also capped by the shortest free travel time")
    min_step: float = field(0.5, check=_step(), doc="smallest time step (s): a link shorter than one step's free travel "
                                                    "is a one-step cell")
    major_window: float = field(30.0, check=_seconds(600.0), doc="with the lift section's yielding: the time (s) over which a "
                                                            "yielding movement averages its major streams' flow for "
                                                            "Harders' capacity or its capacity curve")
    gaps: Gaps | None = field(None, doc="critical gap and follow-up time of Harders' formula, or a capacity curve, per "
                                        "direction; None: the lift section's")


UXSIM_CORES = ("python", "cpp")




@dataclass(frozen=True, kw_only=True)
class UxsimParams:
    """The UXsim peer model. Its fundamental diagram is LIFT's (the ``lift`` section's tau_f
    and tau_j, the route file's vehicle length; see ``models.uxsim_model``), so only the
    core that runs it is its own."""

    core: str = field("python", check=_one_of(UXSIM_CORES), doc="UXsim's Python core or its C++ core")


@dataclass(frozen=True, kw_only=True)
class ModelParams:
    """A scenario's parameters. micro, meso and lift are required: a missing section would
    silently run SUMO's own defaults, which are not the paper's (meso-ltm uses ``meso``,
    lwr the ``lift`` fundamental diagram); lwr's one setting has a default."""

    micro: MicroParams = field()
    meso: MesoParams = field()
    lift: LiftParams = field()
    lwr: LwrParams = field(LwrParams())
    uxsim: UxsimParams = field(UxsimParams())


@dataclass(frozen=True, kw_only=True)
class Preset:
    name: str
    source: str
    by_scenario: dict[str, ModelParams]
    provenance: dict | None = None  # how a generated preset was made (calibrate writes it)

    def for_scenario(self, scenario: str, kind: str | None = None) -> ModelParams:
        """The scenario's own section, else its kind's (a renamed copy of a built-in
        scenario), else ``default``."""
        for key in (scenario, kind, "default"):
            if key in self.by_scenario:
                return self.by_scenario[key]
        known = ", ".join(self.by_scenario)
        raise ConfigError(f"{self.source}: no parameters for scenario {scenario!r} (has: {known})")


def load_preset(name_or_path: str | Path, scenario: str | None = None, kind: str | None = None) -> Preset:
    """Load a preset by name (``paper``), by path, or, for ``scenario`` (else its ``kind``),
    the preset ``configs/<scenario>-<name>.yaml`` that ``calibrate`` writes (``--params
    calibrated``)."""
    specific = [PRESET_DIR / f"{key}-{name_or_path}.yaml" for key in (scenario, kind) if key]
    specific = [p for p in specific if p.is_file()]
    if specific and Path(name_or_path).suffix not in (".yaml", ".yml"):
        path = specific[0]
    else:
        path = schema.find_yaml(name_or_path, PRESET_DIR, "parameter preset")
    raw = schema.read_yaml(path)
    if not isinstance(raw, dict) or not raw:
        raise ConfigError(f"{path.name}: <top level>: must map scenario names to model parameters")
    provenance = raw.get("provenance")
    if provenance is not None and not isinstance(provenance, dict):
        raise ConfigError(f"{path.name}: provenance: must be a mapping")
    body = {k: v for k, v in raw.items() if k != "provenance"}
    by_scenario = schema.build(dict[str, ModelParams], body, path.name)
    return Preset(name=path.stem, source=path.name, by_scenario=by_scenario, provenance=provenance)
