"""The movement table: SUMO micro measured on test junctions rebuilt from a network's own
movement types (``liftbench calibrate`` on a grid, a user's network or an OpenStreetMap
city), with LIFT's gap rules fitted to it (``model_runs`` chooses among them by LIFT's own
runs there); ``network_preset`` derives the preset from it.

A network's movements are grouped by direction (straight, left, right, uturn) and control
(signalized: a protected green; permissive: a green 'g' that yields; priority: the major
road at a junction without a signal; minor: a link that yields there). Each type's test
junction (``junctions``) has the type's median approach speed and lanes and its median
internal lane, length and speed. On it micro is measured four ways:

- saturation (per direction): the saturation headway of a standing queue discharging at a
  long green, the first vehicle's lost time, the start-up wave, the stop offset; beside
  it, the headway of the movement's own fundamental diagram, l_eff / v + tau_j at its
  internal lane's speed (LIFT's ``movement_speeds`` rule);
- free flow (every type): the time a lone vehicle loses through the junction, beside the
  braking and accelerating that LIFT's ``speed_changes`` rule counts;
- mixed stream (once per network): a one-lane queue of straight vehicles and every fifth a
  turner discharging at one green, the straight vehicles' headways by how far behind the
  last turner they are, and the share of a leader's excess a follower keeps fitted to them
  (LIFT's ``recovery``);
- gap acceptance (types that yield): the capacity of a saturated minor stream against a
  Poisson major stream of 0 to 1800 veh/h; the critical gap and follow-up time of the
  Harders curve fitted to it (lwr's ``gaps``), each of LIFT's rules fitted on the major
  crossings micro's minor stream saw (the lag rule, the Harders gate with a least lag, the
  capacity curve of the curve gate), the nearest chosen by LIFT's own runs (LIFT's
  ``gaps``; ``model_runs``, which also runs LIFT and lwr on the same test junction beside
  micro).

Nothing here reads a run's results.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..models.lift.kinematics import speed_change_delay
from ..models.lift.priority import DIRECTIONS, MINOR, RULE_NAMES
from ..presets import Gap, MicroParams
from ..sumo_tools import internal_path, road_edges, road_lanes, road_movements
from .derive import Measured, measure
from .estimators import behind_turner_excess, recovery_share, startup_headways
from .gap_fits import (fit_capacity_curve, fit_gaps, fit_gate_lag, fit_gate_rule, fit_lag_rule, gate_lag_counts,
                       harders, lag_rule_counts, misfit)
from .junctions import (MIXED_EVERY, JunctionMovement, Vehicle, free_flow, gap_acceptance, mixed_saturation,
                        saturation)

FLOWS = (0.0, 300.0, 600.0, 900.0, 1200.0, 1500.0, 1800.0)  # veh/h of the major stream
# LIFT's rules calibrate tries for a yielding type, by LIFT's own runs on its test junctions:
# the lag rule, the Harders gate with its least lag, and the curve gate (micro's capacity
# against the averaged major flow, fitted as lwr's is) without and with that least lag
LIFT_RULES = ("lag", "harders", "curve", "curve+lag")
PRESET_RULE = {"lag": "lag", "harders": "harders", "curve": "curve", "curve+lag": "curve"}  # the preset's ``rule``
CONTROLS = ("signalized", "permissive", "priority", "minor")


@dataclass(frozen=True)
class MovementType:
    direction: str
    control: str
    count: int  # movements of the network of this type
    speed: float  # median approach speed (m/s)
    lanes: int
    internal_length: float  # median (m)
    internal_speed: float  # median (m/s)

    def test(self) -> JunctionMovement:
        return JunctionMovement(self.direction, self.control, self.speed, self.lanes, self.internal_length,
                            self.internal_speed)

    @property
    def yields(self) -> bool:
        return self.control in ("permissive", "minor")


def movement_types(net_file: Path) -> list[MovementType]:
    """The network's movement types."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withInternal=True, withPrograms=True)
    programs = {t.getID(): t.getPrograms()[sorted(t.getPrograms())[0]] for t in net.getTrafficLights()
                if t.getPrograms()}
    found: dict[tuple[str, str], list] = defaultdict(list)
    for edge in road_edges(net):
        for target, connections in road_movements(edge):
            conn = min(connections, key=lambda c: c.getFromLane().getIndex())
            if conn.getDirection() not in DIRECTIONS:
                continue
            if conn.getTLSID() in programs:  # not a rail crossing's light, which has none (``network.signal_id``)
                states = {p.state[conn.getTLLinkIndex()] for p in programs[conn.getTLSID()].getPhases()}
                control = "permissive" if "g" in states else "signalized"
            else:
                control = "minor" if conn.getState() in MINOR else "priority"
            length, time = internal_path(net, conn)
            speed = length / time if time > 0 else edge.getSpeed()
            lanes = len({c.getFromLane().getIndex() for c in connections})
            found[(DIRECTIONS[conn.getDirection()], control)].append(
                (edge.getSpeed(), min(lanes, road_lanes(edge)), length, min(speed, edge.getSpeed())))
    types = []
    for (direction, control), rows in sorted(found.items(), key=lambda kv: (kv[0][0], CONTROLS.index(kv[0][1]))):
        speeds, lanes, lengths, internal = zip(*rows)
        types.append(MovementType(direction, control, len(rows), round(statistics.median(speeds), 2),
                                  int(statistics.median_low(lanes)), round(max(statistics.median(lengths), 1.0), 2),
                                  round(statistics.median(internal), 2)))
    return types


def network_signal(net_file: Path) -> tuple[float, float]:
    """(green, yellow): the median durations (s) of the network's greens and of the yellows
    that follow them ((60, 0): no signal). The saturation test junctions run that green and
    that yellow, so micro's start-up and its use of the yellow are the network's."""
    import sumolib

    net = sumolib.net.readNet(str(net_file), withPrograms=True)
    greens, yellows = [], []
    for tls in net.getTrafficLights():
        for program in tls.getPrograms().values():
            phases = program.getPhases()
            for before, phase in zip(phases[-1:] + phases[:-1], phases):
                if "y" in phase.state.lower() and any(c in "Gg" for c in before.state):
                    yellows.append(float(phase.duration))
                    greens.append(float(before.duration))
    if not greens:
        return 60.0, 0.0
    return max(10.0, float(statistics.median(greens))), float(statistics.median(yellows))


@dataclass
class Row:
    """One movement type's measurements (NaN where the type has none)."""

    type: MovementType
    saturation: Measured | None = None  # micro's standing queues through it (types that do not yield)
    saturation_headway: float = math.nan  # s, micro
    fd_headway: float = math.nan  # s, l_eff / v_internal + tau_j
    first_lost_time: float = math.nan  # s, micro
    free_delay: float = math.nan  # s, micro: lone vehicle's time lost through the junction
    kinematic_delay: float = math.nan  # s, LIFT's braking and accelerating rule
    approach_delay: float = math.nan  # s, yielding types: what micro's lone vehicle loses beyond the rule
    startup_headways: list = field(default_factory=list)  # s, micro: 2nd, 3rd, ... vehicle above saturation
    critical_gap: float = math.nan  # s, fitted to Harders' formula (lwr's rule)
    follow_up: float = math.nan  # s, per lane, fitted to Harders' formula
    lag_critical_gap: float = math.nan  # s, fitted to LIFT's lag rule on micro's major crossings
    lag_follow_up: float = math.nan  # s, the same
    gate_critical_gap: float = math.nan  # s, fitted to LIFT's ``harders`` rule on micro's major crossings
    gate_follow_up: float = math.nan  # s, the same
    gate_min_lag: float = math.nan  # s, the gate's least lag after a major vehicle, fitted with its critical gap
    lift_rule: str = ""  # LIFT's rule nearer micro's crossings (``LIFT_RULES``): replayed, then LIFT's own runs
    lift_misfits: dict = field(default_factory=dict)  # rule -> LIFT's own runs' misfit (``model_runs.choose_lift_rules``)
    lift_curve: tuple = ()  # (averaged major flow, capacity per lane), veh/h: LIFT's curve gate's, as lwr's
    lwr_curve: tuple = ()  # (averaged major flow, capacity per lane), veh/h: lwr's, fitted on micro's major crossings
    capacities: dict = field(default_factory=dict)  # major flow (veh/h) -> micro capacity (veh/h)
    models: dict = field(default_factory=dict)  # model -> {major flow: capacity} on the same junction

    def fitted(self, flows):
        """The fitted Harders curve (veh/h, over the type's lanes) at major flows (veh/h)."""
        return self.type.lanes * harders(flows, self.critical_gap, self.follow_up)

    def lift_rule_gaps(self, rule: str) -> tuple[float, float, float]:
        """(critical gap, follow-up, least lag) with LIFT's ``rule`` (one of ``LIFT_RULES``;
        the lag rule's least lag: 0; a curve gate's critical gap and follow-up are the Harders
        gate's, which it uses only after a foe's green onset)."""
        if rule == "lag":
            return self.lag_critical_gap, self.lag_follow_up, 0.0
        return self.gate_critical_gap, self.gate_follow_up, 0.0 if rule == "curve" else self.gate_min_lag

    def lift_rule_text(self, units: bool = False) -> str:
        """LIFT's chosen rule in words, with its parameters (``units``: named, in s)."""
        gap, follow, lag = self.lift_rule_gaps(self.lift_rule)
        s = " s" if units else ""
        if self.lift_rule.startswith("curve"):
            what = f"{RULE_NAMES['curve']} of {len(self.lift_curve)} points"
        else:
            what = RULE_NAMES[self.lift_rule] + (f" t_c {gap:.1f} s, t_f {follow:.1f} s" if units
                                                 else f" {gap:.1f}/{follow:.1f}")
        return what + (f", lag >= {lag:g}{s}" if lag else "")

    def lift_gap(self, base: Gap, rule: str | None = None, curve: tuple | None = None) -> Gap:
        """LIFT's gap parameters with ``rule`` (default: the chosen one) and, for a curve gate,
        ``curve`` (default: ``lift_curve``), the rest ``base``'s."""
        rule = rule or self.lift_rule
        gap, follow, lag = self.lift_rule_gaps(rule)
        curve = self.lift_curve if curve is None else curve
        return dataclasses.replace(base, critical_gap=round(gap, 2), follow_up=round(follow, 2),
                                   rule=PRESET_RULE[rule], min_lag=lag,
                                   curve=[list(p) for p in curve] if rule.startswith("curve") else [])

    def record(self) -> dict:
        t = self.type
        return {"direction": t.direction, "control": t.control, "count": t.count, "speed_m_s": t.speed,
                "lanes": t.lanes, "internal_length_m": t.internal_length, "internal_speed_m_s": t.internal_speed,
                "saturation_headway_s": _r(self.saturation_headway), "fd_headway_s": _r(self.fd_headway),
                "first_lost_time_s": _r(self.first_lost_time), "free_delay_s": _r(self.free_delay),
                "kinematic_delay_s": _r(self.kinematic_delay), "approach_delay_s": _r(self.approach_delay),
                "startup_headways_s": " ".join(f"{h:g}" for h in self.startup_headways),
                "critical_gap_s": _r(self.critical_gap), "follow_up_s": _r(self.follow_up),
                "lag_critical_gap_s": _r(self.lag_critical_gap), "lag_follow_up_s": _r(self.lag_follow_up),
                "gate_critical_gap_s": _r(self.gate_critical_gap), "gate_follow_up_s": _r(self.gate_follow_up),
                "gate_min_lag_s": _r(self.gate_min_lag), "lift_rule": self.lift_rule,
                "lift_misfit_lag": _r(self.lift_misfits.get("lag")),
                "lift_misfit_gate": _r(self.lift_misfits.get("harders")),
                "lift_misfit_curve": _r(self.lift_misfits.get("curve")),
                "lift_misfit_curve_lag": _r(self.lift_misfits.get("curve+lag")),
                "lift_curve_veh_h": " ".join(f"{q:g}:{c:g}" for q, c in self.lift_curve),
                "lwr_curve_veh_h": " ".join(f"{q:g}:{c:g}" for q, c in self.lwr_curve)}


def _r(value: float, digits: int = 3):
    return None if value is None or math.isnan(value) else round(float(value), digits)


@dataclass
class Table:
    rows: list[Row]
    reference: Row | None  # the most common straight type that does not yield: tau_j, reaction, stop offset
    flows: tuple[float, ...]
    yellow: float = 0.0  # s, the network's (median) yellow, after the saturation tests' greens
    mixed: tuple | None = None  # (straight, turn): the types of the mixed-stream test (``mixed_pair``)
    mixed_every: int = MIXED_EVERY  # its every n-th vehicle turns
    behind_turner: dict = field(default_factory=dict)  # k -> micro's straight excess headway k behind a turner (s)
    recovery: float = math.nan  # LIFT's ``recovery`` fitted to it

    def row(self, t: MovementType) -> Row:
        """The row of movement type ``t``."""
        return next(r for r in self.rows if r.type == t)


def measure_table(types: list[MovementType], vehicle: Vehicle, micro: MicroParams, folder: Path, seeds,
                  flows=FLOWS, warmup: float = 300.0, measured: float = 1800.0, run_tasks=None,
                  signal: tuple[float, float] = (60.0, 0.0), window: float = 60.0,
                  lwr_window: float = 30.0) -> Table:
    """Every type's micro measurements, each in a fresh worker (``run_tasks``): a standing
    queue through each type that does not yield (a priority movement's at a green of its
    own: it discharges as it would unhindered), a lone vehicle's delay through every type,
    and each yielding type's capacity against ``flows``, with LIFT's two gap rules fitted to
    it (the ``harders`` rule averaging over ``window``) and the nearer one chosen, and lwr's
    capacity curve (averaging over ``lwr_window``)."""
    tasks = {}
    for t in types:
        name = f"{t.direction}-{t.control}"
        if not t.yields:
            protected = dataclasses.replace(t.test(), control="signalized")
            for seed in seeds:
                tasks[("saturation", name, seed)] = (saturation, (protected, vehicle, micro,
                                                                  folder / f"sat-{name}-{seed}", seed, 60.0, signal[0],
                                                                  6, signal[1]))
        tasks[("free", name)] = (free_flow, (t.test(), vehicle, micro, folder / f"free-{name}", 1))
        if t.yields:
            for q in flows:
                for seed in seeds:
                    tasks[("gap", name, q, seed)] = (gap_acceptance, (t.test(), vehicle, micro,
                                                                      folder / gap_folder(t, q, seed), seed, q,
                                                                      warmup, measured))
    mixed = mixed_pair(types)
    if mixed is not None:
        tests = [dataclasses.replace(t.test(), control="signalized") for t in mixed]
        for seed in seeds:
            tasks[("mixed", seed)] = (mixed_saturation, (*tests, vehicle, micro, folder / f"mixed-{seed}", seed,
                                                         MIXED_EVERY, 60.0, signal[0], 6, signal[1]))
    results = run_tasks(tasks)
    rows = [Row(t) for t in types]
    for row in rows:
        t, name = row.type, f"{row.type.direction}-{row.type.control}"
        if not t.yields:
            greens = [g for s in seeds for g in results[("saturation", name, s)]]
            row.saturation = measure(greens)
            row.saturation_headway = row.saturation.saturation_headway.mean
            row.startup_headways = startup_headways(greens, row.saturation_headway)
            row.first_lost_time = row.saturation.first_lost_time.mean
        free = results[("free", name)]
        row.free_delay = free["duration"] - free["free"]
        row.kinematic_delay = speed_change_delay(t.speed, t.internal_speed, t.speed, vehicle.accel, vehicle.decel)
        if t.yields:
            row.approach_delay = max(0.0, row.free_delay - row.kinematic_delay)
            _fit_gap_rules(row, [results[("gap", name, q, s)] for q in flows for s in seeds], flows, len(seeds),
                           warmup, measured, window, lwr_window)
    straight = [r for r in rows if r.saturation is not None and r.type.direction == "straight"]
    reference = max(straight, key=lambda r: r.type.count) if straight else None
    tau_j = vehicle.effective_length / reference.saturation.wave_speed_pooled if reference else 1.0
    for row in rows:
        row.fd_headway = vehicle.effective_length / row.type.internal_speed + tau_j
    table = Table(rows, reference, tuple(flows), signal[1], mixed)
    if mixed is not None:
        pure = table.row(mixed[0]).saturation_headway
        table.behind_turner = behind_turner_excess([g for s in seeds for g in results[("mixed", s)]], pure,
                                                   MIXED_EVERY)
        # none measured (no follower inside a discharge): nan, the base preset's stays
        table.recovery = recovery_share(table.behind_turner) if len(table.behind_turner) >= 2 else math.nan
    return table


def mixed_pair(types: list[MovementType]) -> tuple[MovementType, MovementType] | None:
    """The straight and the turn of the mixed-stream test: of the movement types that do
    not yield, the most common straight one and the most common left or right turn, each
    of one lane where the network has such (LIFT's ``recovery`` acts on one-lane links);
    None without both."""
    def pick(directions):
        found = [t for t in types if not t.yields and t.direction in directions]
        one = [t for t in found if t.lanes == 1]
        return max(one or found, key=lambda t: t.count) if found else None

    straight, turn = pick(("straight",)), pick(("left", "right"))
    return (straight, turn) if straight is not None and turn is not None else None


def _fit_gap_rules(row: Row, runs: list, flows, seeds: int, warmup: float, measured: float, window: float,
                   lwr_window: float) -> None:
    """A yielding type's capacities (``runs``: micro's, in order of flow, ``seeds`` each),
    Harders' formula fitted to them, LIFT's two rules and lwr's capacity curve fitted to the
    major crossings, and the LIFT rule whose replay is nearer micro's counts (``misfit``).
    At a permissive green the lag rule always: there the opposite stream comes as the
    platoon its own green releases, which the gate's average (a minute) sees only once it
    has passed, letting the turners into it; the test's steady stream cannot show that (on
    the netgenerate grid the gate on its turnarounds left lift's VHT 6.3 % short of micro's,
    the lag rule 4.9 %)."""
    t, end = row.type, warmup + measured
    row.capacities = {q: float(np.mean([r["capacity"] for r in runs[i * seeds:(i + 1) * seeds]]))
                      for i, q in enumerate(flows)}
    # per lane, as lwr applies it (each of a movement's lanes a Harders stream)
    row.critical_gap, row.follow_up = fit_gaps(list(row.capacities), [c / t.lanes for c in row.capacities.values()])
    crossings = [(r["majors"], r["capacity"] * measured / 3600.0) for r in runs]
    row.lag_critical_gap, row.lag_follow_up = fit_lag_rule(crossings, warmup, end, t.lanes)
    gap, row.gate_follow_up = fit_gate_rule(crossings, warmup, end, window, t.lanes)
    row.gate_critical_gap, row.gate_min_lag = fit_gate_lag(crossings, warmup, end, window, gap, row.gate_follow_up,
                                                           t.lanes, seeds)
    lag = [lag_rule_counts(m, warmup, end, [row.lag_critical_gap], row.lag_follow_up / t.lanes)[0] for m, _ in crossings]
    gate = [gate_lag_counts(m, warmup, end, [row.gate_critical_gap], [row.gate_min_lag], row.gate_follow_up, window,
                            t.lanes)[0, 0] for m, _ in crossings]
    nearer = misfit(gate, crossings, seeds) < misfit(lag, crossings, seeds)
    row.lift_rule = "harders" if nearer and t.control != "permissive" else "lag"
    if t.control != "permissive":
        row.lift_curve = fit_capacity_curve(crossings, warmup, end, window, t.lanes, seeds)
    row.lwr_curve = fit_capacity_curve(crossings, warmup, end, lwr_window, t.lanes, seeds)


def gap_folder(t: MovementType, flow: float, seed: int) -> str:
    return f"gap-{t.direction}-{t.control}-{flow:g}-{seed}"
